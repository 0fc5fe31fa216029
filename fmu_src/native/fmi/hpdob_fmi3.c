/* The FMI 3.0 layer of every hpdob-fmu native FMU, over the instance core: Co-Simulation, Model
 * Exchange (unclocked FMUs; hpdob_model_exchange.c) and Scheduled Execution (clocked FMUs).
 *
 * Model Exchange: fmi3InstantiateModelExchange -> Instantiated -> Initialization Mode ->
 * (fmi3ExitInitializationMode) Event Mode at the start time, the initial event ->
 * (fmi3UpdateDiscreteStates, fmi3EnterContinuousTimeMode) Continuous-Time Mode, fmi3SetTime,
 * states and derivatives, fmi3EnterEventMode at the time events the FMU reports, and so on.
 *
 * Co-Simulation.  Unclocked (hasEventMode = false): Instantiated ->
 * (fmi3EnterInitializationMode) Initialization Mode -> (fmi3ExitInitializationMode) Step Mode ->
 * (fmi3Terminate) Terminated.  Clocked (model->clocked, hasEventMode = true, one input clock
 * `tick`): fmi3ExitInitializationMode enters Event Mode; in Event Mode the importer sets the
 * clocked inputs, fmi3SetClock(tick) activates the sample due at this time, fmi3Get* of an output
 * takes it (the same model step as an unclocked doStep at that time), fmi3UpdateDiscreteStates
 * commits it; fmi3EnterStepMode, fmi3DoStep advances time only (up to the next tick),
 * fmi3EnterEventMode at the next sample, and so on (fmu_src/native/fmi/README.md).  The clocked FMUs
 * also provide Scheduled Execution: Clock Activation Mode, fmi3ActivateModelPartition(tick, t_k).  Every function checks the instance, the state machine (the table
 * `allowed`), then its arguments (NULL pointers, unknown value references, wrong types, nValues
 * that differ from nValueReferences); a violation or a refused step is logged and returns
 * fmi3Error, after which the instance is in an error state from which fmi3Reset, fmi3FreeInstance
 * or fmi3SetFMUState (with a state saved before) recover; the getters keep giving the values of
 * the last good step.  A refused doStep leaves the instance unchanged, and *terminateSimulation is
 * false: the FMU never ends the simulation by itself.
 *
 * The variables are those of the declaration (Float64, Int32, Boolean) plus the independent
 * variable `time`, value reference n_variables.
 */
#include "hpdob_fp_contract.h" /* first: the order of floating-point operations as written */
#include <stdio.h>
#include <string.h>

#include "fmi3Functions.h"
#include "hpdob_errors.h"
#include "hpdob_instance.h"

#define NOT_IN_ERROR (HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | HPDOB_EVENT_MODE | HPDOB_STEP_COMPLETE | \
                      HPDOB_CLOCK_ACTIVATION_MODE | HPDOB_TERMINATED)
#define ANY_INSTANCE (NOT_IN_ERROR | HPDOB_ERROR)
#define WRITABLE (HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | HPDOB_EVENT_MODE | HPDOB_STEP_COMPLETE | \
                  HPDOB_CLOCK_ACTIVATION_MODE)
/* Model Exchange */
#define ME_RUNNING (HPDOB_EVENT_MODE | HPDOB_CONTINUOUS_TIME_MODE)
#define ME_ANY (HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | ME_RUNNING | HPDOB_TERMINATED | HPDOB_ERROR)
#define ME_NOT_IN_ERROR (ME_ANY & ~HPDOB_ERROR)
#define ME_EVALUATING (HPDOB_INITIALIZATION_MODE | ME_RUNNING | HPDOB_TERMINATED | HPDOB_ERROR)

typedef enum {
    F_SetDebugLogging, F_FreeInstance, F_EnterInitializationMode, F_ExitInitializationMode, F_Terminate, F_Reset,
    F_Get, F_Set, F_GetFMUState, F_SetFMUState, F_FreeFMUState, F_SerializedFMUStateSize, F_SerializeFMUState,
    F_DeserializeFMUState, F_DoStep, F_NotProvided, F_EnterEventMode, F_EnterStepMode, F_UpdateDiscreteStates,
    F_EvaluateDiscreteStates, F_SetClock, F_GetInterval, F_ActivateModelPartition, F_EnterContinuousTimeMode,
    F_CompletedIntegratorStep, F_SetTime, F_SetContinuousStates, F_GetDerivatives, F_GetEventIndicators,
    F_GetContinuousStates, F_GetNominals, F_GetNumberOf, N_FUNCTIONS
} Function;

