/* The instance core: variables, parameter checks, timing policies, commit-or-refuse stepping and
 * FMU state blobs, shared by the FMI 2.0 and 3.0 layers (see hpdob_instance.h).
 *
 * Timing: a fixed-step FMU takes one sample of period Ts per doStep, at t_start + k Ts, k counted
 * as an integer; a continuous FMU takes any positive step that continues the last one.  The
 * tolerances (HPDOB_STEP_RTOL, HPDOB_GRID_TOLERANCE, HPDOB_TIME_RTOL) are generated into
 * hpdob_timing.h from the project's one copy of them (fmu_src/timing.py), and every message has
 * the wording of the Python flavour's (fmu_src/plumbing.py, fmu_src/timing.py), so both flavours
 * accept, refuse and explain the same steps.
 */
#include "hpdob_fp_contract.h" /* first: the order of floating-point operations as written */
#include "hpdob_instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hpdob_errors.h"
#include "hpdob_timing.h"

HPDOB_API const char *const hpdob_log_categories[HPDOB_N_CATEGORIES] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"};

#define HPDOB_MESSAGE_SIZE 1024

/* The value of variable v as the messages write it: a Real in shortest round-trip form, an Integer
 * as a whole number, a Boolean as True/False. */
static const char *value_text(const HpdobVariable *v, double x, char buffer[32]) {
    if (v->type == HPDOB_INTEGER && isfinite(x)) {
        snprintf(buffer, 32, "%.0f", x);
        return buffer;
    }
    if (v->type == HPDOB_BOOLEAN) return strcpy(buffer, x != 0.0 ? "True" : "False");
    return hpdob_repr(x, buffer);
}

/* ---- lifecycle and logging ---------------------------------------------------------------------- */

static void set_start_values(HpdobInstance *instance) {
    size_t i;
    for (i = 0; i < instance->model->n_variables; i++) instance->values[i] = instance->model->variables[i].start;
    memset(instance->data, 0, instance->model->data_size);
    memset(&instance->progress, 0, sizeof instance->progress);
    instance->progress.state = HPDOB_INSTANTIATED;
    instance->progress.model_exchange = instance->model_exchange;
}

HPDOB_API HpdobInstance *hpdob_instance_new(const HpdobModel *model, const char *instance_name, int logging_on) {
    HpdobInstance *instance = (HpdobInstance *)calloc(1, sizeof *instance);
    size_t n = model->n_variables, i;
    size_t data = model->data_size ? model->data_size : 1;
    if (!instance) return NULL;
    instance->model = model;
    instance->instance_name = (char *)malloc(strlen(instance_name) + 1);
    instance->values = (double *)calloc(n, sizeof(double));
    instance->next_values = (double *)calloc(n, sizeof(double));
    instance->data = (unsigned char *)calloc(1, data);
    instance->next_data = (unsigned char *)calloc(1, data);
    if (!instance->instance_name || !instance->values || !instance->next_values || !instance->data ||
        !instance->next_data) {
        hpdob_instance_free(instance);
        return NULL;
    }
    strcpy(instance->instance_name, instance_name);
    instance->setup_function = "fmi2SetupExperiment";
    instance->logging_on = logging_on != 0;
    for (i = 0; i < HPDOB_N_CATEGORIES; i++) instance->log_category[i] = instance->logging_on;
    instance->log_category[HPDOB_CATEGORY_ERROR] = 1;  /* errors are reported unless switched off */
    instance->log_category[HPDOB_CATEGORY_FATAL] = 1;
    set_start_values(instance);
    return instance;
}

HPDOB_API void hpdob_instance_free(HpdobInstance *instance) {
    if (!instance) return;
    free(instance->instance_name);
    free(instance->values);
    free(instance->next_values);
    free(instance->data);
    free(instance->next_data);
    free(instance);
}

HPDOB_API void hpdob_instance_reset(HpdobInstance *instance) { set_start_values(instance); }

HPDOB_API void hpdob_log(HpdobInstance *instance, HpdobLogLevel level, const char *format, ...) {
    static const int category_of[] = {HPDOB_CATEGORY_ALL, HPDOB_CATEGORY_WARNING, HPDOB_CATEGORY_DISCARD,
                                      HPDOB_CATEGORY_ERROR, HPDOB_CATEGORY_FATAL};
    char message[HPDOB_MESSAGE_SIZE];
    int category = category_of[level];
    va_list args;
    if (!instance->log_message) return;
    if (!instance->log_category[category] && !(instance->logging_on && instance->log_category[HPDOB_CATEGORY_ALL]))
        return;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    instance->log_message(instance, level, hpdob_log_categories[category], message);
}

