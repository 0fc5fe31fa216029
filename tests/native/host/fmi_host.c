/* fmi_host: runs an unpacked FMI 2.0 or FMI 3.0 FMU, Co-Simulation or Model Exchange, with no Python
 * in the process.
 *
 * Simulation:  fmi_host [options] FMU_DIR [NAME=VALUE | VR=VALUE ...]
 *   --input CSV     a "time,<input>..." table; the row with the largest time <= t_k is set before the
 *                   doStep at t_k (and the first row in initialization mode)
 *   --output CSV    "time,<every output>" with %.17g, one row after initialization and one per step
 *   --start T --stop T --step H   default: the DefaultExperiment
 *   --binary PATH   the shared library to load instead of binaries/<platform>/<modelIdentifier>
 *   --quiet         do not print the FMU's log messages
 *   --interface cs|me   Co-Simulation (the default if the FMU has it) or Model Exchange: the host
 *                   integrates with fixed-step RK4 between the FMU's time events (see README.md)
 *   --substeps N    Model Exchange: RK4 sub-steps per segment (default: the FMU's n_substeps, else 2)
 *   The time grid and the calls are fmpy's simulate_fmu's (t_k = start + k*H, step t_(k+1) - t_k,
 *   setupExperiment with the stop time, parameters before and inputs inside initialization mode),
 *   so that its output can be compared with fmpy's bit for bit.  Exit status 1 on any status other
 *   than OK (the status name and the FMU's last message are printed), 2 on a usage or file error.
 *
 * Call script:  fmi_host --script FILE [--binary PATH] [--quiet] FMU_DIR
 *   one FMI call per line (see README.md and host_script.c); exit status 1 if a call's status
 *   differs from the one the line expects. */
#if !defined(_WIN32) && !defined(_XOPEN_SOURCE)
#define _XOPEN_SOURCE 700 /* realpath, dlopen */
#endif
#include "host.h"
#include "host_script.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#define HOST_LIBRARY_SUFFIX ".dll"
#else
#include <dlfcn.h>
#endif

#if defined(_WIN32)
#define FMI2_PLATFORM "win64"
#define FMI3_PLATFORM "x86_64-windows"
#elif defined(__APPLE__)
#define HOST_LIBRARY_SUFFIX ".dylib"
#define FMI2_PLATFORM "darwin64"
#if defined(__aarch64__)
#define FMI3_PLATFORM "aarch64-darwin"
#else
#define FMI3_PLATFORM "x86_64-darwin"
#endif
#else
#define HOST_LIBRARY_SUFFIX ".so"
#if defined(__aarch64__)
#define FMI2_PLATFORM "linux64"
#define FMI3_PLATFORM "aarch64-linux"
#else
#define FMI2_PLATFORM "linux64"
#define FMI3_PLATFORM "x86_64-linux"
#endif
#endif

const char *const HOST_STATUS_NAMES[HOST_N_STATUS] = {"OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING",
                                                      "NULL", "UNUSABLE"};

void *host_symbol(Host *h, const char *name)
{
#ifdef _WIN32
    FARPROC f = GetProcAddress((HMODULE)h->library, name);
    void *p;
    memcpy(&p, &f, sizeof p);
    return p;
#else
    return dlsym(h->library, name);
#endif
}

void host_log(Host *h, const char *instance, int status, const char *category, const char *message)
{
    const char *name = status >= 0 && status < HOST_N_STATUS ? HOST_STATUS_NAMES[status] : "?";
    snprintf(h->last_message, sizeof h->last_message, "%s [%s] %s", instance ? instance : "", category ? category : "",
             message ? message : "");
    if (!h->quiet_log) {
        fprintf(stderr, "log: %s %s [%s] %s\n", instance ? instance : "", name, category ? category : "",
                message ? message : "");
    }
}

static char *concat(const char *a, const char *b, const char *c, const char *d)
{
    size_t n = strlen(a) + strlen(b) + strlen(c) + strlen(d) + 1;
    char *s = malloc(n);
    if (s) {
        snprintf(s, n, "%s%s%s%s", a, b, c, d);
    }
    return s;
}