/* State x function -> allowed (FMI 3.0 Co-Simulation; Event Mode is reached by clocked FMUs only,
 * and the Event-Mode functions are not provided by the unclocked ones). */
static const int allowed[N_FUNCTIONS] = {
    [F_SetDebugLogging] = ANY_INSTANCE,
    [F_FreeInstance] = ANY_INSTANCE,
    [F_EnterInitializationMode] = HPDOB_INSTANTIATED,
    [F_ExitInitializationMode] = HPDOB_INITIALIZATION_MODE,
    [F_Terminate] = HPDOB_STEP_COMPLETE | HPDOB_EVENT_MODE | HPDOB_CLOCK_ACTIVATION_MODE,
    [F_Reset] = ANY_INSTANCE,
    [F_Get] = ANY_INSTANCE,       /* in error: the values of the last good step, for diagnostics */
    [F_Set] = WRITABLE,           /* parameters only before ExitInitializationMode, inputs always: core */
    [F_GetFMUState] = NOT_IN_ERROR,
    [F_SetFMUState] = ANY_INSTANCE,
    [F_FreeFMUState] = ANY_INSTANCE,
    [F_SerializedFMUStateSize] = ANY_INSTANCE,
    [F_SerializeFMUState] = ANY_INSTANCE,
    [F_DeserializeFMUState] = ANY_INSTANCE,
    [F_DoStep] = HPDOB_STEP_COMPLETE,
    [F_NotProvided] = ANY_INSTANCE, /* Model Exchange, derivatives, ... (unclocked: clocks too): fmi3Error, logged */
    [F_EnterEventMode] = HPDOB_STEP_COMPLETE,
    [F_EnterStepMode] = HPDOB_EVENT_MODE,
    [F_UpdateDiscreteStates] = HPDOB_EVENT_MODE,
    [F_EvaluateDiscreteStates] = HPDOB_EVENT_MODE,
    [F_SetClock] = HPDOB_EVENT_MODE,
    [F_GetInterval] = HPDOB_INITIALIZATION_MODE | HPDOB_EVENT_MODE | HPDOB_STEP_COMPLETE | HPDOB_CLOCK_ACTIVATION_MODE,
    [F_ActivateModelPartition] = HPDOB_CLOCK_ACTIVATION_MODE,
};

/* State x function -> allowed (FMI 3.0 Model Exchange; the getters also in error, for diagnostics). */
static const int allowed_me[N_FUNCTIONS] = {
    [F_SetDebugLogging] = ME_ANY,
    [F_FreeInstance] = ME_ANY,
    [F_EnterInitializationMode] = HPDOB_INSTANTIATED,
    [F_ExitInitializationMode] = HPDOB_INITIALIZATION_MODE,
    [F_Terminate] = ME_RUNNING,
    [F_Reset] = ME_ANY,
    [F_Get] = ME_ANY,
    [F_Set] = HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | ME_RUNNING,  /* parameters, inputs: core */
    [F_GetFMUState] = ME_NOT_IN_ERROR,
    [F_SetFMUState] = ME_ANY,
    [F_FreeFMUState] = ME_ANY,
    [F_SerializedFMUStateSize] = ME_ANY,
    [F_SerializeFMUState] = ME_ANY,
    [F_DeserializeFMUState] = ME_ANY,
    [F_NotProvided] = ME_ANY,
    [F_EnterEventMode] = HPDOB_CONTINUOUS_TIME_MODE,
    [F_UpdateDiscreteStates] = HPDOB_EVENT_MODE,
    [F_EnterContinuousTimeMode] = HPDOB_EVENT_MODE,
    [F_CompletedIntegratorStep] = HPDOB_CONTINUOUS_TIME_MODE,
    [F_SetTime] = ME_RUNNING,
    [F_SetContinuousStates] = HPDOB_CONTINUOUS_TIME_MODE,
    [F_GetDerivatives] = ME_EVALUATING,
    [F_GetEventIndicators] = ME_EVALUATING,
    [F_GetContinuousStates] = ME_EVALUATING,
    [F_GetNominals] = ME_EVALUATING,
    [F_GetNumberOf] = ME_ANY,
    /* the Co-Simulation and clock functions: never */
};

