/* FMI 2.0 adapter of fmi_host (Co-Simulation and Model Exchange): loads the fmi2* functions and
 * implements FmiOps. */
#include "host.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2DoStepTYPE *DoStep;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2EnterEventModeTYPE *EnterEventMode;
    fmi2NewDiscreteStatesTYPE *NewDiscreteStates;
    fmi2EnterContinuousTimeModeTYPE *EnterContinuousTimeMode;
    fmi2CompletedIntegratorStepTYPE *CompletedIntegratorStep;
    fmi2SetTimeTYPE *SetTime;
    fmi2SetContinuousStatesTYPE *SetContinuousStates;
    fmi2GetContinuousStatesTYPE *GetContinuousStates;
    fmi2GetDerivativesTYPE *GetDerivatives;
    fmi2GetNominalsOfContinuousStatesTYPE *GetNominalsOfContinuousStates;
    fmi2GetEventIndicatorsTYPE *GetEventIndicators;
} Fmi2Api;

/* ISO C has no conversion from void * to a function pointer; copying the bytes is the POSIX way. */
#define LOAD(h, api, name) do { void *sym_ = host_symbol((h), "fmi2" #name); \
        memcpy(&(api)->name, &sym_, sizeof sym_); } while (0)

static void logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    char text[HOST_MESSAGE];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "(null)", args); /* FMI 2.0: a printf format */
    va_end(args);
    host_log((Host *)environment, instance, (int)status, category, text);
}

#define API(h) ((Fmi2Api *)(h)->api)
#define COMPONENT(h, slot) ((h)->instances[slot])
#define NEED(h, slot, fn) if (!API(h)->fn || !COMPONENT(h, slot)) return HOST_UNUSABLE

static int instantiate(Host *h, int slot, const char *name, const char *token, int visible, int logging_on,
                       int model_exchange)
{
    if (!API(h)->Instantiate) {
        return HOST_UNUSABLE;
    }
    COMPONENT(h, slot) = API(h)->Instantiate(name, model_exchange ? fmi2ModelExchange : fmi2CoSimulation, token,
                                             h->resource_location,
                                             (const fmi2CallbackFunctions *)h->callbacks, visible, logging_on);
    return COMPONENT(h, slot) ? HOST_OK : HOST_NULL;
}

static int free_instance(Host *h, int slot)
{
    NEED(h, slot, FreeInstance);
    API(h)->FreeInstance(COMPONENT(h, slot));
    COMPONENT(h, slot) = NULL;
    return HOST_OK;
}

static int setup_experiment(Host *h, int slot, int tolerance_defined, double tolerance, double start,
                            int stop_defined, double stop)
{
    NEED(h, slot, SetupExperiment);
    return API(h)->SetupExperiment(COMPONENT(h, slot), tolerance_defined, tolerance, start, stop_defined, stop);
}

static int enter_initialization_mode(Host *h, int slot, int tolerance_defined, double tolerance, double start,
                                     int stop_defined, double stop)
{
    (void)tolerance_defined, (void)tolerance, (void)start, (void)stop_defined, (void)stop;
    NEED(h, slot, EnterInitializationMode);
    return API(h)->EnterInitializationMode(COMPONENT(h, slot));
}

static int exit_initialization_mode(Host *h, int slot)
{
    NEED(h, slot, ExitInitializationMode);
    return API(h)->ExitInitializationMode(COMPONENT(h, slot));
}

static int do_step(Host *h, int slot, double t, double dt, int no_set_state_prior, StepInfo *info)
{
    memset(info, 0, sizeof *info);
    NEED(h, slot, DoStep);
    return API(h)->DoStep(COMPONENT(h, slot), t, dt, no_set_state_prior);
}

static int terminate(Host *h, int slot)
{
    NEED(h, slot, Terminate);
    return API(h)->Terminate(COMPONENT(h, slot));
}

static int reset(Host *h, int slot)
{
    NEED(h, slot, Reset);
    return API(h)->Reset(COMPONENT(h, slot));
}

static int set_values(Host *h, int slot, ValueType type, size_t n, const unsigned *vr, const Value *values)
{
    int status = HOST_UNUSABLE;
    size_t i;
    if (!COMPONENT(h, slot)) {
        return HOST_UNUSABLE;
    }
    if (type == VT_FLOAT64 && API(h)->SetReal) {
        fmi2Real *x = calloc(n + 1, sizeof *x);
        for (i = 0; x && i < n; i++) {
            x[i] = values[i].f;
        }
        status = x ? API(h)->SetReal(COMPONENT(h, slot), vr, n, x) : HOST_UNUSABLE;
        free(x);
    } else if ((type == VT_INT32 && API(h)->SetInteger) || (type == VT_BOOLEAN && API(h)->SetBoolean)) {
        fmi2Integer *x = calloc(n + 1, sizeof *x); /* fmi2Boolean is an int as well */
        for (i = 0; x && i < n; i++) {
            x[i] = (fmi2Integer)values[i].i;
        }
        status = !x ? HOST_UNUSABLE
               : type == VT_INT32 ? API(h)->SetInteger(COMPONENT(h, slot), vr, n, x)
                                  : API(h)->SetBoolean(COMPONENT(h, slot), vr, n, x);
        free(x);
    }
    return status;
}