static int open_library(Host *h, const char *path)
{
#ifdef _WIN32
    h->library = (void *)LoadLibraryA(path);
    if (!h->library) {
        fprintf(stderr, "fmi_host: cannot load %s (error %lu)\n", path, (unsigned long)GetLastError());
    }
#else
    h->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h->library) {
        fprintf(stderr, "fmi_host: cannot load %s: %s\n", path, dlerror());
    }
#endif
    return h->library != NULL;
}

static void close_library(Host *h)
{
    if (!h->library) {
        return;
    }
#ifdef _WIN32
    FreeLibrary((HMODULE)h->library);
#else
    dlclose(h->library);
#endif
    h->library = NULL;
}

/* -- CSV input and output ------------------------------------------------------------------------ */

typedef struct {
    size_t n_columns, n_rows;
    const ModelVariable **columns; /* the input variable of each column after "time" */
    double *values;                /* row-major, n_rows x (1 + n_columns) */
} InputTable;

static int read_input(const char *path, const ModelDescription *md, InputTable *table)
{
    FILE *f = fopen(path, "r");
    char line[1 << 16];
    char *token;
    size_t capacity = 0;
    memset(table, 0, sizeof *table);
    if (!f || !fgets(line, sizeof line, f)) {
        fprintf(stderr, "fmi_host: cannot read the header of input file %s\n", path);
        if (f) {
            fclose(f);
        }
        return 0;
    }
    line[strcspn(line, "\r\n")] = '\0';
    token = strtok(line, ",");
    if (!token || strcmp(token, "time") != 0) {
        fprintf(stderr, "fmi_host: %s: expected \"time\" as the first column but was \"%s\"\n", path,
                token ? token : "");
        fclose(f);
        return 0;
    }
    while ((token = strtok(NULL, ",")) != NULL) {
        const ModelVariable *v = md_find(md, token);
        if (!v || strcmp(v->causality, "input") != 0 || v->type == VT_UNSUPPORTED) {
            fprintf(stderr, "fmi_host: %s: column \"%s\" is not an input of the FMU\n", path, token);
            fclose(f);
            free(table->columns);
            return 0;
        }
        table->columns = realloc(table->columns, (table->n_columns + 1) * sizeof *table->columns);
        table->columns[table->n_columns++] = v;
    }
    while (fgets(line, sizeof line, f)) {
        size_t c, width = table->n_columns + 1;
        char *p = line, *end;
        if (strspn(line, " \t\r\n") == strlen(line)) {
            continue;
        }
        if (table->n_rows + 1 > capacity) {
            capacity = capacity ? 2 * capacity : 256;
            table->values = realloc(table->values, capacity * width * sizeof *table->values);
        }
        for (c = 0; c < width; c++) {
            table->values[table->n_rows * width + c] = strtod(p, &end);
            if (end == p || (c + 1 < width && *end != ',')) {
                fprintf(stderr, "fmi_host: %s: row %lu: expected %lu numbers\n", path,
                        (unsigned long)table->n_rows + 1, (unsigned long)width);
                fclose(f);
                return 0;
            }
            p = end + 1;
        }
        table->n_rows++;
    }
    fclose(f);
    return 1;
}

static int isclose(double a, double b) /* Python's math.isclose with its defaults, as fmpy uses it */
{
    return a == b || fabs(a - b) <= 1e-9 * fmax(fabs(a), fabs(b));
}

static int apply_inputs(Host *h, const InputTable *table, double t)
{
    size_t row = 0, c, width = table->n_columns + 1;
    if (table->n_rows == 0) {
        return HOST_OK;
    }
    while (row + 1 < table->n_rows && (table->values[(row + 1) * width] < t || isclose(t, table->values[(row + 1) * width]))) {
        row++;
    }
    for (c = 0; c < table->n_columns; c++) {
        const ModelVariable *v = table->columns[c];
        Value value;
        double x = table->values[row * width + 1 + c];
        int status;
        if (v->type == VT_FLOAT64 || v->type == VT_FLOAT32) {
            value.f = x;
        } else {
            value.i = (int64_t)x;
        }
        status = h->ops->set_values(h, 0, v->type, 1, &v->vr, &value);
        if (status != HOST_OK) {
            return status;
        }
    }
    return HOST_OK;
}

