/* The FMI 2.0 layer of every hpdob-fmu native FMU, Co-Simulation and Model Exchange, over the
 * instance core (Model Exchange: hpdob_model_exchange.c).
 *
 * Every function first checks the instance and the state machine (the tables `allowed` and
 * `allowed_me` below, from the FMI 2.0 standard's tables of allowed calls for Co-Simulation,
 * section 4.2.4, and Model Exchange, section 3.2.3), then its
 * arguments; a violation is logged (category logStatusError) and returns fmi2Error, after which the
 * instance is in the standard's `error` state: only fmi2Reset, fmi2FreeInstance, fmi2SetFMUstate
 * (with a state saved before), the getters (the values of the last good step, for diagnostics),
 * the status queries and the FMU-state bookkeeping are allowed.  fmi2Discard and fmi2Fatal are
 * never returned; a refused doStep (wrong step, skipped sample, past the stop time, non-finite
 * input or result) is fmi2Error with the reason in the log and the instance unchanged.
 * stepInProgress, stepFailed and stepCanceled are never entered (doStep is synchronous and never
 * discards), so fmi2GetBooleanStatus(fmi2Terminated) is always false: the FMU never terminates by
 * itself.
 */
#include "hpdob_fp_contract.h" /* first: the order of floating-point operations as written */
#include <string.h>

#include "fmi2Functions.h"
/* FMI2_FUNCTION_PREFIX (several FMUs in one program), applied whatever the copy of fmi2Functions.h:
 * FMPy's defines fmi2FullName(name) as plain name.  Every function name of the header is a macro
 * that expands fmi2FullName where it is used, so redefining it here prefixes every definition below. */
#ifdef FMI2_FUNCTION_PREFIX
#undef fmi2FullName
#define HPDOB_PASTE(a, b) a##b
#define HPDOB_PASTE_EXPANDED(a, b) HPDOB_PASTE(a, b)
#define fmi2FullName(name) HPDOB_PASTE_EXPANDED(FMI2_FUNCTION_PREFIX, name)
#endif
#include "hpdob_instance.h"

#define ANY_INSTANCE (HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | HPDOB_STEP_COMPLETE | HPDOB_TERMINATED | HPDOB_ERROR)
#define NOT_IN_ERROR (HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | HPDOB_STEP_COMPLETE | HPDOB_TERMINATED)
#define READABLE (HPDOB_INITIALIZATION_MODE | HPDOB_STEP_COMPLETE | HPDOB_TERMINATED | HPDOB_ERROR)
#define WRITABLE (HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | HPDOB_STEP_COMPLETE)
#define NEVER 0
/* Model Exchange */
#define ME_RUNNING (HPDOB_EVENT_MODE | HPDOB_CONTINUOUS_TIME_MODE)
#define ME_ANY (HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | ME_RUNNING | HPDOB_TERMINATED | HPDOB_ERROR)
#define ME_NOT_IN_ERROR (ME_ANY & ~HPDOB_ERROR)
#define ME_READABLE (HPDOB_INITIALIZATION_MODE | ME_RUNNING | HPDOB_TERMINATED | HPDOB_ERROR)

typedef enum {
    F_SetDebugLogging, F_FreeInstance, F_SetupExperiment, F_EnterInitializationMode, F_ExitInitializationMode,
    F_Terminate, F_Reset, F_GetReal, F_GetInteger, F_GetBoolean, F_GetString, F_SetReal, F_SetInteger,
    F_SetBoolean, F_SetString, F_GetFMUstate, F_SetFMUstate, F_FreeFMUstate, F_SerializedFMUstateSize,
    F_SerializeFMUstate, F_DeSerializeFMUstate, F_GetDirectionalDerivative, F_SetRealInputDerivatives,
    F_GetRealOutputDerivatives, F_DoStep, F_CancelStep, F_GetStatus, F_GetRealStatus, F_GetIntegerStatus,
    F_GetBooleanStatus, F_GetStringStatus, F_EnterEventMode, F_NewDiscreteStates, F_EnterContinuousTimeMode,
    F_CompletedIntegratorStep, F_SetTime, F_SetContinuousStates, F_GetDerivatives, F_GetEventIndicators,
    F_GetContinuousStates, F_GetNominalsOfContinuousStates, N_FUNCTIONS
} Function;

