/* FMI 3.0 adapter of fmi_host (Co-Simulation and Model Exchange): loads the fmi3* functions and
 * implements FmiOps. */
#include "host.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h"

/* Every scalar type of FMI 3.0 that the host handles: X(ValueType, fmi3 type name, Value member). */
#define FMI3_SCALAR_TYPES(X) \
    X(VT_FLOAT64, Float64, f) X(VT_FLOAT32, Float32, f) X(VT_INT8, Int8, i) X(VT_UINT8, UInt8, u) \
    X(VT_INT16, Int16, i) X(VT_UINT16, UInt16, u) X(VT_INT32, Int32, i) X(VT_UINT32, UInt32, u) \
    X(VT_INT64, Int64, i) X(VT_UINT64, UInt64, u) X(VT_BOOLEAN, Boolean, i)

#define ACCESSORS(vt, T, member) fmi3Get##T##TYPE *Get##T; fmi3Set##T##TYPE *Set##T;

typedef struct {
    fmi3InstantiateCoSimulationTYPE *InstantiateCoSimulation;
    fmi3InstantiateModelExchangeTYPE *InstantiateModelExchange;
    fmi3SetTimeTYPE *SetTime;
    fmi3EnterContinuousTimeModeTYPE *EnterContinuousTimeMode;
    fmi3CompletedIntegratorStepTYPE *CompletedIntegratorStep;
    fmi3SetContinuousStatesTYPE *SetContinuousStates;
    fmi3GetContinuousStatesTYPE *GetContinuousStates;
    fmi3GetContinuousStateDerivativesTYPE *GetContinuousStateDerivatives;
    fmi3GetNominalsOfContinuousStatesTYPE *GetNominalsOfContinuousStates;
    fmi3GetEventIndicatorsTYPE *GetEventIndicators;
    fmi3FreeInstanceTYPE *FreeInstance;
    fmi3EnterInitializationModeTYPE *EnterInitializationMode;
    fmi3ExitInitializationModeTYPE *ExitInitializationMode;
    fmi3DoStepTYPE *DoStep;
    fmi3TerminateTYPE *Terminate;
    fmi3ResetTYPE *Reset;
    fmi3GetFMUStateTYPE *GetFMUState;
    fmi3SetFMUStateTYPE *SetFMUState;
    fmi3FreeFMUStateTYPE *FreeFMUState;
    fmi3SerializedFMUStateSizeTYPE *SerializedFMUStateSize;
    fmi3SerializeFMUStateTYPE *SerializeFMUState;
    fmi3DeserializeFMUStateTYPE *DeserializeFMUState;
    fmi3SetDebugLoggingTYPE *SetDebugLogging;
    fmi3SetClockTYPE *SetClock;
    fmi3UpdateDiscreteStatesTYPE *UpdateDiscreteStates;
    fmi3EnterStepModeTYPE *EnterStepMode;
    fmi3EnterEventModeTYPE *EnterEventMode;
    FMI3_SCALAR_TYPES(ACCESSORS)
} Fmi3Api;

/* ISO C has no conversion from void * to a function pointer; copying the bytes is the POSIX way. */
#define LOAD(h, api, name) do { void *sym_ = host_symbol((h), "fmi3" #name); \
        memcpy(&(api)->name, &sym_, sizeof sym_); } while (0)

#define API(h) ((Fmi3Api *)(h)->api)
#define INSTANCE(h, slot) ((h)->instances[slot])
#define NEED(h, slot, fn) if (!API(h)->fn || !INSTANCE(h, slot)) return HOST_UNUSABLE

/* The instance name per slot, for the logger (FMI 3.0 passes only the environment). */
typedef struct {
    Host *host;
    char name[256];
} Environment;

static Environment environments[HOST_MAX_INSTANCES];

static void logger(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category,
                   fmi3String message)
{
    Environment *e = environment;
    host_log(e->host, e->name, (int)status, category, message ? message : "(null)");
}