HPDOB_API int hpdob_set_debug_logging(HpdobInstance *instance, int logging_on, size_t n, const char *const categories[]) {
    size_t i, j;
    if (n > 0 && !categories) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "SetDebugLogging: categories must not be NULL when nCategories = %lu",
                  (unsigned long)n);
        return 1;
    }
    for (i = 0; i < n; i++) {  /* all names first: an unknown one changes nothing */
        int known = 0;
        for (j = 0; j < HPDOB_N_CATEGORIES; j++)
            if (categories[i] && strcmp(categories[i], hpdob_log_categories[j]) == 0) known = 1;
        if (!known) {
            hpdob_log(instance, HPDOB_LOG_ERROR, "SetDebugLogging: unknown log category %s%s%s (declared: "
                      "logStatusWarning, logStatusDiscard, logStatusError, logStatusFatal, logAll)",
                      categories[i] ? "\"" : "", categories[i] ? categories[i] : "NULL", categories[i] ? "\"" : "");
            return 1;
        }
    }
    instance->logging_on = logging_on != 0;
    for (j = 0; j < HPDOB_N_CATEGORIES; j++) {
        int named = (n == 0);
        for (i = 0; i < n; i++)
            if (strcmp(categories[i], hpdob_log_categories[j]) == 0 ||
                strcmp(categories[i], "logAll") == 0) named = 1;
        if (named) instance->log_category[j] = instance->logging_on;
    }
    return 0;
}

/* ---- variables ---------------------------------------------------------------------------------- */

static const char *const type_names[] = {"Real", "Integer", "Boolean"};
static const char *const causality_names[] = {"parameter", "input", "output", "local"};

HPDOB_API const HpdobVariable *hpdob_variable(const HpdobInstance *instance, unsigned int vr) {
    return vr < instance->model->n_variables ? &instance->model->variables[vr] : NULL;
}

static int check_reference(HpdobInstance *instance, const char *function, HpdobType type, unsigned int vr) {
    const HpdobVariable *v = hpdob_variable(instance, vr);
    if (!v) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: unknown value reference %u (%s has %lu variables, 0 to %lu)",
                  function, vr, instance->model->name, (unsigned long)instance->model->n_variables,
                  (unsigned long)instance->model->n_variables - 1);
        return 1;
    }
    if (v->type != type) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: value reference %u is %s, a %s variable, not %s", function, vr,
                  v->name, type_names[v->type], type_names[type]);
        return 1;
    }
    return 0;
}

HPDOB_API int hpdob_check_access(HpdobInstance *instance, const char *function, HpdobType type, const unsigned int vr[],
                       size_t nvr, const void *values, int setting) {
    size_t i;
    if (nvr == 0) return 0;
    if (!vr || !values) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: %s must not be NULL (nvr = %lu)", function, !vr ? "vr" : "value",
                  (unsigned long)nvr);
        return 1;
    }
    for (i = 0; i < nvr; i++) {  /* all checks first: a refused call changes nothing */
        const HpdobVariable *v;
        if (check_reference(instance, function, type, vr[i])) return 1;
        v = hpdob_variable(instance, vr[i]);
        if (setting && (v->causality == HPDOB_OUTPUT || v->causality == HPDOB_LOCAL ||
                        (v->causality == HPDOB_PARAMETER && instance->progress.state != HPDOB_INSTANTIATED &&
                         instance->progress.state != HPDOB_INITIALIZATION_MODE))) {
            hpdob_log(instance, HPDOB_LOG_ERROR, "%s: %s (%s) cannot be set now%s", function, v->name,
                      causality_names[v->causality],
                      v->causality == HPDOB_PARAMETER ? " (a fixed parameter: only before ExitInitializationMode)"
                                                      : "");
            return 1;
        }
        if (setting && instance->model->clocked && v->causality == HPDOB_INPUT &&
            instance->progress.state == HPDOB_STEP_COMPLETE) {
            hpdob_log(instance, HPDOB_LOG_ERROR, "%s: %s (input, clocked by tick) cannot be set in Step Mode: set "
                      "it in Event Mode before or while the clock tick is active", function, v->name);
            return 1;
        }
    }
    return 0;
}