static int get_values(Host *h, int slot, ValueType type, size_t n, const unsigned *vr, Value *values)
{
    int status = HOST_UNUSABLE;
    size_t i;
    if (!COMPONENT(h, slot)) {
        return HOST_UNUSABLE;
    }
    if (type == VT_FLOAT64 && API(h)->GetReal) {
        fmi2Real *x = calloc(n + 1, sizeof *x);
        status = x ? API(h)->GetReal(COMPONENT(h, slot), vr, n, x) : HOST_UNUSABLE;
        for (i = 0; x && i < n; i++) {
            values[i].f = x[i];
        }
        free(x);
    } else if ((type == VT_INT32 && API(h)->GetInteger) || (type == VT_BOOLEAN && API(h)->GetBoolean)) {
        fmi2Integer *x = calloc(n + 1, sizeof *x);
        status = !x ? HOST_UNUSABLE
               : type == VT_INT32 ? API(h)->GetInteger(COMPONENT(h, slot), vr, n, x)
                                  : API(h)->GetBoolean(COMPONENT(h, slot), vr, n, x);
        for (i = 0; x && i < n; i++) {
            values[i].i = x[i];
        }
        free(x);
    }
    return status;
}

static int get_state(Host *h, int slot, void **state)
{
    NEED(h, slot, GetFMUstate);
    return API(h)->GetFMUstate(COMPONENT(h, slot), (fmi2FMUstate *)state);
}

static int set_state(Host *h, int slot, void *state)
{
    NEED(h, slot, SetFMUstate);
    return API(h)->SetFMUstate(COMPONENT(h, slot), state);
}

static int free_state(Host *h, int slot, void **state)
{
    NEED(h, slot, FreeFMUstate);
    return API(h)->FreeFMUstate(COMPONENT(h, slot), (fmi2FMUstate *)state);
}

static int serialized_size(Host *h, int slot, void *state, size_t *size)
{
    NEED(h, slot, SerializedFMUstateSize);
    return API(h)->SerializedFMUstateSize(COMPONENT(h, slot), state, size);
}

static int serialize(Host *h, int slot, void *state, unsigned char *buffer, size_t size)
{
    NEED(h, slot, SerializeFMUstate);
    return API(h)->SerializeFMUstate(COMPONENT(h, slot), state, (fmi2Byte *)buffer, size);
}

static int deserialize(Host *h, int slot, const unsigned char *buffer, size_t size, void **state)
{
    NEED(h, slot, DeSerializeFMUstate);
    return API(h)->DeSerializeFMUstate(COMPONENT(h, slot), (const fmi2Byte *)buffer, size, (fmi2FMUstate *)state);
}

static int set_debug_logging(Host *h, int slot, int on, size_t n, const char *const *categories)
{
    NEED(h, slot, SetDebugLogging);
    return API(h)->SetDebugLogging(COMPONENT(h, slot), on, n, categories);
}

static int get_status(Host *h, int slot, int boolean, int kind, Value *value)
{
    int status;
    if (boolean) {
        fmi2Boolean b = fmi2False;
        NEED(h, slot, GetBooleanStatus);
        status = API(h)->GetBooleanStatus(COMPONENT(h, slot), (fmi2StatusKind)kind, &b);
        value->i = b;
    } else {
        fmi2Real r = 0.0;
        NEED(h, slot, GetRealStatus);
        status = API(h)->GetRealStatus(COMPONENT(h, slot), (fmi2StatusKind)kind, &r);
        value->f = r;
    }
    return status;
}

static int clock_tick(Host *h, int slot, unsigned clock)
{
    (void)h, (void)slot, (void)clock;
    return HOST_UNUSABLE; /* FMI 2.0 has no clocks */
}

static int enter_event_mode(Host *h, int slot)
{
    NEED(h, slot, EnterEventMode);
    return API(h)->EnterEventMode(COMPONENT(h, slot));
}

/* -- Model Exchange ------------------------------------------------------------------------------ */

static int set_time(Host *h, int slot, double t)
{
    NEED(h, slot, SetTime);
    return API(h)->SetTime(COMPONENT(h, slot), t);
}

static int new_discrete_states(Host *h, int slot, EventInfo *info)
{
    fmi2EventInfo e;
    int status;
    memset(info, 0, sizeof *info);
    memset(&e, 0, sizeof e);
    NEED(h, slot, NewDiscreteStates);
    status = API(h)->NewDiscreteStates(COMPONENT(h, slot), &e);
    info->discrete_states_need_update = e.newDiscreteStatesNeeded;
    info->terminate_simulation = e.terminateSimulation;
    info->nominals_changed = e.nominalsOfContinuousStatesChanged;
    info->values_changed = e.valuesOfContinuousStatesChanged;
    info->next_event_time_defined = e.nextEventTimeDefined;
    info->next_event_time = e.nextEventTime;
    return status;
}

