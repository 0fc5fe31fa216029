/* Model Exchange over the instance core, shared by the FMI 2.0 and FMI 3.0 layers (hpdob_instance.h).
 *
 * Time is the importer's: fmi?SetTime sets progress.time, and the FMU reports its time events as
 * nextEventTime.  A fixed-step FMU (the observers, the controller) has no continuous states: its
 * time events are its samples t_k = t_start + k Ts.  In Event Mode at t_k sample k is active as a
 * clocked FMU's tick is: a get of an output takes it from the inputs as they are now (the same model
 * step as a Co-Simulation doStep from t_k, so the outputs are bit for bit those of that doStep), and
 * hpdob_me_update commits it; the first sample is due at the initial Event Mode.  A continuous FMU
 * (the plant) has continuous states, derivatives and time events of its own (the model's hooks),
 * handled in hpdob_me_update on copies of values and data that are committed only if the event
 * succeeded.  An Event Mode entered past a time event the FMU reported (by more than its tolerance)
 * is refused: the event was skipped.
 */
#include "hpdob_fp_contract.h" /* first: the order of floating-point operations as written */
#include "hpdob_instance.h"

#include <math.h>
#include <string.h>

#include "hpdob_errors.h"
#include "hpdob_timing.h"

static void log_error(HpdobInstance *instance, const char *function, const char *text) {
    char t[32];
    hpdob_log(instance, HPDOB_LOG_ERROR, "%s '%s': %s at t = %s s: %s", instance->model->name,
              instance->instance_name, function, hpdob_repr(instance->progress.time, t), text);
}

/* ---- the samples of a fixed-step FMU as time events ----------------------------------------------- */

static double period(const HpdobInstance *instance) { return instance->values[instance->model->ts_vr]; }

/* Whether sample next_sample lies past the stop time (then it is never due). */
static int past_stop(const HpdobInstance *instance) {
    const HpdobProgress *c = &instance->progress;
    return c->has_stop_time &&
           (double)c->next_sample > (c->stop_time - c->start_time) / period(instance) + HPDOB_GRID_TOLERANCE;
}

/* 1 if sample next_sample is due at `time`, 0 if it is not yet, -1 (logged) if it was skipped. */
static int sample_due(HpdobInstance *instance, const char *function) {
    const HpdobProgress *c = &instance->progress;
    double Ts = period(instance), elapsed = c->time - c->start_time, samples = elapsed / Ts, n;
    int64_t k = c->next_sample;
    char text[512], expected[32], start[32], ts[32];
    if (past_stop(instance)) return 0;
    n = isfinite(samples) ? nearbyint(samples) : NAN;
    if (n == (double)k && fabs(elapsed - n * Ts) <= HPDOB_GRID_TOLERANCE * Ts) return 1;
    if (elapsed < (double)k * Ts) return 0;
    snprintf(text, sizeof text, "the time event at t = %s s (sample %lld; t_start = %s s, Ts = %s s) was skipped: "
             "enter Event Mode at every nextEventTime the FMU reports (to go back, restore an FMU state)",
             hpdob_repr(c->start_time + (double)k * Ts, expected), (long long)k, hpdob_repr(c->start_time, start),
             hpdob_repr(Ts, ts));
    log_error(instance, function, text);
    return -1;
}

/* The events at `time` for Event Mode: a fixed-step FMU's due sample becomes the active tick. */
static int arm_events(HpdobInstance *instance, const char *function) {
    instance->progress.event_pending = 1;
    if (instance->model->n_states == 0) {
        int due = sample_due(instance, function);
        if (due < 0) return 1;
        instance->progress.tick_active = due;
        instance->progress.tick_computed = 0;
    }
    return 0;
}

/* ---- the Model Exchange functions ------------------------------------------------------------------ */

HPDOB_API int hpdob_me_exit_initialization(HpdobInstance *instance, const char *function) {
    instance->progress.time = instance->progress.start_time;
    instance->progress.last_successful_time = instance->progress.start_time;
    instance->progress.state = HPDOB_EVENT_MODE;  /* the initial event: sample 0 of a fixed-step FMU */
    return arm_events(instance, function);
}

HPDOB_API int hpdob_me_set_time(HpdobInstance *instance, const char *function, double t) {
    char value[32], text[128];
    if (!isfinite(t)) {
        snprintf(text, sizeof text, "time = %s must be finite", hpdob_repr(t, value));
        log_error(instance, function, text);
        return 1;
    }
    instance->progress.time = t;
    instance->progress.last_successful_time = t;
    /* in Event Mode before the events were handled: they are those of the new time */
    if (instance->progress.state == HPDOB_EVENT_MODE && instance->progress.event_pending)
        return arm_events(instance, function);
    return 0;
}

HPDOB_API int hpdob_me_enter_event_mode(HpdobInstance *instance, const char *function) {
    if (arm_events(instance, function)) return 1;
    if (instance->model->enter_event) instance->model->enter_event(instance->values, instance->data);
    instance->progress.state = HPDOB_EVENT_MODE;
    return 0;
}