/* ---- parameters and initialisation --------------------------------------------------------------- */

static void log_prefixed(HpdobInstance *instance, const char *function, const char *text) {
    hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': %s (%s)", instance->model->name, instance->instance_name, text,
              function);
}

/* The declared bounds and finiteness, as fmu_variables.check_parameter says them. */
static int check_parameters(HpdobInstance *instance, const char *function) {
    size_t i;
    char text[HPDOB_MESSAGE_SIZE], value[32];
    for (i = 0; i < instance->model->n_variables; i++) {
        const HpdobVariable *v = &instance->model->variables[i];
        double x = instance->values[i];
        int too_low, too_high;
        if (v->causality != HPDOB_PARAMETER) continue;
        if (v->type == HPDOB_REAL && !isfinite(x)) {
            snprintf(text, sizeof text, "%s = %s must be finite", v->name, hpdob_repr(x, value));
            log_prefixed(instance, function, text);
            return 1;
        }
        too_low = v->has_low && (v->low_open ? x <= v->low : x < v->low);
        too_high = v->has_high && (v->high_open ? x >= v->high : x > v->high);
        if (too_low || too_high) {
            snprintf(text, sizeof text, "%s = %s %s", v->name, value_text(v, x, value), v->bound_message);
            log_prefixed(instance, function, text);
            return 1;
        }
    }
    return 0;
}

/* The first non-finite input or output, as "input q = nan is not finite". */
static int check_finite(HpdobInstance *instance, const double *values, HpdobCausality causality, char *text,
                        size_t size) {
    size_t i;
    char value[32];
    for (i = 0; i < instance->model->n_variables; i++) {
        const HpdobVariable *v = &instance->model->variables[i];
        if (v->causality == causality && !isfinite(values[i])) {
            snprintf(text, size, causality == HPDOB_INPUT ? "input %s = %s is not finite"
                                                          : "output %s = %s would not be finite",
                     v->name, hpdob_repr(values[i], value));
            return 1;
        }
    }
    return 0;
}

#define check_inputs(instance, values, text, size) check_finite(instance, values, HPDOB_INPUT, text, size)
#define check_outputs(instance, values, text, size) check_finite(instance, values, HPDOB_OUTPUT, text, size)

HPDOB_API int hpdob_setup_experiment(HpdobInstance *instance, const char *function, double start_time, int has_stop_time,
                           double stop_time) {
    char start[32], stop[32];
    if (!isfinite(start_time) || (has_stop_time && !(start_time <= stop_time && stop_time < HUGE_VAL))) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': %s(startTime = %s s, stopTime = %s s): the start time must be "
                  "finite and the stop time, if defined, finite and not before it", instance->model->name,
                  instance->instance_name, function, hpdob_repr(start_time, start),
                  has_stop_time ? hpdob_repr(stop_time, stop) : "None");
        return 1;
    }
    instance->progress.start_time = start_time;
    instance->progress.has_stop_time = has_stop_time != 0;
    instance->progress.stop_time = has_stop_time ? stop_time : 0.0;
    return 0;
}

HPDOB_API int hpdob_exit_initialization(HpdobInstance *instance, const char *function) {
    const HpdobModel *model = instance->model;
    HpdobReason why;
    char text[HPDOB_MESSAGE_SIZE];
    double *values = instance->next_values;
    unsigned char *data = instance->next_data;
    why.text[0] = '\0';
    if (check_parameters(instance, function)) return 1;
    if (model->clocked && instance->values[model->ts_vr] != model->variables[model->ts_vr].start) {
        char value[32], interval[32];
        snprintf(text, sizeof text, "Ts = %s must equal %s s, the constant interval of the input clock tick "
                 "(intervalVariability = constant in modelDescription.xml); this clocked FMU samples only at that "
                 "interval", hpdob_repr(instance->values[model->ts_vr], value),
                 hpdob_repr(model->variables[model->ts_vr].start, interval));
        log_prefixed(instance, function, text);
        return 1;
    }
    memcpy(values, instance->values, model->n_variables * sizeof(double));
    memset(data, 0, model->data_size);
    if (model->setup(values, data, &why) != HPDOB_OK ||
        check_inputs(instance, values, why.text, sizeof why.text) ||
        model->initial(values, instance->progress.start_time, data, &why) != HPDOB_OK ||
        check_outputs(instance, values, why.text, sizeof why.text)) {
        snprintf(text, sizeof text, "%s", why.text);
        log_prefixed(instance, function, text);
        return 1;
    }
    instance->next_values = instance->values;
    instance->next_data = instance->data;
    instance->values = values;
    instance->data = data;
    instance->progress.initialized = 1;
    instance->progress.next_sample = 0;
    instance->progress.time = instance->progress.start_time;
    instance->progress.last_successful_time = instance->progress.start_time;
    return 0;
}

