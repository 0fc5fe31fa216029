/* The instance core shared by the FMI 2.0 and FMI 3.0 layers of every hpdob-fmu FMU.
 *
 * An instance holds the values of all variables (one double per variable, in value-reference
 * order: Integer and Boolean values are exact in a double), the model's own data (parameters and
 * state structs of fmu_src/native/model_library, laid out by the per-FMU glue in fmus/<Name>.c), the
 * co-simulation bookkeeping (start and stop time, sample counter, end of the last step) and the
 * logging switches.  Everything is allocated at instantiation; a doStep works on a second copy
 * of values and data and commits it by swapping only when the whole step succeeded, so a refused
 * step leaves the instance exactly as the last good step left it.
 *
 * Nothing here knows an FMI type: the version layers (hpdob_fmi2.c, hpdob_fmi3.c) own the state
 * machine tables, translate statuses and call the importer's logger through `log_message`.
 */
#ifndef HPDOB_INSTANCE_H
#define HPDOB_INSTANCE_H

#include <stddef.h>
#include <stdint.h>

#include "hpdob_status.h"

typedef enum { HPDOB_REAL = 0, HPDOB_INTEGER = 1, HPDOB_BOOLEAN = 2 } HpdobType;
/* HPDOB_LOCAL: a state derivative of the Model Exchange interface (read-only, computed when read). */
typedef enum { HPDOB_PARAMETER = 0, HPDOB_INPUT = 1, HPDOB_OUTPUT = 2, HPDOB_LOCAL = 3 } HpdobCausality;

/* One row of the variable table, generated into hpdob_variables.h (by hpdob_fmu.fmus.native.codegen
 * from the FMU's declaration in hpdob_fmu/core/fmu_variables.py). */
typedef struct {
    const char *name;
    unsigned int vr;            /* value reference = index into the values array */
    HpdobType type;
    HpdobCausality causality;
    double start;               /* parameters and inputs: the start value; outputs: value before init */
    int has_low, has_high, low_open, high_open;
    double low, high;
    const char *bound_message;  /* "must satisfy 0 < g < 2" / "must be > 0": the tail of a bound error */
} HpdobVariable;

/* States of the co-simulation state machine; each FMI layer maps its standard's states onto these. */
typedef enum {
    HPDOB_INSTANTIATED = 1 << 0,
    HPDOB_INITIALIZATION_MODE = 1 << 1,
    HPDOB_STEP_COMPLETE = 1 << 2,   /* FMI 2.0 stepComplete, FMI 3.0 Step Mode */
    HPDOB_TERMINATED = 1 << 3,
    HPDOB_ERROR = 1 << 4,           /* after an fmi2Error/fmi3Error: fmi?Reset or a stored state recovers */
    HPDOB_EVENT_MODE = 1 << 5,      /* FMI 3.0 Event Mode (clocked FMUs only) */
    HPDOB_CLOCK_ACTIVATION_MODE = 1 << 6, /* FMI 3.0 Scheduled Execution (clocked FMUs only) */
    HPDOB_CONTINUOUS_TIME_MODE = 1 << 7   /* Model Exchange (both versions); its Event Mode is HPDOB_EVENT_MODE */
} HpdobState;

typedef enum { HPDOB_LOG_OK, HPDOB_LOG_WARNING, HPDOB_LOG_DISCARD, HPDOB_LOG_ERROR, HPDOB_LOG_FATAL } HpdobLogLevel;

struct HpdobInstance;

/* The per-FMU glue (fmus/<Name>.c): its variable table and three hooks over caller-owned data. */
typedef struct {
    const char *name;             /* model identifier */
    const char *token;            /* GUID / instantiation token (generated) */
    const HpdobVariable *variables;
    size_t n_variables;
    int fixed_step;               /* 1: one doStep = one sample of period values[ts_vr] */
    unsigned int ts_vr;
    int clocked;                  /* 1: FMI 3.0 Event Mode; a sample is taken at each tick of the input clock */
    unsigned int clock_vr;        /* its value reference (FMI 3.0 only); interval = start value of Ts */
    size_t data_size;             /* bytes of the model's parameter and state structs */
    /* Core parameters from the bound-checked values (the model's hpdob_make_*). */
    HpdobStatus (*setup)(const double *values, void *data, HpdobReason *why);
    /* Outputs before the first step, written into values; t0 = start time. */
    HpdobStatus (*initial)(double *values, double t0, void *data, HpdobReason *why);
    /* One step [t, t + h]; k = index of the sample it processes (fixed-step FMUs). */
    HpdobStatus (*step)(double *values, int64_t k, double t, double h, void *data, HpdobReason *why);
    /* Model Exchange.  A fixed-step FMU has no continuous states and no hooks here: its time events
     * are the samples t_start + k Ts, each taken by `step` as a doStep from t_k would (hpdob_me_*).
     * A continuous FMU (n_states > 0) has states values[state_vrs[i]] and derivatives
     * values[derivative_vrs[i]], and these hooks (NULL for the fixed-step FMUs): */
    size_t n_states;
    const unsigned int *state_vrs, *derivative_vrs;
    /* dx = f(t, x, inputs) from values (the states and inputs as set). */
    HpdobStatus (*derivatives)(const double *values, double t, const void *data, double *dx, HpdobReason *why);
    /* At fmi?EnterEventMode: keep what the event needs of the values before it (the held inputs). */
    void (*enter_event)(const double *values, void *data);
    /* The time events due at t: their effect on values and data; an event passed is an error. */
    HpdobStatus (*event)(double *values, double t, void *data, HpdobReason *why);
    /* The next time event not yet handled: 1 and *t, or 0 if there is none. */
    int (*next_event)(const double *values, const void *data, double *t);
} HpdobModel;