/* A continuous FMU's events at `time`, on copies committed only on success. */
static int handle_events(HpdobInstance *instance, const char *function) {
    const HpdobModel *model = instance->model;
    HpdobReason why;
    double *values = instance->next_values;
    unsigned char *data = instance->next_data;
    size_t i;
    why.text[0] = '\0';
    memcpy(values, instance->values, model->n_variables * sizeof(double));
    memcpy(data, instance->data, model->data_size);
    if (model->event(values, instance->progress.time, data, &why) != HPDOB_OK) {
        log_error(instance, function, why.text);
        return 1;
    }
    for (i = 0; i < model->n_variables; i++) {
        char text[160], value[32];
        if (model->variables[i].causality == HPDOB_OUTPUT && !isfinite(values[i])) {
            snprintf(text, sizeof text, "the event would make output %s = %s, which is not finite, state unchanged",
                     model->variables[i].name, hpdob_repr(values[i], value));
            log_error(instance, function, text);
            return 1;
        }
    }
    instance->next_values = instance->values;
    instance->next_data = instance->data;
    instance->values = values;
    instance->data = data;
    return 0;
}

HPDOB_API int hpdob_me_update(HpdobInstance *instance, const char *function, int *defined, double *next_time) {
    const HpdobModel *model = instance->model;
    if (model->n_states == 0) {
        if (instance->progress.tick_active) {  /* the sample due now, from the inputs as they are */
            if (hpdob_tick_compute(instance, function)) return 1;
            hpdob_tick_commit(instance);
        }
        instance->progress.event_pending = 0;
        *defined = !past_stop(instance);
        *next_time = *defined ? instance->progress.start_time + (double)instance->progress.next_sample * period(instance)
                              : 0.0;
        return 0;
    }
    if (instance->progress.event_pending && handle_events(instance, function)) return 1;
    instance->progress.event_pending = 0;
    *defined = model->next_event(instance->values, instance->data, next_time);
    if (!*defined) *next_time = 0.0;
    return 0;
}

HPDOB_API int hpdob_me_enter_continuous_time_mode(HpdobInstance *instance, const char *function) {
    if (instance->progress.event_pending) {
        log_error(instance, function, "the events of this instant are not handled yet: call "
                  "fmi2NewDiscreteStates / fmi3UpdateDiscreteStates first (until it needs no further update)");
        return 1;
    }
    instance->progress.state = HPDOB_CONTINUOUS_TIME_MODE;
    return 0;
}

HPDOB_API int hpdob_me_check_states(HpdobInstance *instance, const char *function, const void *array, size_t n,
                                    size_t expected, const char *what) {
    char text[256];
    if (n != expected) {
        snprintf(text, sizeof text, "%s = %lu, but %s has %lu", what, (unsigned long)n, instance->model->name,
                 (unsigned long)expected);
        log_error(instance, function, text);
        return 1;
    }
    if (n > 0 && !array) {
        log_error(instance, function, "the array must not be NULL");
        return 1;
    }
    return 0;
}

HPDOB_API int hpdob_me_get_derivatives(HpdobInstance *instance, const char *function, double dx[], size_t n) {
    HpdobReason why;
    const HpdobModel *model = instance->model;
    if (hpdob_me_check_states(instance, function, dx, n, model->n_states, "the number of continuous states"))
        return 1;
    if (n == 0) return 0;
    why.text[0] = '\0';
    if (model->derivatives(instance->values, instance->progress.time, instance->data, dx, &why) != HPDOB_OK) {
        log_error(instance, function, why.text);
        return 1;
    }
    return 0;
}

HPDOB_API int hpdob_me_get_states(HpdobInstance *instance, const char *function, double x[], size_t n) {
    const HpdobModel *model = instance->model;
    size_t i;
    if (hpdob_me_check_states(instance, function, x, n, model->n_states, "the number of continuous states"))
        return 1;
    for (i = 0; i < n; i++) x[i] = instance->values[model->state_vrs[i]];
    return 0;
}

HPDOB_API int hpdob_me_get_nominals(HpdobInstance *instance, const char *function, double nominals[], size_t n) {
    size_t i;
    if (hpdob_me_check_states(instance, function, nominals, n, instance->model->n_states,
                              "the number of continuous states"))
        return 1;
    for (i = 0; i < n; i++) nominals[i] = 1.0;  /* q_true in rad, qd_true in rad/s: order one */
    return 0;
}

HPDOB_API int hpdob_me_set_states(HpdobInstance *instance, const char *function, const double x[], size_t n) {
    const HpdobModel *model = instance->model;
    size_t i;
    char text[160], value[32];
    if (hpdob_me_check_states(instance, function, x, n, model->n_states, "the number of continuous states"))
        return 1;
    for (i = 0; i < n; i++) {  /* all checks first: a refused call changes nothing */
        if (!isfinite(x[i])) {
            snprintf(text, sizeof text, "continuous state %s = %s must be finite",
                     model->variables[model->state_vrs[i]].name, hpdob_repr(x[i], value));
            log_error(instance, function, text);
            return 1;
        }
    }
    for (i = 0; i < n; i++) instance->values[model->state_vrs[i]] = x[i];
    return 0;
}

HPDOB_API int hpdob_me_refresh_derivatives(HpdobInstance *instance, const char *function, const unsigned int vr[],
                                           size_t nvr) {
    const HpdobModel *model = instance->model;
    double dx[8];
    size_t i, j;
    int wanted = 0;
    if (model->n_states == 0 || !vr || !instance->progress.initialized) return 0;
    for (i = 0; i < nvr && !wanted; i++)
        for (j = 0; j < model->n_states; j++)
            if (vr[i] == model->derivative_vrs[j]) wanted = 1;
    if (!wanted) return 0;
    if (model->n_states > sizeof dx / sizeof dx[0]) return 0;
    if (hpdob_me_get_derivatives(instance, function, dx, model->n_states)) return 1;
    for (j = 0; j < model->n_states; j++) instance->values[model->derivative_vrs[j]] = dx[j];
    return 0;
}