/* State x function -> allowed (FMI 2.0, Co-Simulation). */
static const int allowed[N_FUNCTIONS] = {
    [F_SetDebugLogging] = ANY_INSTANCE,
    [F_FreeInstance] = ANY_INSTANCE,
    [F_SetupExperiment] = HPDOB_INSTANTIATED,
    [F_EnterInitializationMode] = HPDOB_INSTANTIATED,
    [F_ExitInitializationMode] = HPDOB_INITIALIZATION_MODE,
    [F_Terminate] = HPDOB_STEP_COMPLETE,
    [F_Reset] = ANY_INSTANCE,
    [F_GetReal] = READABLE,
    [F_GetInteger] = READABLE,
    [F_GetBoolean] = READABLE,
    [F_GetString] = READABLE,
    [F_SetReal] = WRITABLE,       /* parameters only before ExitInitializationMode, inputs always: core */
    [F_SetInteger] = WRITABLE,
    [F_SetBoolean] = WRITABLE,
    [F_SetString] = WRITABLE,
    [F_GetFMUstate] = NOT_IN_ERROR,
    [F_SetFMUstate] = ANY_INSTANCE,
    [F_FreeFMUstate] = ANY_INSTANCE,
    [F_SerializedFMUstateSize] = ANY_INSTANCE,
    [F_SerializeFMUstate] = ANY_INSTANCE,
    [F_DeSerializeFMUstate] = ANY_INSTANCE,
    [F_GetDirectionalDerivative] = READABLE,   /* allowed, but not provided: fmi2Error */
    [F_SetRealInputDerivatives] = WRITABLE,    /* allowed, but canInterpolateInputs = false */
    [F_GetRealOutputDerivatives] = HPDOB_STEP_COMPLETE | HPDOB_TERMINATED | HPDOB_ERROR,
    [F_DoStep] = HPDOB_STEP_COMPLETE,
    [F_CancelStep] = NEVER,                    /* only in stepInProgress, never entered */
    [F_GetStatus] = HPDOB_STEP_COMPLETE | HPDOB_TERMINATED | HPDOB_ERROR,
    [F_GetRealStatus] = HPDOB_STEP_COMPLETE | HPDOB_TERMINATED | HPDOB_ERROR,
    [F_GetIntegerStatus] = HPDOB_STEP_COMPLETE | HPDOB_TERMINATED | HPDOB_ERROR,
    [F_GetBooleanStatus] = HPDOB_STEP_COMPLETE | HPDOB_TERMINATED | HPDOB_ERROR,
    [F_GetStringStatus] = HPDOB_STEP_COMPLETE | HPDOB_TERMINATED | HPDOB_ERROR,
};

/* State x function -> allowed (FMI 2.0, Model Exchange, section 3.2.3; the getters also in error, for
 * diagnostics, and the FMU-state functions as under Co-Simulation). */