/* ---- timing policies: the sample grid of a fixed-step FMU, contiguous steps of a continuous one ----- */

static int check_fixed_step(const HpdobInstance *instance, double t, double h, char *text, size_t size) {
    const HpdobProgress *c = &instance->progress;
    double Ts = instance->values[instance->model->ts_vr];
    double elapsed = t - c->start_time, samples = elapsed / Ts, n;
    int64_t k = c->next_sample;
    char a[32], b[32];
    if (!(fabs(h - Ts) <= HPDOB_STEP_RTOL * Ts)) {
        snprintf(text, size, "step size %s s is not the sampling period Ts = %s s; %s is fixed-step (one doStep = "
                 "one sample): use communication step Ts (fmpy: --output-interval %s)", hpdob_repr(h, a),
                 hpdob_repr(Ts, b), instance->model->name, b);
        return 1;
    }
    n = isfinite(samples) ? nearbyint(samples) : NAN;  /* nearest sample, ties to even */
    if (!(n == (double)k) || fabs(elapsed - n * Ts) > HPDOB_GRID_TOLERANCE * Ts) {
        char start[32], expected[32];
        snprintf(text, size, "communication point t = %s s is not the next sample: expected sample %lld at t = %s s "
                 "(t_start = %s s, Ts = %s s); samples must not be skipped or repeated (to repeat, restore an FMU "
                 "state; fmpy: --output-interval %s)", hpdob_repr(t, a), (long long)k,
                 hpdob_repr(c->start_time + (double)k * Ts, expected), hpdob_repr(c->start_time, start),
                 hpdob_repr(Ts, b), b);
        return 1;
    }
    if (!(t + h > t)) {
        snprintf(text, size, "the step h = %s s is below the resolution of t = %s s: time would not advance",
                 hpdob_repr(h, a), hpdob_repr(t, b));
        return 1;
    }
    if (c->has_stop_time && (double)(k + 1) > (c->stop_time - c->start_time) / Ts + HPDOB_GRID_TOLERANCE) {
        snprintf(text, size, "the step to t = %s s (sample %lld) would pass the stop time %s s given to %s",
                 hpdob_repr(c->start_time + (double)(k + 1) * Ts, a), (long long)(k + 1), hpdob_repr(c->stop_time, b),
                 instance->setup_function);
        return 1;
    }
    return 0;
}

static int check_continuous(const HpdobInstance *instance, double t, double h, char *text, size_t size) {
    const HpdobProgress *c = &instance->progress;
    char a[32], b[32];
    if (!(isfinite(h) && h > 0.0)) {
        snprintf(text, size, "step size h = %s s must be finite and > 0", hpdob_repr(h, a));
        return 1;
    }
    if (!(fabs(t - c->time) <= HPDOB_STEP_RTOL * h + HPDOB_TIME_RTOL * fabs(c->time))) {
        snprintf(text, size, "communication point t = %s s does not continue the last step, which ended at t = %s s "
                 "(to go back, restore an FMU state)", hpdob_repr(t, a), hpdob_repr(c->time, b));
        return 1;
    }
    if (!(t + h > t)) {
        snprintf(text, size, "the step h = %s s is below the resolution of t = %s s: time would not advance",
                 hpdob_repr(h, a), hpdob_repr(t, b));
        return 1;
    }
    if (c->has_stop_time &&
        t + h > c->stop_time + HPDOB_GRID_TOLERANCE * h + HPDOB_TIME_RTOL * fabs(c->stop_time)) {
        snprintf(text, size, "the step to t = %s s would pass the stop time %s s given to %s",
                 hpdob_repr(t + h, a), hpdob_repr(c->stop_time, b), instance->setup_function);
        return 1;
    }
    return 0;
}