static int instantiate(Host *h, int slot, const char *name, const char *token, int visible, int logging_on,
                       int model_exchange)
{
    if (model_exchange ? !API(h)->InstantiateModelExchange : !API(h)->InstantiateCoSimulation) {
        return HOST_UNUSABLE;
    }
    environments[slot].host = h;
    snprintf(environments[slot].name, sizeof environments[slot].name, "%s", name);
    if (model_exchange) {
        INSTANCE(h, slot) = API(h)->InstantiateModelExchange(name, token, h->resource_location, visible != 0,
                                                             logging_on != 0, &environments[slot], logger);
        return INSTANCE(h, slot) ? HOST_OK : HOST_NULL;
    }
    INSTANCE(h, slot) = API(h)->InstantiateCoSimulation(name, token, h->resource_location, visible != 0,
                                                        logging_on != 0, h->md->has_event_mode != 0, fmi3False,
                                                        NULL, 0,
                                                        &environments[slot], logger, NULL);
    return INSTANCE(h, slot) ? HOST_OK : HOST_NULL;
}

static int free_instance(Host *h, int slot)
{
    NEED(h, slot, FreeInstance);
    API(h)->FreeInstance(INSTANCE(h, slot));
    INSTANCE(h, slot) = NULL;
    return HOST_OK;
}

static int setup_experiment(Host *h, int slot, int tolerance_defined, double tolerance, double start,
                            int stop_defined, double stop)
{
    (void)h, (void)slot, (void)tolerance_defined, (void)tolerance, (void)start, (void)stop_defined, (void)stop;
    return HOST_UNUSABLE; /* folded into fmi3EnterInitializationMode */
}

static int enter_initialization_mode(Host *h, int slot, int tolerance_defined, double tolerance, double start,
                                     int stop_defined, double stop)
{
    NEED(h, slot, EnterInitializationMode);
    return API(h)->EnterInitializationMode(INSTANCE(h, slot), tolerance_defined != 0, tolerance, start,
                                           stop_defined != 0, stop);
}

static int exit_initialization_mode(Host *h, int slot)
{
    NEED(h, slot, ExitInitializationMode);
    return API(h)->ExitInitializationMode(INSTANCE(h, slot));
}

static int do_step(Host *h, int slot, double t, double dt, int no_set_state_prior, StepInfo *info)
{
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 last = 0.0;
    int status;
    memset(info, 0, sizeof *info);
    NEED(h, slot, DoStep);
    status = API(h)->DoStep(INSTANCE(h, slot), t, dt, no_set_state_prior != 0, &event, &terminate, &early, &last);
    info->event_handling_needed = event;
    info->terminate_simulation = terminate;
    info->early_return = early;
    info->last_successful_time = last;
    return status;
}

static int terminate(Host *h, int slot)
{
    NEED(h, slot, Terminate);
    return API(h)->Terminate(INSTANCE(h, slot));
}

static int reset(Host *h, int slot)
{
    NEED(h, slot, Reset);
    return API(h)->Reset(INSTANCE(h, slot));
}

