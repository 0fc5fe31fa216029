/* The conventional DOb and the HPDOb, paper eq. (5)-(21), per sample
 * (mirrors hpdob_fmu/core/observers.py, whose docstring gives the recursion).
 *
 *   z(k) = (1 - L'D) z(k-1) + L'(A + D L' - I) x(k-1) + L'B u(k-1) [+ Delta_hat(k-1)]   eq. (7)/(12)/(17)
 *   tau_hat(k) = z(k) - L' x(k)                                                        eq. (8)
 *   Delta_hat(k) = sum_{m=1..N} nabla^m tau_hat_p(k) / m!                              eq. (13)-(14)
 */
#include "hpdob_observers.h"

#include <inttypes.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "hpdob_errors.h"

void hpdob_gain_vector(const HpdobDiscreteServo *model, double g, double *l1, double *l2)
{
    /* eq. (21): L = g / |D_Dn|_1 [1, 1]^T, so that L'D_Dn = g */
    double norm1 = fabs(model->b1) + fabs(model->b2);
    *l1 = g / norm1;
    *l2 = g / norm1;
}

void hpdob_loop_coefficients(const HpdobDiscreteServo *model, double g, HpdobLoopCoefficients *out)
{
    double l1, l2, d1, d2, ld, c1, c2;
    hpdob_gain_vector(model, g, &l1, &l2);
    d1 = model->b1; /* D_D = B_D */
    d2 = model->b2;
    ld = l1 * d1 + l2 * d2;
    /* L'(A + D L' - I): row vector; A - I = [[0, a12], [0, a22 - 1]] since a11 = 1, a21 = 0. */
    c1 = ld * l1 + l1 * (model->a11 - 1.0) + l2 * model->a21;
    c2 = ld * l2 + l1 * model->a12 + l2 * (model->a22 - 1.0);
    out->a = 1.0 - ld;
    out->c1 = c1;
    out->c2 = c2;
    out->lb = l1 * model->b1 + l2 * model->b2;
    out->l1 = l1;
    out->l2 = l2;
}

static HpdobStatus check_order(int order, HpdobReason *why)
{
    if (order < 0 || order > HPDOB_MAX_ORDER) {
        return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "order = %d must be an integer with 0 <= order <= %d", order,
                          HPDOB_MAX_ORDER);
    }
    return HPDOB_OK;
}

HpdobStatus hpdob_change_weights(int order, double weights[HPDOB_MAX_ORDER + 1], HpdobReason *why)
{
    /* w_j = sum_{m=1..N} (-1)^j C(m, j) / m!  (eq. 13-14).  Python sums Fractions and rounds once;
     * here every term is an integer over N!, summed exactly (|numerator| < 2^53), then divided once:
     * a correctly rounded quotient of the same rational, hence the same double. */
    int64_t numerators[HPDOB_MAX_ORDER + 1];
    int64_t factorial = 1; /* N! */
    int m, j;
    HpdobStatus status = check_order(order, why);
    if (status != HPDOB_OK) {
        return status;
    }
    for (m = 2; m <= order; ++m) {
        factorial *= m;
    }
    for (j = 0; j <= HPDOB_MAX_ORDER; ++j) {
        numerators[j] = 0;
    }
    for (m = 1; m <= order; ++m) {
        int64_t over = factorial; /* N! / m! */
        int64_t binomial = 1;     /* C(m, j) */
        int i;
        for (i = 2; i <= m; ++i) {
            over /= i;
        }
        for (j = 0; j <= m; ++j) {
            numerators[j] += (j % 2 == 0 ? 1 : -1) * binomial * over;
            binomial = binomial * (m - j) / (j + 1);
        }
    }
    for (j = 0; j <= HPDOB_MAX_ORDER; ++j) {
        weights[j] = j <= order && order > 0 ? (double)numerators[j] / (double)factorial : 0.0;
    }
    return HPDOB_OK;
}