/* Sample k of [t, t + h] from the current values into next_values/next_data (not committed). */
static int compute_step(HpdobInstance *instance, int64_t k, double t, double h, HpdobReason *why) {
    const HpdobModel *model = instance->model;
    if (check_inputs(instance, instance->values, why->text, sizeof why->text)) return 1;
    memcpy(instance->next_values, instance->values, model->n_variables * sizeof(double));
    memcpy(instance->next_data, instance->data, model->data_size);
    return model->step(instance->next_values, k, t, h, instance->next_data, why) != HPDOB_OK ||
           check_outputs(instance, instance->next_values, why->text, sizeof why->text);
}

static void commit_step(HpdobInstance *instance) {  /* swap the buffers */
    double *values = instance->next_values;
    unsigned char *data = instance->next_data;
    instance->next_values = instance->values;
    instance->next_data = instance->data;
    instance->values = values;
    instance->data = data;
    instance->progress.next_sample += 1;
}

/* A clocked FMU's doStep: contiguous, and not past the next tick that is due. */
static int check_clocked_step(const HpdobInstance *instance, double t, double h, char *text, size_t size) {
    const HpdobProgress *c = &instance->progress;
    double Ts = instance->values[instance->model->ts_vr];
    double next_tick = c->start_time + (double)c->next_sample * Ts;
    char a[32], b[32];
    if (check_continuous(instance, t, h, text, size)) return 1;
    if (t + h > next_tick + HPDOB_GRID_TOLERANCE * Ts) {
        snprintf(text, size, "the step to t = %s s would pass the clock tick due at t = %s s (sample %lld) without "
                 "it: enter Event Mode and activate the clock tick at every sample t_start + k Ts",
                 hpdob_repr(t + h, a), hpdob_repr(next_tick, b), (long long)c->next_sample);
        return 1;
    }
    return 0;
}

HPDOB_API int hpdob_do_step(HpdobInstance *instance, double t, double h) {
    const HpdobModel *model = instance->model;
    HpdobReason why;
    char tt[32], hh[32];
    why.text[0] = '\0';
    if (model->clocked) {  /* time only: the samples are taken at the ticks */
        if (check_clocked_step(instance, t, h, why.text, sizeof why.text)) goto refuse;
        instance->progress.time = t + h;
        instance->progress.last_successful_time = t + h;
        return 0;
    }
    if ((model->fixed_step ? check_fixed_step(instance, t, h, why.text, sizeof why.text)
                           : check_continuous(instance, t, h, why.text, sizeof why.text)) ||
        compute_step(instance, instance->progress.next_sample, t, h, &why)) {
        goto refuse;
    }
    commit_step(instance);
    instance->progress.time = t + h;
    instance->progress.last_successful_time = t + h;
    return 0;
refuse:
    hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': doStep(t = %s s, h = %s s) refused, state unchanged: %s",
              model->name, instance->instance_name, hpdob_repr(t, tt), hpdob_repr(h, hh), why.text);
    return 1;
}

/* ---- clock ticks (clocked FMUs, FMI 3.0 Event Mode) ----------------------------------------------- */

HPDOB_API int hpdob_tick_check(HpdobInstance *instance, const char *function) {
    const HpdobProgress *c = &instance->progress;
    double Ts = instance->values[instance->model->ts_vr];
    double elapsed = c->time - c->start_time, samples = elapsed / Ts, n;
    int64_t k = c->next_sample;
    char t[32], expected[32], start[32], period[32], stop[32];
    const char *problem = NULL;
    n = isfinite(samples) ? nearbyint(samples) : NAN;
    if (!(n == (double)k) || fabs(elapsed - n * Ts) > HPDOB_GRID_TOLERANCE * Ts)
        problem = "a tick off the grid t_start + k Ts, a skipped tick and a second tick at one instant are refused "
                  "(to repeat a tick, restore an FMU state)";
    else if (c->has_stop_time && (double)k > (c->stop_time - c->start_time) / Ts + HPDOB_GRID_TOLERANCE)
        problem = "the tick is past the stop time";
    if (!problem) return 0;
    hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': %s(tick) at t = %s s refused, state unchanged: the next tick is "
              "sample %lld at t = %s s (t_start = %s s, Ts = %s s%s%s%s); %s", instance->model->name,
              instance->instance_name, function, hpdob_repr(c->time, t), (long long)k,
              hpdob_repr(c->start_time + (double)k * Ts, expected), hpdob_repr(c->start_time, start),
              hpdob_repr(Ts, period), c->has_stop_time ? ", stop time " : "",
              c->has_stop_time ? hpdob_repr(c->stop_time, stop) : "", c->has_stop_time ? " s" : "", problem);
    return 1;
}