typedef void (*HpdobLogFunction)(struct HpdobInstance *instance, HpdobLogLevel level, const char *category,
                                 const char *message);

enum { HPDOB_CATEGORY_WARNING, HPDOB_CATEGORY_DISCARD, HPDOB_CATEGORY_ERROR, HPDOB_CATEGORY_FATAL,
       HPDOB_CATEGORY_ALL, HPDOB_N_CATEGORIES };
HPDOB_DATA const char *const hpdob_log_categories[HPDOB_N_CATEGORIES];

/* Where an instance is in its life: its state-machine state, the experiment's times, the next
 * sample and the end of the last accepted step.  An FMU state holds it besides the values and
 * the model data: all of it, memcpy'd. */
typedef struct {
    int state;
    int initialized;
    int has_stop_time;
    double start_time, stop_time;
    int64_t next_sample;          /* fixed-step: index of the sample the next doStep processes */
    double time;                  /* continuous and clocked: end of the last accepted step */
    double last_successful_time;
    int tick_active;              /* clocked: the input clock ticked at `time`, sample next_sample not committed */
    int tick_computed;            /* clocked: next_values/next_data hold that sample (cleared by input changes) */
    int model_exchange;           /* instantiated as Model Exchange (time = the importer's fmi?SetTime) */
    int event_pending;            /* Model Exchange, Event Mode: the events at `time` not handled yet */
} HpdobProgress;

typedef struct HpdobInstance {
    const HpdobModel *model;
    char *instance_name;
    HpdobLogFunction log_message;
    const char *setup_function;   /* where the stop time came from, for messages: fmi2SetupExperiment, ... */
    void *environment;            /* the importer's componentEnvironment / instanceEnvironment */
    void (*callback)(void);       /* the importer's logger (cast back by the layer), called by log_message */
    int logging_on;
    int scheduled;                /* FMI 3.0: instantiated for Scheduled Execution */
    int model_exchange;           /* instantiated as Model Exchange */
    int log_category[HPDOB_N_CATEGORIES];
    HpdobProgress progress;
    double *values;               /* current values, n_variables */
    unsigned char *data;          /* current model data, data_size bytes */
    double *next_values;          /* scratch copies a doStep works on */
    unsigned char *next_data;
} HpdobInstance;

/* The one model of this FMU, defined by the glue fmus/<Name>.c. */
HPDOB_DATA const HpdobModel hpdob_model;

/* Lifecycle.  NULL on failure to allocate.  */
HPDOB_API HpdobInstance *hpdob_instance_new(const HpdobModel *model, const char *instance_name, int logging_on);
HPDOB_API void hpdob_instance_free(HpdobInstance *instance);
HPDOB_API void hpdob_instance_reset(HpdobInstance *instance);   /* back to Instantiated with the start values */