static int write_outputs(Host *h, FILE *out, double t)
{
    size_t i;
    fprintf(out, "%.17g", t);
    for (i = 0; i < h->md->n_variables; i++) {
        const ModelVariable *v = &h->md->variables[i];
        Value value;
        int status;
        if (strcmp(v->causality, "output") != 0) {
            continue;
        }
        status = h->ops->get_values(h, 0, v->type, 1, &v->vr, &value);
        if (status != HOST_OK) {
            return status;
        }
        if (v->type == VT_FLOAT64 || v->type == VT_FLOAT32) {
            fprintf(out, ",%.17g", value.f);
        } else if (v->type == VT_UINT8 || v->type == VT_UINT16 || v->type == VT_UINT32 || v->type == VT_UINT64) {
            fprintf(out, ",%llu", (unsigned long long)value.u);
        } else {
            fprintf(out, ",%lld", (long long)value.i);
        }
    }
    fputc('\n', out);
    return HOST_OK;
}

/* -- simulation ------------------------------------------------------------------------------------ */

static int fail(Host *h, const char *call, int status, double t)
{
    fprintf(stderr, "fmi_host: %s at t = %.17g returned %s: %s\n", call, t,
            status >= 0 && status < HOST_N_STATUS ? HOST_STATUS_NAMES[status] : "?",
            h->last_message[0] ? h->last_message : "(the FMU logged no message)");
    return 1;
}

/* Parses "NAME=VALUE" or "VR=VALUE" and sets it on instance 0. */
static int set_parameter(Host *h, const char *assignment)
{
    char name[256];
    const char *equals = strchr(assignment, '=');
    const ModelVariable *v = NULL;
    Value value;
    char *end;
    size_t i, n = equals ? (size_t)(equals - assignment) : 0;
    if (!equals || n == 0 || n >= sizeof name) {
        fprintf(stderr, "fmi_host: expected NAME=VALUE or VR=VALUE but was \"%s\"\n", assignment);
        return -1;
    }
    memcpy(name, assignment, n);
    name[n] = '\0';
    v = md_find(h->md, name);
    if (!v) {
        unsigned long vr = strtoul(name, &end, 10);
        for (i = 0; *end == '\0' && i < h->md->n_variables; i++) {
            if (h->md->variables[i].vr == vr && h->md->variables[i].type != VT_UNSUPPORTED) {
                v = &h->md->variables[i];
                break;
            }
        }
    }
    if (!v || v->type == VT_UNSUPPORTED) {
        fprintf(stderr, "fmi_host: \"%s\" is neither a variable name nor a value reference of the FMU\n", name);
        return -1;
    }
    if (v->type == VT_FLOAT64 || v->type == VT_FLOAT32) {
        value.f = strtod(equals + 1, &end);
    } else if (v->type == VT_BOOLEAN && (strcmp(equals + 1, "true") == 0 || strcmp(equals + 1, "false") == 0)) {
        value.i = equals[1] == 't';
        end = (char *)equals + strlen(equals);
    } else {
        value.i = strtoll(equals + 1, &end, 10);
    }
    if (*end != '\0' || end == equals + 1) {
        fprintf(stderr, "fmi_host: %s: \"%s\" is not a %s value\n", name, equals + 1,
                md_type_name(v->type, h->md->fmi_version));
        return -1;
    }
    return h->ops->set_values(h, 0, v->type, 1, &v->vr, &value);
}

typedef struct {
    const char *input, *output, *binary, *script;
    double start, stop, step;
    int has_start, has_stop, has_step;
    int model_exchange;  /* --interface me */
    long substeps;       /* --substeps N (0: the default) */
    char **assignments;
    int n_assignments;
} Options;

/* -- Model Exchange: events and fixed-step RK4 ------------------------------------------------------- */

enum { MAX_EVENT_ITERATIONS = 100, MAX_EVENTS_PER_STEP = 100000 };

/* An event at time t counts as at the end of a segment within this (ME protocol: 1e-12 max(1, |t|)). */
static double event_tolerance(double t)
{
    return 1e-12 * fmax(1.0, fabs(t));
}