HPDOB_API int hpdob_tick_compute(HpdobInstance *instance, const char *function) {
    HpdobReason why;
    char t[32];
    if (instance->progress.tick_computed) return 0;
    why.text[0] = '\0';
    if (compute_step(instance, instance->progress.next_sample, instance->progress.time,
                     instance->values[instance->model->ts_vr], &why)) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': the tick at t = %s s (sample %lld) refused in %s, state "
                  "unchanged: %s", instance->model->name, instance->instance_name, hpdob_repr(instance->progress.time, t),
                  (long long)instance->progress.next_sample, function, why.text);
        return 1;
    }
    instance->progress.tick_computed = 1;
    return 0;
}

HPDOB_API void hpdob_tick_commit(HpdobInstance *instance) {
    commit_step(instance);
    instance->progress.tick_active = 0;
    instance->progress.tick_computed = 0;
}

HPDOB_API int hpdob_tick_take_for_get(HpdobInstance *instance, const char *function, const unsigned int vr[],
                                      size_t nvr) {
    size_t i;
    if (!instance->progress.tick_active || instance->progress.tick_computed) return 0;
    for (i = 0; i < nvr; i++) {
        const HpdobVariable *v = hpdob_variable(instance, vr[i]);
        if (v && v->causality == HPDOB_OUTPUT) return hpdob_tick_compute(instance, function);
    }
    return 0;
}

HPDOB_API const double *hpdob_visible_values(const HpdobInstance *instance) {
    return instance->progress.tick_active && instance->progress.tick_computed ? instance->next_values : instance->values;
}

/* ---- FMU state ---------------------------------------------------------------------------------- */

#define HPDOB_STATE_MAGIC "hpdob-fmu state"
#define HPDOB_STATE_FORMAT 3u  /* 2: the progress record holds the tick state; 3: and the interface */

typedef struct {
    char magic[16];
    uint32_t format;
    uint32_t header_size;
    uint64_t total_size;
    char model[32];
    char token[64];
} HpdobStateHeader;

HPDOB_API size_t hpdob_state_size(const HpdobInstance *instance) {
    return sizeof(HpdobStateHeader) + sizeof(HpdobProgress) + instance->model->n_variables * sizeof(double) +
           instance->model->data_size;
}

HPDOB_API void hpdob_state_write(const HpdobInstance *instance, unsigned char *blob) {
    HpdobStateHeader header;
    size_t n = instance->model->n_variables * sizeof(double);
    memset(&header, 0, sizeof header);
    memcpy(header.magic, HPDOB_STATE_MAGIC, sizeof HPDOB_STATE_MAGIC);
    header.format = HPDOB_STATE_FORMAT;
    header.header_size = (uint32_t)sizeof header;
    header.total_size = (uint64_t)hpdob_state_size(instance);
    strncpy(header.model, instance->model->name, sizeof header.model - 1);
    strncpy(header.token, instance->model->token, sizeof header.token - 1);
    memcpy(blob, &header, sizeof header);
    blob += sizeof header;
    memcpy(blob, &instance->progress, sizeof instance->progress);
    blob += sizeof instance->progress;
    memcpy(blob, instance->values, n);
    memcpy(blob + n, instance->data, instance->model->data_size);
}