static const char *state_name(int state) {
    switch (state) {
    case HPDOB_INSTANTIATED: return "Instantiated";
    case HPDOB_CONTINUOUS_TIME_MODE: return "Continuous-Time Mode";
    case HPDOB_INITIALIZATION_MODE: return "Initialization Mode";
    case HPDOB_STEP_COMPLETE: return "Step Mode";
    case HPDOB_EVENT_MODE: return "Event Mode";
    case HPDOB_CLOCK_ACTIVATION_MODE: return "Clock Activation Mode";
    case HPDOB_TERMINATED: return "Terminated";
    default: return "error (after fmi3Error)";
    }
}

static void log_to_importer(HpdobInstance *instance, HpdobLogLevel level, const char *category, const char *message) {
    static const fmi3Status status_of[] = {fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal};
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)instance->callback;
    if (logger) logger(instance->environment, status_of[level], category, message);
}

static fmi3Status fail(HpdobInstance *instance) {
    instance->progress.state = HPDOB_ERROR;
    return fmi3Error;
}

static HpdobInstance *enter(fmi3Instance c, Function f, const char *name) {
    HpdobInstance *instance = (HpdobInstance *)c;
    int mask;
    if (!instance) return NULL;
    mask = instance->model_exchange ? allowed_me[f] : allowed[f];
    if (mask == 0 && instance->model_exchange) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': %s is not a Model Exchange function; this instance is Model "
                  "Exchange (fmi3InstantiateModelExchange)", instance->model->name, instance->instance_name, name);
        instance->progress.state = HPDOB_ERROR;
        return NULL;
    }
    if (!(mask & instance->progress.state)) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': %s is not allowed in state %s (FMI 3.0 %s state machine)",
                  instance->model->name, instance->instance_name, name, state_name(instance->progress.state),
                  instance->model_exchange ? "Model Exchange" : "Co-Simulation");
        instance->progress.state = HPDOB_ERROR;
        return NULL;
    }
    return instance;
}

#define ENTER(F, NAME)                                     \
    HpdobInstance *instance = enter(c, F_##F, NAME);      \
    if (!instance) return fmi3Error

static fmi3Status not_provided(fmi3Instance c, const char *name, const char *why) {
    ENTER(NotProvided, name);
    hpdob_log(instance, HPDOB_LOG_ERROR, "%s: not provided by %s (%s)", name, instance->model->name, why);
    return fail(instance);
}

/* ---- inquire, instantiate, free -------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    ENTER(SetDebugLogging, "fmi3SetDebugLogging");
    return hpdob_set_debug_logging(instance, loggingOn, nCategories, categories) ? fail(instance) : fmi3OK;
}

/* The instance of both interfaces, or NULL after logging `problem` (if any) or running out of memory. */
static HpdobInstance *new_instance(const char *function, const char *problem, fmi3String instanceName,
                                   fmi3String instantiationToken, fmi3Boolean loggingOn,
                                   fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage) {
    HpdobInstance *instance;
    if (!instanceName || !instanceName[0]) problem = "instanceName must be a non-empty string";
    else if (!instantiationToken || strcmp(instantiationToken, hpdob_model.token) != 0)
        problem = "the instantiationToken does not match this binary";
    if (problem) {
        if (logMessage) {
            char message[512];
            snprintf(message, sizeof message, "%s: %s: %s", hpdob_model.name, function, problem);
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", message);
        }
        return NULL;
    }
    instance = hpdob_instance_new(&hpdob_model, instanceName, loggingOn);
    if (!instance) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "out of memory");
        return NULL;
    }
    instance->log_message = log_to_importer;
    instance->setup_function = "fmi3EnterInitializationMode";
    instance->environment = instanceEnvironment;
    instance->callback = (void (*)(void))logMessage;
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    HpdobInstance *instance;
    (void)resourcePath, (void)visible;
    instance = new_instance("fmi3InstantiateModelExchange",
                            hpdob_model.clocked ? "this clocked FMU has no Model Exchange interface (the unclocked "
                            "FMI 3.0 FMU has)" : NULL,
                            instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage);
    if (instance) {
        instance->model_exchange = 1;
        instance->progress.model_exchange = 1;
    }
    return instance;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    const char *problem = NULL;
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed && !hpdob_model.clocked)
        problem = "eventModeUsed = true, but this FMU has no Event Mode (hasEventMode = false)";
    else if (!eventModeUsed && hpdob_model.clocked)
        problem = "eventModeUsed = false, but this clocked FMU samples only when the importer activates its input "
                  "clock tick in Event Mode: instantiate it with eventModeUsed = true (or use the unclocked FMU)";
    else if (nRequiredIntermediateVariables > 0) problem = "no intermediate update (providesIntermediateUpdate = false)";
    return new_instance("fmi3InstantiateCoSimulation", problem, instanceName, instantiationToken, loggingOn,
                        instanceEnvironment, logMessage);
}

