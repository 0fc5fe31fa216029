/* fmi_host: a minimal FMI 2.0 / FMI 3.0 Co-Simulation host in C99, with no Python in its process.
 *
 * host.h declares what the four files share: the model description (host_description.c), one table
 * of version-neutral operations implemented by the FMI 2.0 and FMI 3.0 adapters (host_fmi2.c,
 * host_fmi3.c), and the Host record that main (fmi_host.c) owns.  Compiled against the FMI headers
 * that fmpy ships (fmpy/c-code); see tests/native/host/README.md. */
#ifndef HPDOB_FMI_HOST_H
#define HPDOB_FMI_HOST_H

#include <stddef.h>
#include <stdint.h>

enum { HOST_MAX_INSTANCES = 16, HOST_MAX_STATES = 32, HOST_MAX_BUFFERS = 32, HOST_MESSAGE = 2048 };

/* Statuses: 0..5 are the FMI statuses (same numbers in both standards; Pending is FMI 2.0 only);
 * NULL means fmi*Instantiate returned NULL; UNUSABLE a call the host could not make (function not
 * exported, empty instance slot). */
enum { HOST_OK = 0, HOST_WARNING, HOST_DISCARD, HOST_ERROR, HOST_FATAL, HOST_PENDING, HOST_NULL, HOST_UNUSABLE,
       HOST_N_STATUS };
extern const char *const HOST_STATUS_NAMES[HOST_N_STATUS];

/* Variable types of both standards (FMI 2.0 Real = Float64, Integer = Int32). */
typedef enum {
    VT_FLOAT64, VT_FLOAT32, VT_INT8, VT_UINT8, VT_INT16, VT_UINT16, VT_INT32, VT_UINT32, VT_INT64, VT_UINT64,
    VT_BOOLEAN, VT_UNSUPPORTED
} ValueType;

typedef union {
    double f;   /* Float64, Float32 */
    int64_t i;  /* signed integers and Boolean (0 or 1) */
    uint64_t u; /* unsigned integers */
} Value;

typedef struct {
    char *name;
    unsigned vr;
    ValueType type;
    char causality[24];
} ModelVariable;

typedef struct {
    int fmi_version; /* 2 or 3 */
    char *model_identifier;
    char *token; /* FMI 2.0 guid, FMI 3.0 instantiationToken */
    double start_time, stop_time, step_size;
    int has_start_time, has_stop_time, has_step_size;
    ModelVariable *variables;
    size_t n_variables;
    int has_co_simulation, has_model_exchange; /* the <CoSimulation> and <ModelExchange> elements */
    size_t n_states;     /* continuous states: <Derivatives> unknowns (FMI 2.0), <ContinuousStateDerivative> (3.0) */
    size_t n_event_indicators; /* numberOfEventIndicators */
    int has_event_mode;  /* FMI 3.0 CoSimulation hasEventMode="true": instantiated with eventModeUsed */
    int has_clock;       /* ... and its first <Clock> (an input clock activated at every step's start) */
    unsigned clock_vr;
} ModelDescription;

int md_read(const char *path, ModelDescription *md, char *error, size_t error_size);
void md_free(ModelDescription *md);
const ModelVariable *md_find(const ModelDescription *md, const char *name);
ValueType md_type_of(const char *element, int fmi_version);
const char *md_type_name(ValueType type, int fmi_version);

typedef struct {
    int event_handling_needed, terminate_simulation, early_return; /* FMI 3.0 only */
    double last_successful_time;
} StepInfo;

/* What fmi2NewDiscreteStates (fmi2EventInfo) / fmi3UpdateDiscreteStates return. */
typedef struct {
    int discrete_states_need_update, terminate_simulation, nominals_changed, values_changed;
    int next_event_time_defined;
    double next_event_time;
} EventInfo;

typedef struct Host Host;