HPDOB_API int hpdob_state_check(HpdobInstance *instance, const char *function, const unsigned char *blob, size_t size) {
    HpdobStateHeader header, expected;
    const char *problem = NULL;
    if (size < sizeof header) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: FMU state of %lu bytes is truncated (its header alone has %lu)",
                  function, (unsigned long)size, (unsigned long)sizeof header);
        return 1;
    }
    memcpy(&header, blob, sizeof header);
    memset(&expected, 0, sizeof expected);
    strncpy(expected.model, instance->model->name, sizeof expected.model - 1);
    strncpy(expected.token, instance->model->token, sizeof expected.token - 1);
    if (memcmp(header.magic, HPDOB_STATE_MAGIC, sizeof HPDOB_STATE_MAGIC) != 0)
        problem = "is not an hpdob-fmu FMU state";
    else if (header.format != HPDOB_STATE_FORMAT || header.header_size != sizeof header)
        problem = "has another format version";
    else if (memcmp(header.model, expected.model, sizeof header.model) != 0 ||
             memcmp(header.token, expected.token, sizeof header.token) != 0)
        problem = "belongs to another FMU (model name or instantiation token differ)";
    else if (header.total_size != hpdob_state_size(instance) || size != hpdob_state_size(instance))
        problem = "is truncated or has the wrong size";
    else {
        HpdobProgress progress;
        memcpy(&progress, blob + sizeof header, sizeof progress);
        if (progress.model_exchange != instance->model_exchange)
            problem = progress.model_exchange ? "was saved by a Model Exchange instance (this one is Co-Simulation)"
                                              : "was saved by a Co-Simulation instance (this one is Model Exchange)";
    }
    if (problem) {
        header.model[sizeof header.model - 1] = '\0';
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: FMU state (%lu bytes) %s; expected a state of %s %s (%lu bytes)",
                  function, (unsigned long)size, problem, instance->model->name, instance->model->token,
                  (unsigned long)hpdob_state_size(instance));
        return 1;
    }
    return 0;
}

HPDOB_API void hpdob_state_read(HpdobInstance *instance, const unsigned char *blob) {
    size_t n = instance->model->n_variables * sizeof(double);
    blob += sizeof(HpdobStateHeader);
    memcpy(&instance->progress, blob, sizeof instance->progress);
    blob += sizeof instance->progress;
    memcpy(instance->values, blob, n);
    memcpy(instance->data, blob + n, instance->model->data_size);
    instance->progress.tick_computed = 0;  /* an active tick is recomputed from the restored inputs */
}

/* ---- FMU state objects: the bookkeeping both layers share (a state is a malloc'd blob) ------------ */

HPDOB_API int hpdob_get_state(HpdobInstance *instance, const char *function, void **state) {
    if (!state) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: the FMU state pointer must not be NULL", function);
        return 1;
    }
    if (!*state) {  /* a new state; a given one (made by this FMU, same size) is overwritten */
        *state = malloc(hpdob_state_size(instance));
        if (!*state) {
            hpdob_log(instance, HPDOB_LOG_ERROR, "%s: out of memory", function);
            return 1;
        }
    }
    hpdob_state_write(instance, (unsigned char *)*state);
    return 0;
}

HPDOB_API int hpdob_set_state(HpdobInstance *instance, const char *function, const void *state) {
    if (!state) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: the FMU state must not be NULL", function);
        return 1;
    }
    if (hpdob_state_check(instance, function, (const unsigned char *)state, hpdob_state_size(instance))) return 1;
    hpdob_state_read(instance, (const unsigned char *)state);
    return 0;
}

HPDOB_API int hpdob_free_state(HpdobInstance *instance, const char *function, void **state) {
    if (!state) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: the FMU state pointer must not be NULL", function);
        return 1;
    }
    free(*state);
    *state = NULL;
    return 0;
}

HPDOB_API int hpdob_serialized_size(HpdobInstance *instance, const char *function, const void *state, size_t *size) {
    if (!state || !size) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: %s must not be NULL", function, !state ? "the FMU state" : "size");
        return 1;
    }
    *size = hpdob_state_size(instance);
    return 0;
}

HPDOB_API int hpdob_serialize(HpdobInstance *instance, const char *function, const void *state, void *bytes, size_t size) {
    if (!state || !bytes) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: %s must not be NULL", function,
                  !state ? "the FMU state" : "serializedState");
        return 1;
    }
    if (size != hpdob_state_size(instance)) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: size = %lu, expected %lu (the serialized FMU state size)", function,
                  (unsigned long)size, (unsigned long)hpdob_state_size(instance));
        return 1;
    }
    memcpy(bytes, state, size);
    return 0;
}

HPDOB_API int hpdob_deserialize(HpdobInstance *instance, const char *function, const void *bytes, size_t size, void **state) {
    if (!bytes || !state) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: %s must not be NULL", function,
                  !bytes ? "serializedState" : "the FMU state pointer");
        return 1;
    }
    if (hpdob_state_check(instance, function, (const unsigned char *)bytes, size)) return 1;
    if (!*state) *state = malloc(size);
    if (!*state) {
        hpdob_log(instance, HPDOB_LOG_ERROR, "%s: out of memory", function);
        return 1;
    }
    memcpy(*state, bytes, size);
    return 0;
}
