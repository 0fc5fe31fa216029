/* The glue of the three observer FMUs (ConventionalDOb, HPDOb1, HPDOb2): the hooks of HpdobModel over
 * hpdob_observers.h, included once by fmus/<Name>.c after it defined HPDOB_OBSERVER_ORDER and
 * included its generated hpdob_variables.h.
 *
 * Sample 0 (the preview before the first doStep, and the first doStep itself) is
 * hpdob_observer_start with q(0), qd(0); sample k > 0 is hpdob_observer_step with q(k), qd(k) and
 * u = u(k-1).
 */
#ifndef HPDOB_OBSERVER_FMU_H
#define HPDOB_OBSERVER_FMU_H

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hpdob.h"
#include "hpdob_instance.h"

typedef struct {
    HpdobObserverParams params;
    HpdobObserverState state;
} ObserverData;

#if HPDOB_OBSERVER_ORDER == 0
#define OBSERVER_GAINS(values) (values)[HPDOB_VR_g], (values)[HPDOB_VR_g] /* no predictor: g_p = g, unused */
#else
#define OBSERVER_GAINS(values) (values)[HPDOB_VR_g_o], (values)[HPDOB_VR_g_p]
#endif

/* Refuse coefficients that overflowed: each parameter within its bounds, but e.g. Ts = 1e300 overflows
 * the discretisation.  The message names the Real parameters and the first four non-finite fields, as
 * hpdob_fmu/core/fmu_records.py does for the Python flavour. */
static HpdobStatus check_coefficients(const double *values, const HpdobObserverParams *p, HpdobReason *why) {
    const struct { const char *name; double value; } fields[] = {
        {"model.a11", p->model.a11}, {"model.a12", p->model.a12}, {"model.a21", p->model.a21},
        {"model.a22", p->model.a22}, {"model.b1", p->model.b1}, {"model.b2", p->model.b2},
        {"observer.a", p->observer.a}, {"observer.c1", p->observer.c1}, {"observer.c2", p->observer.c2},
        {"observer.lb", p->observer.lb}, {"observer.l1", p->observer.l1}, {"observer.l2", p->observer.l2},
        {"predictor.a", p->predictor.a}, {"predictor.c1", p->predictor.c1}, {"predictor.c2", p->predictor.c2},
        {"predictor.lb", p->predictor.lb}, {"predictor.l1", p->predictor.l1}, {"predictor.l2", p->predictor.l2},
    };
    char given[200] = "", overflowed[120] = "", number[HPDOB_REPR_SIZE];
    size_t i, n_over = 0;
    for (i = 0; i < sizeof fields / sizeof fields[0]; i++)
        if (!isfinite(fields[i].value) && n_over++ < 4)
            snprintf(overflowed + strlen(overflowed), sizeof overflowed - strlen(overflowed), "%s%s",
                     n_over > 1 ? ", " : "", fields[i].name);
    if (n_over == 0) return HPDOB_OK;
    for (i = 0; i < HPDOB_N_VARIABLES; i++)
        if (hpdob_variables[i].causality == HPDOB_PARAMETER && hpdob_variables[i].type == HPDOB_REAL)
            snprintf(given + strlen(given), sizeof given - strlen(given), "%s%s = %s", given[0] ? ", " : "",
                     hpdob_variables[i].name, hpdob_repr(values[i], number));
    return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "the parameters (%s) give non-finite coefficients (%s): their "
                      "magnitudes overflow", given, overflowed);
}

static HpdobStatus observer_setup(const double *values, void *data, HpdobReason *why) {
    ObserverData *d = (ObserverData *)data;
    HpdobStatus status = hpdob_make_observer_params(values[HPDOB_VR_Jn], values[HPDOB_VR_bn], values[HPDOB_VR_Ts],
                                                    OBSERVER_GAINS(values), HPDOB_OBSERVER_ORDER, &d->params, why);
    return status != HPDOB_OK ? status : check_coefficients(values, &d->params, why);
}

static void observer_outputs(double *values, const HpdobObserverState *s) {
    values[HPDOB_VR_tau_hat] = s->tau_hat;
#if HPDOB_OBSERVER_ORDER > 0
    values[HPDOB_VR_tau_hat_p] = s->tau_hat_p;
    values[HPDOB_VR_delta_hat] = s->delta_hat;
#endif
}

/* Sample k of the observer: start at k = 0, else one step with u = u(k-1). */
static HpdobStatus observer_sample(double *values, int64_t k, ObserverData *d, HpdobReason *why) {
    HpdobStatus status;
    double q = values[HPDOB_VR_q], qd = values[HPDOB_VR_qd];
    if (k == 0) {
        status = hpdob_observer_start(&d->params, q, qd, values[HPDOB_VR_tau_hat_start], &d->state, why);
        if (status != HPDOB_OK) return status; /* includes the sample-0 finiteness guard */
    } else {
        status = hpdob_observer_step(&d->params, &d->state, q, qd, values[HPDOB_VR_u], &d->state, why);
        if (status != HPDOB_OK) return status;
    }
    observer_outputs(values, &d->state);
    return HPDOB_OK;
}

static HpdobStatus observer_initial(double *values, double t0, void *data, HpdobReason *why) {
    (void)t0;
    return observer_sample(values, 0, (ObserverData *)data, why);
}

static HpdobStatus observer_step(double *values, int64_t k, double t, double h, void *data, HpdobReason *why) {
    (void)t;
    (void)h;
    return observer_sample(values, k, (ObserverData *)data, why);
}

HPDOB_API const HpdobModel hpdob_model = {
    HPDOB_MODEL_IDENTIFIER, HPDOB_TOKEN, hpdob_variables, HPDOB_N_VARIABLES, HPDOB_FIXED_STEP, HPDOB_TS_VR,
    HPDOB_CLOCKED, HPDOB_CLOCK_VR,
    sizeof(ObserverData), observer_setup, observer_initial, observer_step,
    HPDOB_N_STATES, hpdob_state_vrs, hpdob_derivative_vrs, /* no continuous states: the core's sampled events */
    NULL, NULL, NULL, NULL,
};

#endif