static const int allowed_me[N_FUNCTIONS] = {
    [F_SetDebugLogging] = ME_ANY,
    [F_FreeInstance] = ME_ANY,
    [F_SetupExperiment] = HPDOB_INSTANTIATED,
    [F_EnterInitializationMode] = HPDOB_INSTANTIATED,
    [F_ExitInitializationMode] = HPDOB_INITIALIZATION_MODE,
    [F_Terminate] = ME_RUNNING,
    [F_Reset] = ME_ANY,
    [F_GetReal] = ME_READABLE,
    [F_GetInteger] = ME_READABLE,
    [F_GetBoolean] = ME_READABLE,
    [F_GetString] = ME_READABLE,
    [F_SetReal] = HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | ME_RUNNING, /* inputs in both modes: core */
    [F_SetInteger] = HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | HPDOB_EVENT_MODE,
    [F_SetBoolean] = HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | HPDOB_EVENT_MODE,
    [F_SetString] = HPDOB_INSTANTIATED | HPDOB_INITIALIZATION_MODE | HPDOB_EVENT_MODE,
    [F_GetFMUstate] = ME_NOT_IN_ERROR,
    [F_SetFMUstate] = ME_ANY,
    [F_FreeFMUstate] = ME_ANY,
    [F_SerializedFMUstateSize] = ME_ANY,
    [F_SerializeFMUstate] = ME_ANY,
    [F_DeSerializeFMUstate] = ME_ANY,
    [F_GetDirectionalDerivative] = ME_READABLE,  /* allowed, but not provided: fmi2Error */
    [F_EnterEventMode] = ME_RUNNING,
    [F_NewDiscreteStates] = HPDOB_EVENT_MODE,
    [F_EnterContinuousTimeMode] = HPDOB_EVENT_MODE,
    [F_CompletedIntegratorStep] = HPDOB_CONTINUOUS_TIME_MODE,
    [F_SetTime] = ME_RUNNING,
    [F_SetContinuousStates] = HPDOB_CONTINUOUS_TIME_MODE,
    [F_GetDerivatives] = ME_RUNNING | HPDOB_TERMINATED | HPDOB_ERROR,
    [F_GetEventIndicators] = HPDOB_INITIALIZATION_MODE | ME_RUNNING | HPDOB_TERMINATED | HPDOB_ERROR,
    [F_GetContinuousStates] = HPDOB_INITIALIZATION_MODE | ME_RUNNING | HPDOB_TERMINATED | HPDOB_ERROR,
    [F_GetNominalsOfContinuousStates] = ME_ANY & ~HPDOB_INITIALIZATION_MODE,
    /* the Co-Simulation functions (doStep, its statuses, input and output derivatives): never */
};

static const char *state_name(int state) {
    switch (state) {
    case HPDOB_INSTANTIATED: return "instantiated";
    case HPDOB_EVENT_MODE: return "eventMode";
    case HPDOB_CONTINUOUS_TIME_MODE: return "continuousTimeMode";
    case HPDOB_INITIALIZATION_MODE: return "initializationMode";
    case HPDOB_STEP_COMPLETE: return "stepComplete";
    case HPDOB_TERMINATED: return "terminated";
    default: return "error";
    }
}

static void allowed_states(int mask, char *text, size_t size) {
    static const int states[] = {HPDOB_INSTANTIATED, HPDOB_INITIALIZATION_MODE, HPDOB_STEP_COMPLETE,
                                 HPDOB_EVENT_MODE, HPDOB_CONTINUOUS_TIME_MODE, HPDOB_TERMINATED, HPDOB_ERROR};
    size_t i;
    text[0] = '\0';
    for (i = 0; i < sizeof states / sizeof states[0]; i++)
        if (mask & states[i]) {
            if (text[0]) strncat(text, " or ", size - strlen(text) - 1);
            strncat(text, state_name(states[i]), size - strlen(text) - 1);
        }
    if (!text[0]) strncat(text, "no state of this FMU", size - 1);
}

static void log_to_importer(HpdobInstance *instance, HpdobLogLevel level, const char *category, const char *message) {
    static const fmi2Status status_of[] = {fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal};
    fmi2CallbackLogger logger = (fmi2CallbackLogger)instance->callback;
    if (logger) logger(instance->environment, instance->instance_name, status_of[level], category, "%s", message);
}

/* The instance if `name` may be called now; otherwise NULL (logged, and the instance enters error). */
static HpdobInstance *enter(fmi2Component c, Function f, const char *name) {
    HpdobInstance *instance = (HpdobInstance *)c;
    char states[160];
    int mask;
    if (!instance) return NULL;
    mask = instance->model_exchange ? allowed_me[f] : allowed[f];
    if (mask == 0 && instance->model_exchange) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': %s is a Co-Simulation function; this instance is Model "
                  "Exchange (fmi2Instantiate with fmi2ModelExchange)", instance->model->name, instance->instance_name,
                  name);
        instance->progress.state = HPDOB_ERROR;
        return NULL;
    }
    if (!(mask & instance->progress.state)) {
        allowed_states(mask, states, sizeof states);
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': %s is not allowed in state %s (FMI 2.0 %s state "
                  "machine: only in %s)", instance->model->name, instance->instance_name, name,
                  state_name(instance->progress.state), instance->model_exchange ? "Model Exchange" : "Co-Simulation",
                  states);
        instance->progress.state = HPDOB_ERROR;
        return NULL;
    }
    return instance;
}