/* Scheduled Execution (clocked FMUs): fmi3ExitInitializationMode enters Clock Activation Mode, where
 * fmi3ActivateModelPartition(tick, t_k) takes and commits sample k; no output clocks, so the clock
 * update and preemption callbacks are never called. */
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    HpdobInstance *instance;
    (void)resourcePath, (void)visible, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    instance = new_instance("fmi3InstantiateScheduledExecution",
                            hpdob_model.clocked ? NULL : "this is a Co-Simulation FMU without clocks; Scheduled "
                            "Execution is provided by the clocked FMUs (build --clocked)",
                            instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage);
    if (instance) instance->scheduled = 1;
    return instance;
}

void fmi3FreeInstance(fmi3Instance c) { hpdob_instance_free(enter(c, F_FreeInstance, "fmi3FreeInstance")); }

/* ---- initialisation, termination, reset ---------------------------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    ENTER(EnterInitializationMode, "fmi3EnterInitializationMode");
    (void)toleranceDefined, (void)tolerance;
    if (hpdob_setup_experiment(instance, "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime))
        return fail(instance);
    instance->progress.last_successful_time = startTime;
    instance->progress.state = HPDOB_INITIALIZATION_MODE;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    ENTER(ExitInitializationMode, "fmi3ExitInitializationMode");
    if (hpdob_exit_initialization(instance, "fmi3ExitInitializationMode")) return fail(instance);
    if (instance->model_exchange)  /* Event Mode at the start time: the initial event */
        return hpdob_me_exit_initialization(instance, "fmi3ExitInitializationMode") ? fail(instance) : fmi3OK;
    /* clocked (eventModeUsed): Event Mode at the start time, where the tick of sample 0 is due */
    instance->progress.state = instance->scheduled ? HPDOB_CLOCK_ACTIVATION_MODE
                            : instance->model->clocked ? HPDOB_EVENT_MODE : HPDOB_STEP_COMPLETE;
    return fmi3OK;
}

/* The functions of Event Mode and clocks exist for the clocked FMUs only. */
#define CLOCKED_ONLY(NAME)                                                               \
    if (!((HpdobInstance *)c) || !((HpdobInstance *)c)->model->clocked)                  \
    return not_provided(c, NAME, "hasEventMode = false, no clocks")

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    if (c && ((HpdobInstance *)c)->model_exchange) {
        ENTER(EnterEventMode, "fmi3EnterEventMode");
        return hpdob_me_enter_event_mode(instance, "fmi3EnterEventMode") ? fail(instance) : fmi3OK;
    }
    CLOCKED_ONLY("fmi3EnterEventMode");
    {
        ENTER(EnterEventMode, "fmi3EnterEventMode");
        instance->progress.state = HPDOB_EVENT_MODE;
        return fmi3OK;
    }
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    ENTER(Terminate, "fmi3Terminate");
    instance->progress.state = HPDOB_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    ENTER(Reset, "fmi3Reset");
    hpdob_instance_reset(instance);
    return fmi3OK;
}

/* ---- variables ----------------------------------------------------------------------------------- */

/* Checks of a get/set: nValues, then every reference (the independent variable `time` is Float64). */
static int check_values(HpdobInstance *instance, const char *name, HpdobType type, const fmi3ValueReference vr[],
                        size_t nvr, const void *values, size_t nValues, int setting) {
    size_t i;
    const unsigned int time_vr = (unsigned int)instance->model->n_variables;
    if (nValues != nvr) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: nValues = %lu but nValueReferences = %lu (every variable of %s is "
                  "a scalar)", name, (unsigned long)nValues, (unsigned long)nvr, instance->model->name);
        return 1;
    }
    if (nvr > 0 && (!vr || !values)) return hpdob_check_access(instance, name, type, vr, nvr, values, setting);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == time_vr && type == HPDOB_REAL) {
            if (setting) {
                hpdob_log(instance, HPDOB_LOG_ERROR, "%s: time (independent) cannot be set", name);
                return 1;
            }
        } else if (hpdob_check_access(instance, name, type, &vr[i], 1, values, setting)) {
            return 1;
        }
    }
    return 0;
}