typedef struct {
    size_t nx;
    double *x, *k1, *k2, *k3, *k4, *stage; /* the states, the four RK4 slopes, a stage's states */
    long substeps;                          /* RK4 sub-steps per segment */
    EventInfo event;                        /* the last fmi*NewDiscreteStates: the next time event */
    const char *call;                       /* the FMI call that failed */
    double call_time;
} MeRun;

static void me_free(MeRun *r)
{
    free(r->x);
    free(r->k1);
    free(r->k2);
    free(r->k3);
    free(r->k4);
    free(r->stage);
}

static int me_alloc(MeRun *r, size_t nx)
{
    size_t n = nx ? nx : 1;
    memset(r, 0, sizeof *r);
    r->nx = nx;
    r->x = calloc(n, sizeof *r->x);
    r->k1 = calloc(n, sizeof *r->k1);
    r->k2 = calloc(n, sizeof *r->k2);
    r->k3 = calloc(n, sizeof *r->k3);
    r->k4 = calloc(n, sizeof *r->k4);
    r->stage = calloc(n, sizeof *r->stage);
    return r->x && r->k1 && r->k2 && r->k3 && r->k4 && r->stage;
}

/* Records which call returned `status` at time t (for the caller's message); passes the status on. */
static int me_check(MeRun *r, const char *call, double t, int status)
{
    if (status != HOST_OK) {
        r->call = call;
        r->call_time = t;
    }
    return status;
}

/* dx = f(t, x): fmi*SetTime, fmi*SetContinuousStates, fmi*GetDerivatives. */
static int me_derivatives(Host *h, MeRun *r, double t, const double *x, double *dx)
{
    int status;
    if ((status = me_check(r, "SetTime", t, h->ops->set_time(h, 0, t))) != HOST_OK
        || (status = me_check(r, "SetContinuousStates", t, h->ops->set_continuous_states(h, 0, x, r->nx))) != HOST_OK) {
        return status;
    }
    return me_check(r, "GetDerivatives", t, h->ops->get_derivatives(h, 0, dx, r->nx));
}

/* Classical RK4 with r->substeps sub-steps over [ts, ts + H], the arithmetic of the Co-Simulation
 * plant's integrator: sub-step times ts + i dt (never accumulated), stages x + half k1, x + half k2,
 * x + dt k3, and x + sixth (k1 + 2 (k2 + k3) + k4). */
static int me_rk4(Host *h, MeRun *r, double ts, double H)
{
    double dt = H / (double)r->substeps, half = 0.5 * dt, sixth = dt / 6.0;
    long i;
    size_t j;
    int status;
    for (i = 0; i < r->substeps; i++) {
        double t = ts + (double)i * dt, t_mid = t + half, t_end = ts + (double)(i + 1) * dt;
        if ((status = me_derivatives(h, r, t, r->x, r->k1)) != HOST_OK) return status;
        for (j = 0; j < r->nx; j++) r->stage[j] = r->x[j] + half * r->k1[j];
        if ((status = me_derivatives(h, r, t_mid, r->stage, r->k2)) != HOST_OK) return status;
        for (j = 0; j < r->nx; j++) r->stage[j] = r->x[j] + half * r->k2[j];
        if ((status = me_derivatives(h, r, t_mid, r->stage, r->k3)) != HOST_OK) return status;
        for (j = 0; j < r->nx; j++) r->stage[j] = r->x[j] + dt * r->k3[j];
        if ((status = me_derivatives(h, r, t_end, r->stage, r->k4)) != HOST_OK) return status;
        for (j = 0; j < r->nx; j++) r->x[j] = r->x[j] + sixth * (r->k1[j] + 2.0 * (r->k2[j] + r->k3[j]) + r->k4[j]);
    }
    return HOST_OK;
}

/* The event iteration in Event Mode: fmi*NewDiscreteStates until no new discrete states are needed,
 * then fmi*EnterContinuousTimeMode; re-reads the states if the FMU changed them.  Returns a status,
 * or -1 when the FMU asks to terminate or does not converge (message printed). */