static fmi2Status fail(HpdobInstance *instance) {
    instance->progress.state = HPDOB_ERROR;
    return fmi2Error;
}

#define ENTER(F)                                           \
    HpdobInstance *instance = enter(c, F_##F, "fmi2" #F); \
    if (!instance) return fmi2Error

static fmi2Status not_provided(HpdobInstance *instance, const char *name, const char *why) {
    hpdob_log(instance, HPDOB_LOG_ERROR, "%s: not provided by %s (%s)", name, instance->model->name, why);
    return fail(instance);
}

/* ---- common functions ---------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    ENTER(SetDebugLogging);
    return hpdob_set_debug_logging(instance, loggingOn, nCategories, categories) ? fail(instance) : fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    HpdobInstance *instance;
    const char *problem = NULL;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->logger) return NULL;  /* nobody to tell */
    if (!instanceName || !instanceName[0]) problem = "instanceName must be a non-empty string";
    else if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange)
        problem = "fmuType must be fmi2ModelExchange or fmi2CoSimulation";
    else if (!fmuGUID || strcmp(fmuGUID, hpdob_model.token) != 0) problem = "fmuGUID does not match this binary";
    if (problem) {
        functions->logger(functions->componentEnvironment, instanceName ? instanceName : "", fmi2Error,
                          "logStatusError", "%s: fmi2Instantiate: %s (expected GUID %s, got %s)", hpdob_model.name,
                          problem, hpdob_model.token, fmuGUID ? fmuGUID : "NULL");
        return NULL;
    }
    instance = hpdob_instance_new(&hpdob_model, instanceName, loggingOn);
    if (!instance) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "%s: fmi2Instantiate: out of memory", hpdob_model.name);
        return NULL;
    }
    instance->model_exchange = fmuType == fmi2ModelExchange;
    instance->progress.model_exchange = instance->model_exchange;
    instance->log_message = log_to_importer;
    instance->environment = functions->componentEnvironment;
    instance->callback = (void (*)(void))functions->logger;
    return instance;
}