/* Variables of a type this FMU does not have: any reference is an error. */
static fmi3Status no_such_type(fmi3Instance c, Function f, const char *name, const fmi3ValueReference vr[], size_t nvr,
                               const void *values, size_t nValues) {
    HpdobInstance *instance = enter(c, f, name);
    if (!instance) return fmi3Error;
    if (nvr == 0 && nValues == 0) return fmi3OK;
    if (!vr || !values) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: %s must not be NULL", name, !vr ? "valueReferences" : "values");
    } else {
        const HpdobVariable *v = hpdob_variable(instance, vr[0]);
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: value reference %u is %s%s (%s has only Float64, Int32 and Boolean "
                  "variables)", name, vr[0], v ? "" : "unknown", v ? v->name : "", instance->model->name);
    }
    return fail(instance);
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    size_t i;
    const double *current;
    ENTER(Get, "fmi3GetFloat64");
    if (check_values(instance, "fmi3GetFloat64", HPDOB_REAL, vr, nvr, values, nValues, 0) ||
        hpdob_tick_take_for_get(instance, "fmi3GetFloat64", vr, nvr) ||
        hpdob_me_refresh_derivatives(instance, "fmi3GetFloat64", vr, nvr))
        return fail(instance);
    current = hpdob_visible_values(instance);
    for (i = 0; i < nvr; i++)  /* time: the end of the last step (Co-Simulation), the time set (Model Exchange) */
        values[i] = vr[i] == instance->model->n_variables ? instance->progress.last_successful_time : current[vr[i]];
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    size_t i;
    ENTER(Get, "fmi3GetInt32");
    if (check_values(instance, "fmi3GetInt32", HPDOB_INTEGER, vr, nvr, values, nValues, 0)) return fail(instance);
    for (i = 0; i < nvr; i++) values[i] = (fmi3Int32)instance->values[vr[i]];  /* parameters: never clocked */
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    size_t i;
    ENTER(Get, "fmi3GetBoolean");
    if (check_values(instance, "fmi3GetBoolean", HPDOB_BOOLEAN, vr, nvr, values, nValues, 0)) return fail(instance);
    for (i = 0; i < nvr; i++) values[i] = instance->values[vr[i]] != 0.0;  /* parameters: never clocked */
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    size_t i;
    ENTER(Set, "fmi3SetFloat64");
    if (check_values(instance, "fmi3SetFloat64", HPDOB_REAL, vr, nvr, values, nValues, 1)) return fail(instance);
    for (i = 0; i < nvr; i++) instance->values[vr[i]] = values[i];
    if (nvr > 0) instance->progress.tick_computed = 0;  /* an active tick is taken again with these inputs */
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    size_t i;
    ENTER(Set, "fmi3SetInt32");
    if (check_values(instance, "fmi3SetInt32", HPDOB_INTEGER, vr, nvr, values, nValues, 1)) return fail(instance);
    for (i = 0; i < nvr; i++) instance->values[vr[i]] = (double)values[i];
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues) {
    size_t i;
    ENTER(Set, "fmi3SetBoolean");
    if (check_values(instance, "fmi3SetBoolean", HPDOB_BOOLEAN, vr, nvr, values, nValues, 1)) return fail(instance);
    for (i = 0; i < nvr; i++) instance->values[vr[i]] = values[i] ? 1.0 : 0.0;
    return fmi3OK;
}

#define NO_SUCH_GETTER(T, CT)                                                                                 \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CT values[], size_t n) { \
        return no_such_type(c, F_Get, "fmi3Get" #T, vr, nvr, values, n);                                   \
    }
#define NO_SUCH_SETTER(T, CT)                                                                                       \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CT values[], size_t n) { \
        return no_such_type(c, F_Set, "fmi3Set" #T, vr, nvr, values, n);                                         \
    }

NO_SUCH_GETTER(Float32, fmi3Float32)
NO_SUCH_GETTER(Int8, fmi3Int8)
NO_SUCH_GETTER(UInt8, fmi3UInt8)
NO_SUCH_GETTER(Int16, fmi3Int16)
NO_SUCH_GETTER(UInt16, fmi3UInt16)
NO_SUCH_GETTER(UInt32, fmi3UInt32)
NO_SUCH_GETTER(Int64, fmi3Int64)
NO_SUCH_GETTER(UInt64, fmi3UInt64)
NO_SUCH_GETTER(String, fmi3String)
NO_SUCH_SETTER(Float32, fmi3Float32)
NO_SUCH_SETTER(Int8, fmi3Int8)
NO_SUCH_SETTER(UInt8, fmi3UInt8)
NO_SUCH_SETTER(Int16, fmi3Int16)
NO_SUCH_SETTER(UInt16, fmi3UInt16)
NO_SUCH_SETTER(UInt32, fmi3UInt32)
NO_SUCH_SETTER(Int64, fmi3Int64)
NO_SUCH_SETTER(UInt64, fmi3UInt64)
NO_SUCH_SETTER(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    return no_such_type(c, F_Get, "fmi3GetBinary", vr, nvr, values, nValues);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    return no_such_type(c, F_Set, "fmi3SetBinary", vr, nvr, values, nValues);
}