static int me_event_iteration(Host *h, MeRun *r, double t)
{
    int i, status;
    for (i = 0;; i++) {
        if ((status = me_check(r, "NewDiscreteStates", t, h->ops->new_discrete_states(h, 0, &r->event))) != HOST_OK) {
            return status;
        }
        if (r->event.terminate_simulation) {
            fprintf(stderr, "fmi_host: NewDiscreteStates at t = %.17g returned OK but asked to terminate the "
                            "simulation\n", t);
            return -1;
        }
        if (!r->event.discrete_states_need_update) {
            break;
        }
        if (i + 1 == MAX_EVENT_ITERATIONS) {
            fprintf(stderr, "fmi_host: the event iteration at t = %.17g did not converge: NewDiscreteStates asked "
                            "for new discrete states %d times\n", t, MAX_EVENT_ITERATIONS);
            return -1;
        }
    }
    if ((status = me_check(r, "EnterContinuousTimeMode", t, h->ops->enter_continuous_time_mode(h, 0))) != HOST_OK) {
        return status;
    }
    if (r->nx > 0 && r->event.values_changed) {
        return me_check(r, "GetContinuousStates", t, h->ops->get_continuous_states(h, 0, r->x, r->nx));
    }
    return HOST_OK;
}

/* An event at time t (the states already set): fmi*EnterEventMode, the inputs of time `input_time`
 * when `table` is given (after entering Event Mode: the FMU has seen the inputs that held before the
 * event), the event iteration. */
static int me_event(Host *h, MeRun *r, double t, const InputTable *table, double input_time)
{
    int status;
    if ((status = me_check(r, "EnterEventMode", t, h->ops->enter_event_mode(h, 0))) != HOST_OK
        || (table && (status = me_check(r, "Set (inputs)", t, apply_inputs(h, table, input_time))) != HOST_OK)) {
        return status;
    }
    return me_event_iteration(h, r, t);
}

/* One output step [time, time + h] with h = next - time (the Co-Simulation host's step): RK4 over
 * the segments between the time events the FMU reports, each event handled at its segment's end,
 * then the inputs of `next` (in the event at the end, if one is due there, else in
 * Continuous-Time Mode).  Returns a status, or -1 (message printed). */
static int me_step(Host *h, MeRun *r, const InputTable *table, double time, double next)
{
    double end = time + (next - time); /* the Co-Simulation FMU's t0 + h */
    double t = time;
    long events;
    int status;
    for (events = 0;; events++) {
        double segment_end = end;
        int event = 0, step_event = 0, terminate = 0;
        if (r->event.next_event_time_defined) {
            double te = r->event.next_event_time;
            if (te < end - event_tolerance(end)) {
                segment_end = te > t ? te : t;
                event = 1;
            } else {
                event = te <= end + event_tolerance(end);
            }
        }
        if (r->nx > 0 && segment_end > t && (status = me_rk4(h, r, t, segment_end - t)) != HOST_OK) {
            return status;
        }
        t = segment_end;
        if ((status = me_check(r, "SetTime", t, h->ops->set_time(h, 0, t))) != HOST_OK
            || (r->nx > 0 && (status = me_check(r, "SetContinuousStates", t,
                                                h->ops->set_continuous_states(h, 0, r->x, r->nx))) != HOST_OK)
            || (status = me_check(r, "CompletedIntegratorStep", t,
                                  h->ops->completed_integrator_step(h, 0, 1, &step_event, &terminate))) != HOST_OK) {
            return status;
        }
        if (terminate) {
            fprintf(stderr, "fmi_host: CompletedIntegratorStep at t = %.17g asked to terminate the simulation\n", t);
            return -1;
        }
        event = event || step_event;
        if (t == end) {
            return event ? me_event(h, r, t, table, next)
                         : me_check(r, "Set (inputs)", t, apply_inputs(h, table, next));
        }
        if (events + 1 == MAX_EVENTS_PER_STEP) {
            fprintf(stderr, "fmi_host: more than %d events in the step from t = %.17g: the time events do not "
                            "advance (next event time %.17g)\n", MAX_EVENTS_PER_STEP, time, r->event.next_event_time);
            return -1;
        }
        if ((status = me_event(h, r, t, NULL, t)) != HOST_OK) {
            return status;
        }
    }
}

/* After fmi*ExitInitializationMode (Event Mode at the start time): the initial event iteration, the
 * initial states and nominals, and the number of RK4 sub-steps (--substeps, else the FMU's
 * n_substeps parameter, else 2). */