#define SET_CASE(vt, T, member) \
    case vt: { \
        fmi3##T *x = calloc(n + 1, sizeof *x); \
        for (i = 0; x && i < n; i++) x[i] = (fmi3##T)values[i].member; \
        status = x && API(h)->Set##T ? API(h)->Set##T(INSTANCE(h, slot), vr, n, x, n) : HOST_UNUSABLE; \
        free(x); \
        break; \
    }

static int set_values(Host *h, int slot, ValueType type, size_t n, const unsigned *vr, const Value *values)
{
    int status = HOST_UNUSABLE;
    size_t i;
    if (!INSTANCE(h, slot)) {
        return HOST_UNUSABLE;
    }
    switch (type) {
        FMI3_SCALAR_TYPES(SET_CASE)
    default:
        break;
    }
    return status;
}

#define GET_CASE(vt, T, member) \
    case vt: { \
        fmi3##T *x = calloc(n + 1, sizeof *x); \
        status = x && API(h)->Get##T ? API(h)->Get##T(INSTANCE(h, slot), vr, n, x, n) : HOST_UNUSABLE; \
        for (i = 0; x && i < n; i++) values[i].member = x[i]; \
        free(x); \
        break; \
    }

static int get_values(Host *h, int slot, ValueType type, size_t n, const unsigned *vr, Value *values)
{
    int status = HOST_UNUSABLE;
    size_t i;
    if (!INSTANCE(h, slot)) {
        return HOST_UNUSABLE;
    }
    switch (type) {
        FMI3_SCALAR_TYPES(GET_CASE)
    default:
        break;
    }
    return status;
}

static int get_state(Host *h, int slot, void **state)
{
    NEED(h, slot, GetFMUState);
    return API(h)->GetFMUState(INSTANCE(h, slot), (fmi3FMUState *)state);
}

static int set_state(Host *h, int slot, void *state)
{
    NEED(h, slot, SetFMUState);
    return API(h)->SetFMUState(INSTANCE(h, slot), state);
}

static int free_state(Host *h, int slot, void **state)
{
    NEED(h, slot, FreeFMUState);
    return API(h)->FreeFMUState(INSTANCE(h, slot), (fmi3FMUState *)state);
}

static int serialized_size(Host *h, int slot, void *state, size_t *size)
{
    NEED(h, slot, SerializedFMUStateSize);
    return API(h)->SerializedFMUStateSize(INSTANCE(h, slot), state, size);
}

static int serialize(Host *h, int slot, void *state, unsigned char *buffer, size_t size)
{
    NEED(h, slot, SerializeFMUState);
    return API(h)->SerializeFMUState(INSTANCE(h, slot), state, buffer, size);
}

static int deserialize(Host *h, int slot, const unsigned char *buffer, size_t size, void **state)
{
    NEED(h, slot, DeserializeFMUState);
    return API(h)->DeserializeFMUState(INSTANCE(h, slot), buffer, size, (fmi3FMUState *)state);
}

static int set_debug_logging(Host *h, int slot, int on, size_t n, const char *const *categories)
{
    NEED(h, slot, SetDebugLogging);
    return API(h)->SetDebugLogging(INSTANCE(h, slot), on != 0, n, categories);
}

static int get_status(Host *h, int slot, int boolean, int kind, Value *value)
{
    (void)h, (void)slot, (void)boolean, (void)kind, (void)value;
    return HOST_UNUSABLE; /* FMI 3.0 returns these from fmi3DoStep */
}

/* One tick in Event Mode, the inputs already set: activate the clock, commit, back to Step Mode. */
static int clock_tick(Host *h, int slot, unsigned clock)
{
    const fmi3ValueReference vr[1] = {clock};
    const fmi3Clock active[1] = {fmi3ClockActive};
    fmi3Boolean need_update = fmi3False, terminate = fmi3False, nominals = fmi3False, values = fmi3False;
    fmi3Boolean next_defined = fmi3False;
    fmi3Float64 next_time = 0.0;
    int status;
    NEED(h, slot, SetClock);
    if (!API(h)->UpdateDiscreteStates || !API(h)->EnterStepMode) {
        return HOST_UNUSABLE;
    }
    if ((status = API(h)->SetClock(INSTANCE(h, slot), vr, 1, active)) != fmi3OK) {
        return status;
    }
    if ((status = API(h)->UpdateDiscreteStates(INSTANCE(h, slot), &need_update, &terminate, &nominals, &values,
                                               &next_defined, &next_time)) != fmi3OK) {
        return status;
    }
    if (need_update || terminate) {
        host_log(h, "fmi_host", HOST_ERROR, "host", "fmi3UpdateDiscreteStates asked for another update or to "
                 "terminate: this host runs one tick per step");
        return HOST_ERROR;
    }
    return API(h)->EnterStepMode(INSTANCE(h, slot));
}

static int enter_event_mode(Host *h, int slot)
{
    NEED(h, slot, EnterEventMode);
    return API(h)->EnterEventMode(INSTANCE(h, slot));
}

/* -- Model Exchange ------------------------------------------------------------------------------ */

static int set_time(Host *h, int slot, double t)
{
    NEED(h, slot, SetTime);
    return API(h)->SetTime(INSTANCE(h, slot), t);
}

static int new_discrete_states(Host *h, int slot, EventInfo *info)
{
    fmi3Boolean update = fmi3False, terminate = fmi3False, nominals = fmi3False, values = fmi3False;
    fmi3Boolean defined = fmi3False;
    fmi3Float64 next = 0.0;
    int status;
    memset(info, 0, sizeof *info);
    NEED(h, slot, UpdateDiscreteStates);
    status = API(h)->UpdateDiscreteStates(INSTANCE(h, slot), &update, &terminate, &nominals, &values, &defined,
                                          &next);
    info->discrete_states_need_update = update;
    info->terminate_simulation = terminate;
    info->nominals_changed = nominals;
    info->values_changed = values;
    info->next_event_time_defined = defined;
    info->next_event_time = next;
    return status;
}

static int enter_continuous_time_mode(Host *h, int slot)
{
    NEED(h, slot, EnterContinuousTimeMode);
    return API(h)->EnterContinuousTimeMode(INSTANCE(h, slot));
}

static int completed_integrator_step(Host *h, int slot, int no_set_state_prior, int *enter_event_mode,
                                     int *terminate_simulation)
{
    fmi3Boolean event = fmi3False, terminate = fmi3False;
    int status;
    *enter_event_mode = *terminate_simulation = 0;
    NEED(h, slot, CompletedIntegratorStep);
    status = API(h)->CompletedIntegratorStep(INSTANCE(h, slot), no_set_state_prior != 0, &event, &terminate);
    *enter_event_mode = event;
    *terminate_simulation = terminate;
    return status;
}

static int set_continuous_states(Host *h, int slot, const double *x, size_t n)
{
    NEED(h, slot, SetContinuousStates);
    return API(h)->SetContinuousStates(INSTANCE(h, slot), x, n);
}

/* The four getters of arrays of nx (or nz) reals, one shape. */
#define ARRAY_GETTER(fn, Name) \
    static int fn(Host *h, int slot, double *x, size_t n) \
    { \
        NEED(h, slot, Name); \
        return API(h)->Name(INSTANCE(h, slot), x, n); \
    }
ARRAY_GETTER(get_continuous_states, GetContinuousStates)
ARRAY_GETTER(get_derivatives, GetContinuousStateDerivatives)
ARRAY_GETTER(get_nominals, GetNominalsOfContinuousStates)
ARRAY_GETTER(get_event_indicators, GetEventIndicators)

static const FmiOps FMI3_OPS = {
    instantiate, free_instance, setup_experiment, enter_initialization_mode, exit_initialization_mode, do_step,
    terminate, reset, set_values, get_values, get_state, set_state, free_state, serialized_size, serialize,
    deserialize, set_debug_logging, get_status, clock_tick, enter_event_mode,
    set_time, new_discrete_states, enter_continuous_time_mode, completed_integrator_step, set_continuous_states,
    get_continuous_states, get_derivatives, get_nominals, get_event_indicators,
};

#define LOAD_ACCESSORS(vt, T, member) LOAD(h, api, Get##T); LOAD(h, api, Set##T);

int fmi3_load(Host *h)
{
    Fmi3Api *api = calloc(1, sizeof *api);
    if (!api) {
        return 0;
    }
    LOAD(h, api, InstantiateCoSimulation);
    LOAD(h, api, InstantiateModelExchange);
    LOAD(h, api, SetTime);
    LOAD(h, api, EnterContinuousTimeMode);
    LOAD(h, api, CompletedIntegratorStep);
    LOAD(h, api, SetContinuousStates);
    LOAD(h, api, GetContinuousStates);
    LOAD(h, api, GetContinuousStateDerivatives);
    LOAD(h, api, GetNominalsOfContinuousStates);
    LOAD(h, api, GetEventIndicators);
    LOAD(h, api, FreeInstance);
    LOAD(h, api, EnterInitializationMode);
    LOAD(h, api, ExitInitializationMode);
    LOAD(h, api, DoStep);
    LOAD(h, api, Terminate);
    LOAD(h, api, Reset);
    LOAD(h, api, GetFMUState);
    LOAD(h, api, SetFMUState);
    LOAD(h, api, FreeFMUState);
    LOAD(h, api, SerializedFMUStateSize);
    LOAD(h, api, SerializeFMUState);
    LOAD(h, api, DeserializeFMUState);
    LOAD(h, api, SetDebugLogging);
    LOAD(h, api, SetClock);
    LOAD(h, api, UpdateDiscreteStates);
    LOAD(h, api, EnterStepMode);
    LOAD(h, api, EnterEventMode);
    FMI3_SCALAR_TYPES(LOAD_ACCESSORS)
    h->api = api;
    h->ops = &FMI3_OPS;
    return api->FreeInstance
           && (h->md->has_co_simulation ? api->InstantiateCoSimulation && api->DoStep : 1)
           && (h->md->has_model_exchange ? api->InstantiateModelExchange && api->SetTime && api->UpdateDiscreteStates
                                           && api->GetContinuousStateDerivatives : 1);
}

void fmi3_unload(Host *h)
{
    free(h->api);
    h->api = NULL;
}