/* Clocked: every reference must be the input clock tick. */
static int check_clock_references(HpdobInstance *instance, const char *name, const fmi3ValueReference vr[],
                                  size_t nvr, const void *values) {
    size_t i;
    if (nvr > 0 && (!vr || !values)) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: %s must not be NULL", name, !vr ? "valueReferences" : "values");
        return 1;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] != instance->model->clock_vr) {
            hpdob_log(instance, HPDOB_LOG_ERROR, "%s: value reference %u is not a clock (%s has one clock, tick, value "
                      "reference %u)", name, vr[i], instance->model->name, instance->model->clock_vr);
            return 1;
        }
    }
    return 0;
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    CLOCKED_ONLY("fmi3GetClock");
    {
        ENTER(Get, "fmi3GetClock");
        if (check_clock_references(instance, "fmi3GetClock", vr, nvr, values)) return fail(instance);
        if (nvr > 0) {
            hpdob_log(instance, HPDOB_LOG_ERROR, "fmi3GetClock: tick is an input clock; fmi3GetClock is for output "
                      "clocks (the importer activates tick with fmi3SetClock)");
            return fail(instance);
        }
        return fmi3OK;
    }
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    size_t i;
    CLOCKED_ONLY("fmi3SetClock");
    {
        ENTER(SetClock, "fmi3SetClock");
        if (check_clock_references(instance, "fmi3SetClock", vr, nvr, values)) return fail(instance);
        for (i = 0; i < nvr; i++) {
            if (!values[i]) {  /* deactivated before fmi3UpdateDiscreteStates: the sample is not taken */
                instance->progress.tick_active = 0;
                instance->progress.tick_computed = 0;
            } else if (!instance->progress.tick_active) {
                if (hpdob_tick_check(instance, "fmi3SetClock")) return fail(instance);
                instance->progress.tick_active = 1;
                instance->progress.tick_computed = 0;
            }
        }
        return fmi3OK;
    }
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return not_provided(c, "fmi3GetNumberOfVariableDependencies", "providesPerElementDependencies = false");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return not_provided(c, "fmi3GetVariableDependencies", "providesPerElementDependencies = false");
}

/* ---- FMU state (hpdob_instance.c: one flat blob with a header) ------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    ENTER(GetFMUState, "fmi3GetFMUState");
    return hpdob_get_state(instance, "fmi3GetFMUState", FMUState) ? fail(instance) : fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    ENTER(SetFMUState, "fmi3SetFMUState");
    return hpdob_set_state(instance, "fmi3SetFMUState", FMUState) ? fail(instance) : fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    ENTER(FreeFMUState, "fmi3FreeFMUState");
    return hpdob_free_state(instance, "fmi3FreeFMUState", FMUState) ? fail(instance) : fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    ENTER(SerializedFMUStateSize, "fmi3SerializedFMUStateSize");
    return hpdob_serialized_size(instance, "fmi3SerializedFMUStateSize", FMUState, size) ? fail(instance) : fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    ENTER(SerializeFMUState, "fmi3SerializeFMUState");
    return hpdob_serialize(instance, "fmi3SerializeFMUState", FMUState, serializedState, size) ? fail(instance) : fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    ENTER(DeserializeFMUState, "fmi3DeserializeFMUState");
    return hpdob_deserialize(instance, "fmi3DeserializeFMUState", serializedState, size, FMUState) ? fail(instance) : fmi3OK;
}

/* ---- Co-Simulation --------------------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int refused;
    ENTER(DoStep, "fmi3DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn and "
                  "lastSuccessfulTime must not be NULL");
        return fail(instance);
    }
    refused = hpdob_do_step(instance, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;  /* the FMU never ends the simulation by itself */
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = instance->progress.last_successful_time;
    return refused ? fail(instance) : fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    if (!((HpdobInstance *)c) || !((HpdobInstance *)c)->model->clocked)
        return not_provided(c, "fmi3EnterStepMode", "no Event Mode: fmi3ExitInitializationMode enters Step Mode");
    {
        ENTER(EnterStepMode, "fmi3EnterStepMode");
        if (instance->progress.tick_active) {
            char t[32];
            hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': fmi3EnterStepMode with the clock tick of t = %s s (sample "
                      "%lld) active: call fmi3UpdateDiscreteStates first, which commits it", instance->model->name,
                      instance->instance_name, hpdob_repr(instance->progress.time, t),
                      (long long)instance->progress.next_sample);
            return fail(instance);
        }
        instance->progress.state = HPDOB_STEP_COMPLETE;
        return fmi3OK;
    }
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return not_provided(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder = 0");
}