/* One operation per FMI call, on instance slot `slot`; each returns a HOST_* status. */
typedef struct {
    /* model_exchange: fmi2Instantiate(fmi2ModelExchange) / fmi3InstantiateModelExchange, else Co-Simulation */
    int (*instantiate)(Host *h, int slot, const char *name, const char *token, int visible, int logging_on,
                       int model_exchange);
    int (*free_instance)(Host *h, int slot);
    int (*setup_experiment)(Host *h, int slot, int tolerance_defined, double tolerance, double start,
                            int stop_defined, double stop); /* FMI 2.0 only */
    int (*enter_initialization_mode)(Host *h, int slot, int tolerance_defined, double tolerance, double start,
                                     int stop_defined, double stop); /* FMI 2.0 ignores the arguments */
    int (*exit_initialization_mode)(Host *h, int slot);
    int (*do_step)(Host *h, int slot, double t, double dt, int no_set_state_prior, StepInfo *info);
    int (*terminate)(Host *h, int slot);
    int (*reset)(Host *h, int slot);
    int (*set_values)(Host *h, int slot, ValueType type, size_t n, const unsigned *vr, const Value *values);
    int (*get_values)(Host *h, int slot, ValueType type, size_t n, const unsigned *vr, Value *values);
    int (*get_state)(Host *h, int slot, void **state);
    int (*set_state)(Host *h, int slot, void *state);
    int (*free_state)(Host *h, int slot, void **state);
    int (*serialized_size)(Host *h, int slot, void *state, size_t *size);
    int (*serialize)(Host *h, int slot, void *state, unsigned char *buffer, size_t size);
    int (*deserialize)(Host *h, int slot, const unsigned char *buffer, size_t size, void **state);
    int (*set_debug_logging)(Host *h, int slot, int on, size_t n, const char *const *categories);
    int (*get_status)(Host *h, int slot, int boolean, int kind, Value *value); /* FMI 2.0 Get*Status */
    /* FMI 3.0 with Event Mode: activate input clock `clock`, fmi3UpdateDiscreteStates, fmi3EnterStepMode */
    int (*clock_tick)(Host *h, int slot, unsigned clock);
    int (*enter_event_mode)(Host *h, int slot);
    /* Model Exchange (both versions; FMI 2.0 NewDiscreteStates = FMI 3.0 UpdateDiscreteStates) */
    int (*set_time)(Host *h, int slot, double t);
    int (*new_discrete_states)(Host *h, int slot, EventInfo *info);
    int (*enter_continuous_time_mode)(Host *h, int slot);
    int (*completed_integrator_step)(Host *h, int slot, int no_set_state_prior, int *enter_event_mode,
                                     int *terminate_simulation);
    int (*set_continuous_states)(Host *h, int slot, const double *x, size_t n);
    int (*get_continuous_states)(Host *h, int slot, double *x, size_t n);
    int (*get_derivatives)(Host *h, int slot, double *dx, size_t n);
    int (*get_nominals)(Host *h, int slot, double *nominals, size_t n);
    int (*get_event_indicators)(Host *h, int slot, double *z, size_t n);
} FmiOps;

struct Host {
    const ModelDescription *md;
    const FmiOps *ops;
    void *library;
    void *api;                               /* the adapter's table of loaded functions */
    void *callbacks;                         /* FMI 2.0 fmi2CallbackFunctions (must outlive instances) */
    void *instances[HOST_MAX_INSTANCES];
    char *resource_location;                 /* FMI 2.0: file URI; FMI 3.0: directory path + '/' */
    int quiet_log;                           /* 1: do not print log messages */
    char last_message[HOST_MESSAGE];         /* the last message the FMU logged, with its instance */
};

/* The address of exported function `name`, or NULL (host platform layer, fmi_host.c). */
void *host_symbol(Host *h, const char *name);
/* Records and prints one log message (called by the adapters' logger callbacks). */
void host_log(Host *h, const char *instance, int status, const char *category, const char *message);

int fmi2_load(Host *h);
int fmi3_load(Host *h);
void fmi2_unload(Host *h);
void fmi3_unload(Host *h);

#endif