static int me_start(Host *h, MeRun *r, const Options *o, double start)
{
    const ModelVariable *n_substeps = md_find(h->md, "n_substeps");
    int status;
    if ((status = me_event_iteration(h, r, start)) != HOST_OK) {
        return status;
    }
    if (r->nx > 0
        && ((status = me_check(r, "GetContinuousStates", start, h->ops->get_continuous_states(h, 0, r->x, r->nx)))
                != HOST_OK
            || (status = me_check(r, "GetNominalsOfContinuousStates", start, h->ops->get_nominals(h, 0, r->k1, r->nx)))
                   != HOST_OK)) {
        return status;
    }
    r->substeps = o->substeps > 0 ? o->substeps : 2;
    if (o->substeps == 0 && n_substeps && n_substeps->type != VT_UNSUPPORTED) {
        Value value;
        if ((status = me_check(r, "Get n_substeps", start, h->ops->get_values(h, 0, n_substeps->type, 1,
                                                                              &n_substeps->vr, &value))) != HOST_OK) {
            return status;
        }
        r->substeps = n_substeps->type == VT_FLOAT64 || n_substeps->type == VT_FLOAT32 ? (long)value.f : (long)value.i;
        if (r->substeps < 1) {
            fprintf(stderr, "fmi_host: the FMU's n_substeps = %ld must be >= 1 (or pass --substeps N)\n", r->substeps);
            return -1;
        }
    }
    return HOST_OK;
}

/* One Co-Simulation step from t to next (a clocked FMU: Event Mode and a tick first); 0, or the exit status. */
static int cs_step(Host *h, const InputTable *table, double t, double next, int enter_event_mode, int tick)
{
    StepInfo info;
    int status;
    if (enter_event_mode && (status = h->ops->enter_event_mode(h, 0)) != HOST_OK) {
        return fail(h, "EnterEventMode", status, t);
    }
    if ((status = apply_inputs(h, table, t)) != HOST_OK) {
        return fail(h, "Set (inputs)", status, t);
    }
    if (tick && (status = h->ops->clock_tick(h, 0, h->md->clock_vr)) != HOST_OK) {
        return fail(h, "SetClock/UpdateDiscreteStates/EnterStepMode", status, t);
    }
    if ((status = h->ops->do_step(h, 0, t, next - t, 1, &info)) != HOST_OK) {
        return fail(h, "DoStep", status, t);
    }
    if (info.terminate_simulation || info.early_return) {
        fprintf(stderr, "fmi_host: DoStep at t = %.17g returned OK but asked to %s\n", t,
                info.terminate_simulation ? "terminate the simulation" : "return early");
        return 1;
    }
    return 0;
}