/* ---- not provided: exported so that every function of the standard exists ------------------------ */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return not_provided(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives = false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return not_provided(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives = false");
}

#define CONSTANT_CLOCK "no tunable clock (clocked FMUs: tick is constant, interval Ts, shift 0)"

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return not_provided(c, "fmi3EnterConfigurationMode", "no structural parameters");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return not_provided(c, "fmi3ExitConfigurationMode", "no structural parameters");
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    size_t i;
    CLOCKED_ONLY("fmi3GetIntervalDecimal");
    {
        ENTER(GetInterval, "fmi3GetIntervalDecimal");
        if (check_clock_references(instance, "fmi3GetIntervalDecimal", vr, nvr, intervals) ||
            check_clock_references(instance, "fmi3GetIntervalDecimal", vr, nvr, qualifiers))
            return fail(instance);
        for (i = 0; i < nvr; i++) {  /* a constant clock: the interval of modelDescription.xml, never changed */
            intervals[i] = instance->model->variables[instance->model->ts_vr].start;
            qualifiers[i] = fmi3IntervalUnchanged;
        }
        return fmi3OK;
    }
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return not_provided(c, "fmi3GetIntervalFraction", "supportsFraction = false: use fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    size_t i;
    CLOCKED_ONLY("fmi3GetShiftDecimal");
    {
        ENTER(GetInterval, "fmi3GetShiftDecimal");
        if (check_clock_references(instance, "fmi3GetShiftDecimal", vr, nvr, shifts)) return fail(instance);
        for (i = 0; i < nvr; i++) shifts[i] = 0.0;  /* the first tick is at the start time */
        return fmi3OK;
    }
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return not_provided(c, "fmi3GetShiftFraction", "supportsFraction = false: use fmi3GetShiftDecimal");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    return not_provided(c, "fmi3SetIntervalDecimal", CONSTANT_CLOCK);
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return not_provided(c, "fmi3SetIntervalFraction", CONSTANT_CLOCK);
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return not_provided(c, "fmi3SetShiftDecimal", CONSTANT_CLOCK);
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return not_provided(c, "fmi3SetShiftFraction", CONSTANT_CLOCK);
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    CLOCKED_ONLY("fmi3EvaluateDiscreteStates");
    {
        ENTER(EvaluateDiscreteStates, "fmi3EvaluateDiscreteStates");  /* takes an active tick, commits nothing */
        if (instance->progress.tick_active && hpdob_tick_compute(instance, "fmi3EvaluateDiscreteStates"))
            return fail(instance);
        return fmi3OK;
    }
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    if (!c || !((HpdobInstance *)c)->model_exchange) CLOCKED_ONLY("fmi3UpdateDiscreteStates");
    {
        ENTER(UpdateDiscreteStates, "fmi3UpdateDiscreteStates");
        if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
            !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime) {
            hpdob_log(instance, HPDOB_LOG_ERROR, "fmi3UpdateDiscreteStates: no output argument may be NULL");
            return fail(instance);
        }
        if (instance->model_exchange) {  /* one pass: the time events of this instant, the next one */
            int defined;
            double next;
            if (hpdob_me_update(instance, "fmi3UpdateDiscreteStates", &defined, &next)) return fail(instance);
            *discreteStatesNeedUpdate = fmi3False;
            *terminateSimulation = fmi3False;
            *nominalsOfContinuousStatesChanged = fmi3False;
            *valuesOfContinuousStatesChanged = fmi3False;
            *nextEventTimeDefined = defined ? fmi3True : fmi3False;
            *nextEventTime = next;
            return fmi3OK;
        }
        if (instance->progress.tick_active) {  /* commit the tick: sample counter, observer/controller state */
            if (hpdob_tick_compute(instance, "fmi3UpdateDiscreteStates")) return fail(instance);
            hpdob_tick_commit(instance);
        }
        *discreteStatesNeedUpdate = fmi3False;  /* one sample per tick, no event iteration */
        *terminateSimulation = fmi3False;
        *nominalsOfContinuousStatesChanged = fmi3False;
        *valuesOfContinuousStatesChanged = fmi3False;
        *nextEventTimeDefined = fmi3False;  /* the ticks of the input clock are the importer's to schedule */
        *nextEventTime = 0.0;
        return fmi3OK;
    }
}
/* A Model Exchange function: refused by a Co-Simulation instance, else checked as every function. */
#define ME_ENTER(F, NAME)                                                                                       \
    HpdobInstance *instance;                                                                                   \
    if (c && !((HpdobInstance *)c)->model_exchange)                                                            \
        return not_provided(c, NAME, "a Model Exchange function; this instance is Co-Simulation or Scheduled "  \
                            "Execution (fmi3InstantiateModelExchange provides it)");                          \
    instance = enter(c, F_##F, NAME);                                                                          \
    if (!instance) return fmi3Error

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    ME_ENTER(EnterContinuousTimeMode, "fmi3EnterContinuousTimeMode");
    return hpdob_me_enter_continuous_time_mode(instance, "fmi3EnterContinuousTimeMode") ? fail(instance) : fmi3OK;
}
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    ME_ENTER(CompletedIntegratorStep, "fmi3CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "fmi3CompletedIntegratorStep: enterEventMode and terminateSimulation "
                  "must not be NULL");
        return fail(instance);
    }
    *enterEventMode = fmi3False;  /* time events only, announced by nextEventTime */
    *terminateSimulation = fmi3False;
    return fmi3OK;
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    ME_ENTER(SetTime, "fmi3SetTime");
    return hpdob_me_set_time(instance, "fmi3SetTime", time) ? fail(instance) : fmi3OK;
}
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    ME_ENTER(SetContinuousStates, "fmi3SetContinuousStates");
    return hpdob_me_set_states(instance, "fmi3SetContinuousStates", continuousStates, nContinuousStates)
               ? fail(instance) : fmi3OK;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates) {
    ME_ENTER(GetDerivatives, "fmi3GetContinuousStateDerivatives");
    return hpdob_me_get_derivatives(instance, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates)
               ? fail(instance) : fmi3OK;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    ME_ENTER(GetEventIndicators, "fmi3GetEventIndicators");
    return hpdob_me_check_states(instance, "fmi3GetEventIndicators", eventIndicators, nEventIndicators, 0,
                                 "nEventIndicators") ? fail(instance) : fmi3OK;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    ME_ENTER(GetContinuousStates, "fmi3GetContinuousStates");
    return hpdob_me_get_states(instance, "fmi3GetContinuousStates", continuousStates, nContinuousStates)
               ? fail(instance) : fmi3OK;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates) {
    ME_ENTER(GetNominals, "fmi3GetNominalsOfContinuousStates");
    return hpdob_me_get_nominals(instance, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates)
               ? fail(instance) : fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    ME_ENTER(GetNumberOf, "fmi3GetNumberOfEventIndicators");
    if (!nEventIndicators) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "fmi3GetNumberOfEventIndicators: nEventIndicators must not be NULL");
        return fail(instance);
    }
    *nEventIndicators = 0;  /* time events only */
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    ME_ENTER(GetNumberOf, "fmi3GetNumberOfContinuousStates");
    if (!nContinuousStates) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "fmi3GetNumberOfContinuousStates: nContinuousStates must not be NULL");
        return fail(instance);
    }
    *nContinuousStates = instance->model->n_states;
    return fmi3OK;
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    double before;
    if (!((HpdobInstance *)c) || !((HpdobInstance *)c)->scheduled)
        return not_provided(c, "fmi3ActivateModelPartition", "not instantiated for Scheduled Execution");
    {
        ENTER(ActivateModelPartition, "fmi3ActivateModelPartition");
        if (check_clock_references(instance, "fmi3ActivateModelPartition", &clockReference, 1, &activationTime))
            return fail(instance);
        before = instance->progress.time;  /* the activation time is the time: the tick due there, or refused */
        instance->progress.time = activationTime;
        if (hpdob_tick_check(instance, "fmi3ActivateModelPartition")) {
            instance->progress.time = before;
            return fail(instance);
        }
        instance->progress.tick_active = 1;
        if (hpdob_tick_compute(instance, "fmi3ActivateModelPartition")) {
            instance->progress.tick_active = 0;
            instance->progress.time = before;
            return fail(instance);
        }
        hpdob_tick_commit(instance);
        instance->progress.last_successful_time = activationTime;
        return fmi3OK;
    }
}