static int enter_continuous_time_mode(Host *h, int slot)
{
    NEED(h, slot, EnterContinuousTimeMode);
    return API(h)->EnterContinuousTimeMode(COMPONENT(h, slot));
}

static int completed_integrator_step(Host *h, int slot, int no_set_state_prior, int *enter_event_mode,
                                     int *terminate_simulation)
{
    fmi2Boolean event = fmi2False, terminate = fmi2False;
    int status;
    *enter_event_mode = *terminate_simulation = 0;
    NEED(h, slot, CompletedIntegratorStep);
    status = API(h)->CompletedIntegratorStep(COMPONENT(h, slot), no_set_state_prior, &event, &terminate);
    *enter_event_mode = event;
    *terminate_simulation = terminate;
    return status;
}

static int set_continuous_states(Host *h, int slot, const double *x, size_t n)
{
    NEED(h, slot, SetContinuousStates);
    return API(h)->SetContinuousStates(COMPONENT(h, slot), x, n);
}

/* The four getters of arrays of nx (or nz) reals, one shape. */
#define ARRAY_GETTER(fn, Name) \
    static int fn(Host *h, int slot, double *x, size_t n) \
    { \
        NEED(h, slot, Name); \
        return API(h)->Name(COMPONENT(h, slot), x, n); \
    }
ARRAY_GETTER(get_continuous_states, GetContinuousStates)
ARRAY_GETTER(get_derivatives, GetDerivatives)
ARRAY_GETTER(get_nominals, GetNominalsOfContinuousStates)
ARRAY_GETTER(get_event_indicators, GetEventIndicators)

static const FmiOps FMI2_OPS = {
    instantiate, free_instance, setup_experiment, enter_initialization_mode, exit_initialization_mode, do_step,
    terminate, reset, set_values, get_values, get_state, set_state, free_state, serialized_size, serialize,
    deserialize, set_debug_logging, get_status, clock_tick, enter_event_mode,
    set_time, new_discrete_states, enter_continuous_time_mode, completed_integrator_step, set_continuous_states,
    get_continuous_states, get_derivatives, get_nominals, get_event_indicators,
};

int fmi2_load(Host *h)
{
    Fmi2Api *api = calloc(1, sizeof *api);
    fmi2CallbackFunctions *callbacks = calloc(1, sizeof *callbacks);
    if (!api || !callbacks) {
        free(api);
        free(callbacks);
        return 0;
    }
    LOAD(h, api, Instantiate);
    LOAD(h, api, FreeInstance);
    LOAD(h, api, SetupExperiment);
    LOAD(h, api, EnterInitializationMode);
    LOAD(h, api, ExitInitializationMode);
    LOAD(h, api, DoStep);
    LOAD(h, api, Terminate);
    LOAD(h, api, Reset);
    LOAD(h, api, SetReal);
    LOAD(h, api, SetInteger);
    LOAD(h, api, SetBoolean);
    LOAD(h, api, GetReal);
    LOAD(h, api, GetInteger);
    LOAD(h, api, GetBoolean);
    LOAD(h, api, GetFMUstate);
    LOAD(h, api, SetFMUstate);
    LOAD(h, api, FreeFMUstate);
    LOAD(h, api, SerializedFMUstateSize);
    LOAD(h, api, SerializeFMUstate);
    LOAD(h, api, DeSerializeFMUstate);
    LOAD(h, api, SetDebugLogging);
    LOAD(h, api, GetRealStatus);
    LOAD(h, api, GetBooleanStatus);
    LOAD(h, api, EnterEventMode);
    LOAD(h, api, NewDiscreteStates);
    LOAD(h, api, EnterContinuousTimeMode);
    LOAD(h, api, CompletedIntegratorStep);
    LOAD(h, api, SetTime);
    LOAD(h, api, SetContinuousStates);
    LOAD(h, api, GetContinuousStates);
    LOAD(h, api, GetDerivatives);
    LOAD(h, api, GetNominalsOfContinuousStates);
    LOAD(h, api, GetEventIndicators);
    callbacks->logger = logger;
    callbacks->allocateMemory = calloc;
    callbacks->freeMemory = free;
    callbacks->stepFinished = NULL;
    callbacks->componentEnvironment = h;
    h->api = api;
    h->callbacks = callbacks;
    h->ops = &FMI2_OPS;
    return api->Instantiate && api->FreeInstance && (h->md->has_co_simulation ? api->DoStep != NULL : 1)
           && (h->md->has_model_exchange ? api->NewDiscreteStates && api->SetTime && api->GetDerivatives : 1);
}

void fmi2_unload(Host *h)
{
    free(h->api);
    free(h->callbacks);
    h->api = h->callbacks = NULL;
}