static int simulate(Host *h, const Options *o)
{
    const ModelDescription *md = h->md;
    double start = o->has_start ? o->start : md->has_start_time ? md->start_time : 0.0;
    double stop = o->has_stop ? o->stop : md->has_stop_time ? md->stop_time : 1.0;
    double step = o->has_step ? o->step : md->has_step_size ? md->step_size : (stop - start) / 500.0;
    double time = start;
    long n_steps = 0;
    int clocked = md->fmi_version == 3 && md->has_event_mode && md->has_clock; /* a tick at each t_k */
    InputTable table;
    FILE *out = stdout;
    int status, i, result = 0;
    size_t v;
    memset(&table, 0, sizeof table);
    if (o->input && !read_input(o->input, md, &table)) {
        return 2;
    }
    if (o->output && !(out = fopen(o->output, "w"))) {
        fprintf(stderr, "fmi_host: cannot write %s\n", o->output);
        return 2;
    }
    MeRun me;
    memset(&me, 0, sizeof me);
    if (o->model_exchange && !me_alloc(&me, md->n_states)) {
        fprintf(stderr, "fmi_host: out of memory\n");
        result = 2;
        goto done;
    }
    status = h->ops->instantiate(h, 0, md->model_identifier, md->token, 0, 1, o->model_exchange);
    if (status != HOST_OK) {
        result = fail(h, "Instantiate", status, time);
        goto done;
    }
    if (md->fmi_version == 2 && (status = h->ops->setup_experiment(h, 0, 0, 0.0, start, 1, stop)) != HOST_OK) {
        result = fail(h, "SetupExperiment", status, time);
        goto done;
    }
    for (i = 0; i < o->n_assignments; i++) {
        status = set_parameter(h, o->assignments[i]);
        if (status != HOST_OK) {
            result = status < 0 ? 2 : fail(h, o->assignments[i], status, time);
            goto done;
        }
    }
    if ((status = h->ops->enter_initialization_mode(h, 0, 0, 0.0, start, 1, stop)) != HOST_OK) {
        result = fail(h, "EnterInitializationMode", status, time);
        goto done;
    }
    if ((status = apply_inputs(h, &table, time)) != HOST_OK) {
        result = fail(h, "Set (inputs)", status, time);
        goto done;
    }
    if ((status = h->ops->exit_initialization_mode(h, 0)) != HOST_OK) {
        result = fail(h, "ExitInitializationMode", status, time);
        goto done;
    }
    if (o->model_exchange && (status = me_start(h, &me, o, time)) != HOST_OK) {
        result = status < 0 ? 1 : fail(h, me.call, status, me.call_time);
        goto done;
    }
    fprintf(out, "time");
    for (v = 0; v < md->n_variables; v++) {
        if (strcmp(md->variables[v].causality, "output") == 0) {
            fprintf(out, ",%s", md->variables[v].name);
        }
    }
    fputc('\n', out);
    if ((status = write_outputs(h, out, time)) != HOST_OK) {
        result = fail(h, "Get (outputs)", status, time);
        goto done;
    }
    while (!(time > stop || isclose(time, stop))) {
        double next = start + (double)(n_steps + 1) * step;
        if (next > stop && !isclose(next, stop)) {
            break;
        }
        if (o->model_exchange) {
            if ((status = me_step(h, &me, &table, time, next)) != HOST_OK) {
                result = status < 0 ? 1 : fail(h, me.call, status, me.call_time);
                goto done;
            }
        } else if ((result = cs_step(h, &table, time, next, clocked && n_steps > 0, clocked)) != 0) {
            goto done;
        }
        time = next;
        n_steps++;
        if ((status = write_outputs(h, out, time)) != HOST_OK) {
            result = fail(h, "Get (outputs)", status, time);
            goto done;
        }
    }
    if ((status = h->ops->terminate(h, 0)) != HOST_OK) {
        result = fail(h, "Terminate", status, time);
    }
done:
    if (h->instances[0]) {
        h->ops->free_instance(h, 0);
    }
    if (out != stdout) {
        fclose(out);
    }
    free(table.columns);
    free(table.values);
    me_free(&me);
    return result;
}

/* -- main ------------------------------------------------------------------------------------------ */

static int usage(void)
{
    fprintf(stderr, "usage: fmi_host [--input CSV] [--output CSV] [--start T] [--stop T] [--step H] "
                    "[--interface cs|me] [--substeps N] [--binary PATH] [--quiet] FMU_DIR [NAME=VALUE|VR=VALUE ...]\n"
                    "       fmi_host --script FILE [--binary PATH] [--quiet] FMU_DIR\n");
    return 2;
}

static int number_option(const char *text, double *out)
{
    char *end;
    *out = strtod(text, &end);
    return end != text && *end == '\0';
}

/* A file URI (FMI 2.0) or a directory path with a trailing separator (FMI 3.0) of FMU_DIR/resources. */
static char *resource_location(const char *fmu_dir, int fmi_version)
{
    char *absolute = NULL, *location;
#ifdef _WIN32
    char buffer[4096];
    if (GetFullPathNameA(fmu_dir, sizeof buffer, buffer, NULL)) {
        absolute = concat(buffer, "", "", "");
    }
#else
    absolute = realpath(fmu_dir, NULL);
#endif
    if (!absolute) {
        return NULL;
    }
    location = fmi_version == 2 ? concat("file://", absolute[0] == '/' ? "" : "/", absolute, "/resources")
                                : concat(absolute, "/resources/", "", "");
    free(absolute);
    return location;
}