/* Logging: printf-style message; errors are prefixed "<model> '<instance>': ". */
HPDOB_API void hpdob_log(HpdobInstance *instance, HpdobLogLevel level, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
HPDOB_API int hpdob_set_debug_logging(HpdobInstance *instance, int logging_on, size_t n, const char *const categories[]);

/* Variables. */
HPDOB_API const HpdobVariable *hpdob_variable(const HpdobInstance *instance, unsigned int vr);
/* Checks a get (setting = 0) or set of nvr values of `type` before any is touched: NULL arrays, unknown
 * references, wrong types, outputs and fixed parameters that may not be set now.  The layers then
 * read or write instance->values[vr[i]] themselves, converting to their types. */
HPDOB_API int hpdob_check_access(HpdobInstance *instance, const char *function, HpdobType type, const unsigned int vr[],
                       size_t nvr, const void *values, int setting);

/* Co-simulation. Each returns 0 on success; on failure it has logged the reason (status Error). */
HPDOB_API int hpdob_setup_experiment(HpdobInstance *instance, const char *function, double start_time, int has_stop_time,
                           double stop_time);
HPDOB_API int hpdob_exit_initialization(HpdobInstance *instance, const char *function);
HPDOB_API int hpdob_do_step(HpdobInstance *instance, double t, double h);   /* clocked: advances time only */

/* Clocked FMUs (model->clocked), FMI 3.0 Event Mode at time progress.time.  A tick is the sample
 * next_sample, taken by the same model->step as a doStep of the unclocked FMU at that time:
 * hpdob_tick_check refuses a tick off the grid t_start + k Ts, a skipped or a repeated one;
 * hpdob_tick_compute takes the sample from the current inputs into next_values/next_data (once
 * until an input changes); hpdob_tick_commit makes it the current state and the next sample due. */
HPDOB_API int hpdob_tick_check(HpdobInstance *instance, const char *function);
HPDOB_API int hpdob_tick_compute(HpdobInstance *instance, const char *function);
HPDOB_API void hpdob_tick_commit(HpdobInstance *instance);
/* Before a get of vr: while a tick (or a Model Exchange sample) is active and not yet taken from the
 * current inputs, a get of any output takes it first. */
HPDOB_API int hpdob_tick_take_for_get(HpdobInstance *instance, const char *function, const unsigned int vr[],
                                      size_t nvr);
/* The values the getters see: the computed tick's while one is active, else the committed ones. */
HPDOB_API const double *hpdob_visible_values(const HpdobInstance *instance);

/* Model Exchange (instance->model_exchange), both versions; each returns 0 on success, else it has
 * logged the reason (status Error).  Time is progress.time.  Event Mode at `time`: a fixed-step FMU
 * whose sample k is due there (within GRID_TOLERANCE Ts of t_start + k Ts) has it active as a clocked
 * FMU's tick (a get of an output takes it from the inputs as they are; hpdob_me_update commits it);
 * a continuous FMU handles its time events (model->event) in hpdob_me_update. */
HPDOB_API int hpdob_me_exit_initialization(HpdobInstance *instance, const char *function);
HPDOB_API int hpdob_me_set_time(HpdobInstance *instance, const char *function, double t);
HPDOB_API int hpdob_me_enter_event_mode(HpdobInstance *instance, const char *function);
/* One pass of the event iteration: the events at `time`, then the next event time (*defined = 0: none). */
HPDOB_API int hpdob_me_update(HpdobInstance *instance, const char *function, int *defined, double *next_time);
HPDOB_API int hpdob_me_enter_continuous_time_mode(HpdobInstance *instance, const char *function);
HPDOB_API int hpdob_me_check_states(HpdobInstance *instance, const char *function, const void *array, size_t n,
                                    size_t expected, const char *what);
HPDOB_API int hpdob_me_get_derivatives(HpdobInstance *instance, const char *function, double dx[], size_t n);
HPDOB_API int hpdob_me_get_states(HpdobInstance *instance, const char *function, double x[], size_t n);
HPDOB_API int hpdob_me_get_nominals(HpdobInstance *instance, const char *function, double nominals[], size_t n);
HPDOB_API int hpdob_me_set_states(HpdobInstance *instance, const char *function, const double x[], size_t n);
/* Before a get of any of vr: refresh the derivative variables among them (values[derivative_vrs]). */
HPDOB_API int hpdob_me_refresh_derivatives(HpdobInstance *instance, const char *function, const unsigned int vr[],
                                           size_t nvr);

/* FMU state: one flat, pointer-free blob with a header naming the format, the model and the token. */
HPDOB_API size_t hpdob_state_size(const HpdobInstance *instance);
HPDOB_API void hpdob_state_write(const HpdobInstance *instance, unsigned char *blob);
HPDOB_API int hpdob_state_check(HpdobInstance *instance, const char *function, const unsigned char *blob, size_t size);
HPDOB_API void hpdob_state_read(HpdobInstance *instance, const unsigned char *blob);
/* The FMU-state functions of both standards over such blobs (0 on success, else logged). */
HPDOB_API int hpdob_get_state(HpdobInstance *instance, const char *function, void **state);
HPDOB_API int hpdob_set_state(HpdobInstance *instance, const char *function, const void *state);
HPDOB_API int hpdob_free_state(HpdobInstance *instance, const char *function, void **state);
HPDOB_API int hpdob_serialized_size(HpdobInstance *instance, const char *function, const void *state, size_t *size);
HPDOB_API int hpdob_serialize(HpdobInstance *instance, const char *function, const void *state, void *bytes, size_t size);
HPDOB_API int hpdob_deserialize(HpdobInstance *instance, const char *function, const void *bytes, size_t size, void **state);

#endif