void fmi2FreeInstance(fmi2Component c) {
    HpdobInstance *instance = enter(c, F_FreeInstance, "fmi2FreeInstance");
    hpdob_instance_free(instance);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER(SetupExperiment);
    (void)toleranceDefined;
    (void)tolerance;
    return hpdob_setup_experiment(instance, "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime)
               ? fail(instance) : fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ENTER(EnterInitializationMode);
    instance->progress.state = HPDOB_INITIALIZATION_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ENTER(ExitInitializationMode);
    if (hpdob_exit_initialization(instance, "fmi2ExitInitializationMode")) return fail(instance);
    if (instance->model_exchange)  /* Event Mode at the start time: the initial event */
        return hpdob_me_exit_initialization(instance, "fmi2ExitInitializationMode") ? fail(instance) : fmi2OK;
    instance->progress.state = HPDOB_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ENTER(Terminate);
    instance->progress.state = HPDOB_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    ENTER(Reset);
    hpdob_instance_reset(instance);
    return fmi2OK;
}

/* ---- variables ----------------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    const double *current;
    ENTER(GetReal);
    if (hpdob_check_access(instance, "fmi2GetReal", HPDOB_REAL, vr, nvr, value, 0) ||
        hpdob_tick_take_for_get(instance, "fmi2GetReal", vr, nvr) ||
        hpdob_me_refresh_derivatives(instance, "fmi2GetReal", vr, nvr))
        return fail(instance);
    current = hpdob_visible_values(instance);
    for (i = 0; i < nvr; i++) value[i] = current[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t i;
    ENTER(GetInteger);
    if (hpdob_check_access(instance, "fmi2GetInteger", HPDOB_INTEGER, vr, nvr, value, 0)) return fail(instance);
    for (i = 0; i < nvr; i++) value[i] = (fmi2Integer)instance->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    size_t i;
    ENTER(GetBoolean);
    if (hpdob_check_access(instance, "fmi2GetBoolean", HPDOB_BOOLEAN, vr, nvr, value, 0)) return fail(instance);
    for (i = 0; i < nvr; i++) value[i] = instance->values[vr[i]] != 0.0 ? fmi2True : fmi2False;
    return fmi2OK;
}

static fmi2Status no_strings(HpdobInstance *instance, const char *name, const fmi2ValueReference vr[], size_t nvr,
                             const void *value) {
    if (nvr == 0) return fmi2OK;
    if (!vr || !value) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: %s must not be NULL (nvr = %lu)", name, !vr ? "vr" : "value",
                  (unsigned long)nvr);
    } else {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: value reference %u is not a String variable (%s has none)", name,
                  vr[0], instance->model->name);
    }
    return fail(instance);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    ENTER(GetString);
    return no_strings(instance, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t i;
    ENTER(SetReal);
    if (hpdob_check_access(instance, "fmi2SetReal", HPDOB_REAL, vr, nvr, value, 1)) return fail(instance);
    for (i = 0; i < nvr; i++) instance->values[vr[i]] = value[i];
    if (nvr > 0) instance->progress.tick_computed = 0;  /* an active sample is taken again with these inputs */
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    size_t i;
    ENTER(SetInteger);
    if (hpdob_check_access(instance, "fmi2SetInteger", HPDOB_INTEGER, vr, nvr, value, 1)) return fail(instance);
    for (i = 0; i < nvr; i++) instance->values[vr[i]] = (double)value[i];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    size_t i;
    ENTER(SetBoolean);
    if (hpdob_check_access(instance, "fmi2SetBoolean", HPDOB_BOOLEAN, vr, nvr, value, 1)) return fail(instance);
    for (i = 0; i < nvr; i++) instance->values[vr[i]] = value[i] ? 1.0 : 0.0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    ENTER(SetString);
    return no_strings(instance, "fmi2SetString", vr, nvr, value);
}

/* ---- FMU state (hpdob_instance.c: one flat blob with a header) ------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER(GetFMUstate);
    return hpdob_get_state(instance, "fmi2GetFMUstate", FMUstate) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ENTER(SetFMUstate);
    return hpdob_set_state(instance, "fmi2SetFMUstate", FMUstate) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER(FreeFMUstate);
    return hpdob_free_state(instance, "fmi2FreeFMUstate", FMUstate) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    ENTER(SerializedFMUstateSize);
    return hpdob_serialized_size(instance, "fmi2SerializedFMUstateSize", FMUstate, size) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    ENTER(SerializeFMUstate);
    return hpdob_serialize(instance, "fmi2SerializeFMUstate", FMUstate, serializedState, size) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    ENTER(DeSerializeFMUstate);
    return hpdob_deserialize(instance, "fmi2DeSerializeFMUstate", serializedState, size, FMUstate) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    ENTER(GetDirectionalDerivative);
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return not_provided(instance, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative = false");
}

/* ---- Co-Simulation --------------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    ENTER(SetRealInputDerivatives);
    (void)vr, (void)nvr, (void)order, (void)value;
    return not_provided(instance, "fmi2SetRealInputDerivatives", "canInterpolateInputs = false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    ENTER(GetRealOutputDerivatives);
    (void)vr, (void)nvr, (void)order, (void)value;
    return not_provided(instance, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder = 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ENTER(DoStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    return hpdob_do_step(instance, currentCommunicationPoint, communicationStepSize) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER(CancelStep);
    return fmi2OK;  /* unreachable: the table allows it in no state of this FMU */
}