HpdobStatus hpdob_make_observer_params(double Jn, double bn, double Ts, double g_o, double g_p, int order,
                                       HpdobObserverParams *out, HpdobReason *why)
{
    HpdobObserverParams p;
    HpdobStatus status;
    if ((status = check_order(order, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(Jn, Jn, why)) != HPDOB_OK || (status = HPDOB_CHECK_REAL(bn, bn, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(Ts, Ts, why)) != HPDOB_OK ||
        (status = hpdob_zoh_servo(Jn, bn, Ts, &p.model, why)) != HPDOB_OK ||
        (status = order == 0 ? HPDOB_CHECK_REAL(g, g_o, why) : HPDOB_CHECK_REAL(g_o, g_o, why)) != HPDOB_OK) {
        return status;
    }
    if (order == 0) {
        status = hpdob_require_finite("g_p", g_p, why); /* Python's g_p=None is g_p = g_o */
    } else {
        status = HPDOB_CHECK_REAL(g_p, g_p, why);
    }
    if (status != HPDOB_OK) {
        return status;
    }
    if (fabs(p.model.b1) + fabs(p.model.b2) == 0.0) { /* gain_vector: ZeroDivisionError in Python */
        return hpdob_fail(why, HPDOB_NONFINITE_ERROR, "float division by zero");
    }
    p.order = order;
    p.Jn = Jn;
    p.bn = bn;
    p.Ts = Ts;
    p.g_o = g_o;
    p.g_p = g_p;
    hpdob_loop_coefficients(&p.model, g_o, &p.observer);
    hpdob_loop_coefficients(&p.model, g_p, &p.predictor);
    hpdob_change_weights(order, p.weights, why);
    *out = p;
    return HPDOB_OK;
}

static HpdobStatus check_input(const char *name, double value, HpdobReason *why)
{
    char v[HPDOB_REPR_SIZE];
    if (!isfinite(value)) {
        return hpdob_fail(why, HPDOB_NONFINITE_ERROR, "input %s = %s is not finite", name, hpdob_repr(value, v));
    }
    return HPDOB_OK;
}

HpdobStatus hpdob_observer_start(const HpdobObserverParams *p, double q0, double qd0, double tau_hat_start,
                                 HpdobObserverState *out, HpdobReason *why)
{
    const HpdobLoopCoefficients *o = &p->observer, *pr = &p->predictor;
    HpdobObserverState s;
    HpdobStatus status;
    int j;
    if ((status = check_input("q", q0, why)) != HPDOB_OK || (status = check_input("qd", qd0, why)) != HPDOB_OK ||
        (status = hpdob_require_finite("tau_hat_start", tau_hat_start, why)) != HPDOB_OK) {
        return status;
    }
    memset(&s, 0, sizeof s);
    s.k = 0;
    s.z = o->l1 * q0 + o->l2 * qd0 + tau_hat_start;
    s.tau_hat = tau_hat_start;
    s.q = q0;
    s.qd = qd0;
    if (p->order > 0) {
        s.z_p = pr->l1 * q0 + pr->l2 * qd0 + tau_hat_start;
        s.tau_hat_p = tau_hat_start;
        for (j = 0; j < p->order; ++j) {
            s.history[j] = tau_hat_start;
        }
    }
    if (!(isfinite(s.z) && isfinite(s.z_p))) { /* step() checks what derives from them */
        char z[HPDOB_REPR_SIZE], z_p[HPDOB_REPR_SIZE], q[HPDOB_REPR_SIZE], qd[HPDOB_REPR_SIZE];
        return hpdob_fail(why, HPDOB_NONFINITE_ERROR,
                          "sample 0: the observer state is not finite (z = %s, z_p = %s): L'x(0) overflows for "
                          "q = %s, qd = %s", hpdob_repr(s.z, z), hpdob_repr(s.z_p, z_p), hpdob_repr(q0, q),
                          hpdob_repr(qd0, qd));
    }
    *out = s;
    return HPDOB_OK;
}

HpdobStatus hpdob_observer_step(const HpdobObserverParams *p, const HpdobObserverState *s, double q, double qd,
                                double u_prev, HpdobObserverState *out, HpdobReason *why)
{
    const HpdobLoopCoefficients *o = &p->observer;
    HpdobObserverState new_state;
    HpdobStatus status;
    double z, tau_hat;
    int j;
    if ((status = check_input("q", q, why)) != HPDOB_OK || (status = check_input("qd", qd, why)) != HPDOB_OK ||
        (status = check_input("u", u_prev, why)) != HPDOB_OK) {
        return status;
    }
    /* eq. (17): z_o(k) = (1 - L'D) z_o(k-1) + L'(A + D L' - I) x(k-1) + L'B u(k-1) + Delta_hat(k-1) */
    z = o->a * s->z + o->c1 * s->q + o->c2 * s->qd + o->lb * u_prev + s->delta_hat;
    tau_hat = z - o->l1 * q - o->l2 * qd; /* eq. (8) */
    new_state.k = s->k + 1;
    new_state.z = z;
    new_state.z_p = 0.0;
    new_state.tau_hat = tau_hat;
    new_state.tau_hat_p = 0.0;
    new_state.delta_hat = 0.0;
    for (j = p->order; j < HPDOB_MAX_ORDER; ++j) {
        new_state.history[j] = 0.0;
    }
    new_state.q = q;
    new_state.qd = qd;
    if (p->order > 0) {
        const HpdobLoopCoefficients *pr = &p->predictor;
        const double *w = p->weights;
        double z_p, tau_hat_p, delta_hat;
        /* eq. (12): the predictor is a conventional DOb with gain g_p */
        z_p = pr->a * s->z_p + pr->c1 * s->q + pr->c2 * s->qd + pr->lb * u_prev;
        tau_hat_p = z_p - pr->l1 * q - pr->l2 * qd;
        /* history: tau_hat_p(k-1), ..., tau_hat_p(k-N) */
        new_state.history[0] = s->tau_hat_p;
        for (j = 1; j < p->order; ++j) {
            new_state.history[j] = s->history[j - 1];
        }
        /* eq. (18)/(19): Delta_hat(k) = sum_j w_j tau_hat_p(k - j) */
        delta_hat = w[0] * tau_hat_p;
        for (j = 1; j <= p->order; ++j) {
            delta_hat += w[j] * new_state.history[j - 1];
        }
        new_state.z_p = z_p;
        new_state.tau_hat_p = tau_hat_p;
        new_state.delta_hat = delta_hat;
    }
    if (!(isfinite(new_state.tau_hat) && isfinite(new_state.tau_hat_p) && isfinite(new_state.delta_hat))) {
        char v[HPDOB_REPR_SIZE];
        return hpdob_fail(why, HPDOB_NONFINITE_ERROR, "sample %" PRId64 ": the estimate is not finite (tau_hat = %s); state kept",
                          s->k + 1, hpdob_repr(new_state.tau_hat, v));
    }
    *out = new_state;
    return HPDOB_OK;
}