int main(int argc, char **argv)
{
    Options o;
    ModelDescription md;
    Host host;
    char error[1024], *path, *binary;
    const char *fmu_dir = NULL;
    /* --interface: 1 me, 0 cs, -1 Co-Simulation if the FMU has it (not named "interface": Windows'
     * headers define that word as a macro) */
    int i, result, me_chosen = -1;
    memset(&o, 0, sizeof o);
    memset(&host, 0, sizeof host);
    o.assignments = calloc((size_t)argc, sizeof *o.assignments);
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        int has_value = i + 1 < argc;
        if (strcmp(a, "--quiet") == 0) {
            host.quiet_log = 1;
        } else if (strcmp(a, "--input") == 0 && has_value) {
            o.input = argv[++i];
        } else if (strcmp(a, "--output") == 0 && has_value) {
            o.output = argv[++i];
        } else if (strcmp(a, "--binary") == 0 && has_value) {
            o.binary = argv[++i];
        } else if (strcmp(a, "--script") == 0 && has_value) {
            o.script = argv[++i];
        } else if (strcmp(a, "--start") == 0 && has_value) {
            o.has_start = number_option(argv[++i], &o.start);
            if (!o.has_start) return usage();
        } else if (strcmp(a, "--stop") == 0 && has_value) {
            o.has_stop = number_option(argv[++i], &o.stop);
            if (!o.has_stop) return usage();
        } else if (strcmp(a, "--step") == 0 && has_value) {
            o.has_step = number_option(argv[++i], &o.step);
            if (!o.has_step || !(o.step > 0.0)) return usage();
        } else if (strcmp(a, "--interface") == 0 && has_value) {
            const char *kind = argv[++i];
            me_chosen = strcmp(kind, "me") == 0 ? 1 : strcmp(kind, "cs") == 0 ? 0 : -2;
            if (me_chosen < 0) {
                fprintf(stderr, "fmi_host: --interface must be cs or me but was \"%s\"\n", kind);
                return usage();
            }
        } else if (strcmp(a, "--substeps") == 0 && has_value) {
            char *end;
            o.substeps = strtol(argv[++i], &end, 10);
            if (*end != '\0' || end == argv[i] || o.substeps < 1) {
                fprintf(stderr, "fmi_host: --substeps must be an integer >= 1 but was \"%s\"\n", argv[i]);
                return usage();
            }
        } else if (a[0] == '-' && a[1] == '-') {
            return usage();
        } else if (!fmu_dir) {
            fmu_dir = a;
        } else {
            o.assignments[o.n_assignments++] = argv[i];
        }
    }
    if (!fmu_dir) {
        return usage();
    }
    path = concat(fmu_dir, "/modelDescription.xml", "", "");
    if (!md_read(path, &md, error, sizeof error)) {
        fprintf(stderr, "fmi_host: %s\n", error);
        return 2;
    }
    free(path);
    host.md = &md;
    o.model_exchange = me_chosen >= 0 ? me_chosen : !md.has_co_simulation;
    if (o.model_exchange ? !md.has_model_exchange : !md.has_co_simulation) {
        fprintf(stderr, "fmi_host: %s has no <%s> interface\n", fmu_dir,
                o.model_exchange ? "ModelExchange" : "CoSimulation");
        md_free(&md);
        return 2;
    }
    binary = o.binary ? concat(o.binary, "", "", "")
                      : concat(fmu_dir, md.fmi_version == 2 ? "/binaries/" FMI2_PLATFORM "/" : "/binaries/" FMI3_PLATFORM "/",
                               md.model_identifier, HOST_LIBRARY_SUFFIX);
    host.resource_location = resource_location(fmu_dir, md.fmi_version);
    if (!open_library(&host, binary)) {
        return 2;
    }
    if (!(md.fmi_version == 2 ? fmi2_load(&host) : fmi3_load(&host))) {
        fprintf(stderr, "fmi_host: %s does not export the FMI %d.0 functions of its interfaces\n", binary,
                md.fmi_version);
        return 2;
    }
    result = o.script ? run_script(&host, o.script) : simulate(&host, &o);
    if (md.fmi_version == 2) {
        fmi2_unload(&host);
    } else {
        fmi3_unload(&host);
    }
    close_library(&host);
    free(binary);
    free(host.resource_location);
    free(o.assignments);
    md_free(&md);
    return result;
}