/* A status this FMU cannot give: fmi2Discard, as the standard says for unavailable status information. */
static fmi2Status no_status(HpdobInstance *instance, const char *name, int kind) {
    hpdob_log(instance, HPDOB_LOG_DISCARD, "%s: status kind %d is not available (doStep never returns fmi2Pending)",
              name, kind);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    ENTER(GetStatus);
    (void)value;
    return no_status(instance, "fmi2GetStatus", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ENTER(GetRealStatus);
    if (!value) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "fmi2GetRealStatus: value must not be NULL");
        return fail(instance);
    }
    if (s != fmi2LastSuccessfulTime) return no_status(instance, "fmi2GetRealStatus", (int)s);
    *value = instance->progress.last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    ENTER(GetIntegerStatus);
    (void)value;
    return no_status(instance, "fmi2GetIntegerStatus", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ENTER(GetBooleanStatus);
    if (!value) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "fmi2GetBooleanStatus: value must not be NULL");
        return fail(instance);
    }
    if (s != fmi2Terminated) return no_status(instance, "fmi2GetBooleanStatus", (int)s);
    *value = fmi2False;  /* the FMU never ends the simulation by itself */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    ENTER(GetStringStatus);
    (void)value;
    return no_status(instance, "fmi2GetStringStatus", (int)s);
}

/* ---- Model Exchange (hpdob_model_exchange.c) ------------------------------------------------------- */

/* A Model Exchange function: refused by a Co-Simulation instance, else checked as every function. */
#define ME_ENTER(F)                                                                                            \
    HpdobInstance *instance = (HpdobInstance *)c;                                                             \
    if (instance && !instance->model_exchange)                                                                 \
        return not_provided(instance, "fmi2" #F, "a Model Exchange function; this instance is Co-Simulation "   \
                            "(fmi2Instantiate with fmi2CoSimulation)");                                       \
    instance = enter(c, F_##F, "fmi2" #F);                                                                    \
    if (!instance) return fmi2Error

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ME_ENTER(EnterEventMode);
    return hpdob_me_enter_event_mode(instance, "fmi2EnterEventMode") ? fail(instance) : fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    int defined;
    double next;
    ME_ENTER(NewDiscreteStates);
    if (!eventInfo) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "fmi2NewDiscreteStates: fmi2eventInfo must not be NULL");
        return fail(instance);
    }
    if (hpdob_me_update(instance, "fmi2NewDiscreteStates", &defined, &next)) return fail(instance);
    eventInfo->newDiscreteStatesNeeded = fmi2False;  /* one pass: the events of an instant need no iteration */
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = defined ? fmi2True : fmi2False;
    eventInfo->nextEventTime = next;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ME_ENTER(EnterContinuousTimeMode);
    return hpdob_me_enter_continuous_time_mode(instance, "fmi2EnterContinuousTimeMode") ? fail(instance) : fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    ME_ENTER(CompletedIntegratorStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "fmi2CompletedIntegratorStep: enterEventMode and terminateSimulation "
                  "must not be NULL");
        return fail(instance);
    }
    *enterEventMode = fmi2False;  /* time events only, announced by nextEventTime */
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ME_ENTER(SetTime);
    return hpdob_me_set_time(instance, "fmi2SetTime", time) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    ME_ENTER(SetContinuousStates);
    return hpdob_me_set_states(instance, "fmi2SetContinuousStates", x, nx) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    ME_ENTER(GetDerivatives);
    return hpdob_me_get_derivatives(instance, "fmi2GetDerivatives", derivatives, nx) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    ME_ENTER(GetEventIndicators);
    return hpdob_me_check_states(instance, "fmi2GetEventIndicators", eventIndicators, ni, 0,
                                 "the number of event indicators") ? fail(instance) : fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    ME_ENTER(GetContinuousStates);
    return hpdob_me_get_states(instance, "fmi2GetContinuousStates", x, nx) ? fail(instance) : fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    ME_ENTER(GetNominalsOfContinuousStates);
    return hpdob_me_get_nominals(instance, "fmi2GetNominalsOfContinuousStates", x_nominal, nx) ? fail(instance)
                                                                                                  : fmi2OK;
}
