/* Servo plant of the paper's simulations: dynamics, disturbance model and sensor
 * (mirrors hpdob_fmu/core/plant.py, whose docstring gives the model and the accuracy figures).
 *
 *   J q'' + b q' = u - tau_d(t, q, q'),
 *   tau_d = coulomb tanh(q'/coulomb_velocity) + gravity sin(q)
 *         + periodic_amplitude sin(2 pi periodic_frequency t + periodic_phase)
 *         + step_load [t >= step_time] + tau_in.
 */
#include "hpdob_fp_contract.h" /* first: the order of floating-point operations as written */
#include "hpdob_plant.h"

#include <math.h>

#include "hpdob_errors.h"

#define TWO_PI (2.0 * 3.141592653589793) /* twice the double nearest pi (exact), the core's 2 pi */

static double max_one(double x)
{
    return x > 1.0 ? x : 1.0; /* the larger of x and 1; 1 when x is NaN */
}

HPDOB_API HpdobStatus hpdob_check_disturbance_params(const HpdobDisturbanceParams *d, HpdobDisturbanceParams *out,
                                           HpdobReason *why)
{
    HpdobStatus status;
    char v[HPDOB_REPR_SIZE], low[HPDOB_REPR_SIZE];
    if ((status = HPDOB_CHECK_REAL(coulomb, d->coulomb, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(coulomb_velocity, d->coulomb_velocity, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(gravity, d->gravity, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(periodic_amplitude, d->periodic_amplitude, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(periodic_frequency, d->periodic_frequency, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(periodic_phase, d->periodic_phase, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(step_load, d->step_load, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(step_time, d->step_time, why)) != HPDOB_OK) {
        return status;
    }
    if (isinf(1.0 / d->coulomb_velocity)) { /* tanh(qd / coulomb_velocity) would be nan at rest */
        return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "coulomb_velocity = %s must be >= %s: its inverse would overflow",
                          hpdob_repr(d->coulomb_velocity, v), hpdob_repr(HPDOB_SMALLEST_coulomb_velocity, low));
    }
    *out = *d;
    return HPDOB_OK;
}

HPDOB_API HpdobStatus hpdob_make_plant_params(double J, double b, const HpdobDisturbanceParams *disturbance,
                                    int64_t n_substeps, HpdobPlantParams *out, HpdobReason *why)
{
    HpdobPlantParams p;
    HpdobStatus status;
    if ((status = HPDOB_CHECK_REAL(J, J, why)) != HPDOB_OK || (status = HPDOB_CHECK_REAL(b, b, why)) != HPDOB_OK ||
        (status = hpdob_check_disturbance_params(disturbance, &p.disturbance, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_INTEGER(n_substeps, n_substeps, why)) != HPDOB_OK) {
        return status;
    }
    p.J = J;
    p.b = b;
    p.n_substeps = n_substeps;
    *out = p;
    return HPDOB_OK;
}

HPDOB_API HpdobStatus hpdob_make_sensor_params(int64_t encoder_counts, double velocity_noise, int64_t seed,
                                     HpdobSensorParams *out, HpdobReason *why)
{
    HpdobStatus status;
    if ((status = HPDOB_CHECK_INTEGER(encoder_counts, encoder_counts, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(velocity_noise, velocity_noise, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_INTEGER(seed, seed, why)) != HPDOB_OK) {
        return status;
    }
    out->encoder_counts = encoder_counts;
    out->velocity_noise = velocity_noise;
    out->seed = seed;
    return HPDOB_OK;
}

HPDOB_API void hpdob_make_rng(const HpdobSensorParams *s, HpdobRng *out)
{
    hpdob_rng_seed(out, s->seed < 0 ? (uint64_t)0 - (uint64_t)s->seed : (uint64_t)s->seed);
}

/* Coulomb + gravity + periodic part of tau_d (the terms smooth in t).  *domain_error is set for an
 * infinite sine argument, which has no sine; the sum is then meaningless. */
static double smooth_terms(double coulomb, double inv_width, double gravity, double amplitude, double omega,
                           double phase, double t, double q, double qd, int *domain_error)
{
    double angle = omega * t + phase;
    if (isinf(q) || isinf(angle)) {
        *domain_error = 1;
    }
    return coulomb * tanh(qd * inv_width) + gravity * sin(q) + amplitude * sin(angle);
}

/* Whether the step load acts at t: t >= step_time within HPDOB_STEP_TIME_TOLERANCE. */
static int load_on(const HpdobDisturbanceParams *d, double t)
{
    return t >= d->step_time - HPDOB_STEP_TIME_TOLERANCE * max_one(fabs(d->step_time));
}

HPDOB_API int hpdob_load_on(const HpdobDisturbanceParams *d, double t)
{
    return load_on(d, t);
}

HPDOB_API HpdobStatus hpdob_disturbance_torque(const HpdobDisturbanceParams *d, double t, double q, double qd,
                                     double tau_in, double *out, HpdobReason *why)
{
    int domain_error = 0;
    double smooth = smooth_terms(d->coulomb, 1.0 / d->coulomb_velocity, d->gravity, d->periodic_amplitude,
                                 TWO_PI * d->periodic_frequency, d->periodic_phase, t, q, qd, &domain_error);
    if (domain_error) {
        return hpdob_fail(why, HPDOB_NONFINITE_ERROR, "math domain error");
    }
    *out = smooth + (load_on(d, t) ? d->step_load : 0.0) + tau_in;
    return HPDOB_OK;
}

/* n_substeps RK4 sub-steps of J q'' = force - b q' - tau_smooth(t, q, q') over [t0, t0 + h].
 * Returns 0 on an infinite sine argument (the sub-step has no value), else 1. */
static int rk4(const HpdobPlantParams *p, double t0, double h, double *q_io, double *qd_io, double force)
{
    const HpdobDisturbanceParams *d = &p->disturbance;
    double c = d->coulomb, w = 1.0 / d->coulomb_velocity, g = d->gravity;
    double a = d->periodic_amplitude, omega = TWO_PI * d->periodic_frequency, phase = d->periodic_phase;
    double inv_J = 1.0 / p->J;
    double b = p->b;
    int64_t n = p->n_substeps;
    double dt = h / (double)n;
    double half = 0.5 * dt;
    double sixth = dt / 6.0;
    double q = *q_io, qd = *qd_io;
    int domain_error = 0;
    int64_t i;
    for (i = 0; i < n; ++i) {
        double t = t0 + (double)i * dt; /* sub-step start, never accumulated */
        double t_mid = t + half;
        double a1, q2, v2, a2, q3, v3, a3, q4, v4, t_end, a4;
        /* q'' = (u - tau_in - step_load - b q' - tau_smooth(t, q, q')) / J at the four RK4 stages */
        a1 = (force - b * qd - smooth_terms(c, w, g, a, omega, phase, t, q, qd, &domain_error)) * inv_J;
        q2 = q + half * qd;
        v2 = qd + half * a1;
        a2 = (force - b * v2 - smooth_terms(c, w, g, a, omega, phase, t_mid, q2, v2, &domain_error)) * inv_J;
        q3 = q + half * v2;
        v3 = qd + half * a2;
        a3 = (force - b * v3 - smooth_terms(c, w, g, a, omega, phase, t_mid, q3, v3, &domain_error)) * inv_J;
        q4 = q + dt * v3;
        v4 = qd + dt * a3;
        t_end = t0 + (double)(i + 1) * dt;
        a4 = (force - b * v4 - smooth_terms(c, w, g, a, omega, phase, t_end, q4, v4, &domain_error)) * inv_J;
        if (domain_error) {
            return 0;
        }
        q = q + sixth * (qd + 2.0 * (v2 + v3) + v4);
        qd = qd + sixth * (a1 + 2.0 * (a2 + a3) + a4);
    }
    *q_io = q;
    *qd_io = qd;
    return 1;
}

HPDOB_API HpdobStatus hpdob_plant_derivatives(const HpdobPlantParams *p, double t, double q, double qd, double u,
                                              double tau_in, int load, double *dq, double *dqd, HpdobReason *why)
{
    const HpdobDisturbanceParams *d = &p->disturbance;
    double force = u - tau_in, a;
    int domain_error = 0;
    if (load) {
        force = force - d->step_load;
    }
    /* rk4's stage: (force - b q' - tau_smooth(t, q, q')) * inv_J, with its w, omega and inv_J */
    a = (force - p->b * qd - smooth_terms(d->coulomb, 1.0 / d->coulomb_velocity, d->gravity, d->periodic_amplitude,
                                          TWO_PI * d->periodic_frequency, d->periodic_phase, t, q, qd,
                                          &domain_error)) * (1.0 / p->J);
    if (domain_error) {
        return hpdob_fail(why, HPDOB_NONFINITE_ERROR, "math domain error");
    }
    if (!(isfinite(qd) && isfinite(a))) {
        char v_t[HPDOB_REPR_SIZE], v_q[HPDOB_REPR_SIZE], v_qd[HPDOB_REPR_SIZE], v_a[HPDOB_REPR_SIZE],
            v_u[HPDOB_REPR_SIZE], v_tau[HPDOB_REPR_SIZE];
        return hpdob_fail(why, HPDOB_NONFINITE_ERROR,
                          "plant state derivative (der(q_true), der(qd_true)) = (%s, %s) at t = %s is not finite "
                          "(q_true = %s, u = %s, tau_in = %s)", hpdob_repr(qd, v_qd), hpdob_repr(a, v_a),
                          hpdob_repr(t, v_t), hpdob_repr(q, v_q), hpdob_repr(u, v_u), hpdob_repr(tau_in, v_tau));
    }
    *dq = qd;
    *dqd = a;
    return HPDOB_OK;
}

HPDOB_API HpdobStatus hpdob_advance(const HpdobPlantParams *p, double t0, double h, double q, double qd, double u,
                          double tau_in, double *q_out, double *qd_out, HpdobReason *why)
{
    const HpdobDisturbanceParams *d = &p->disturbance;
    double force, t_switch, tolerance, q1 = q, qd1 = qd;
    int ok;
    if (!(h > 0.0)) {
        char v[HPDOB_REPR_SIZE];
        if (h == 0.0) {
            *q_out = q;
            *qd_out = qd;
            return HPDOB_OK;
        }
        return hpdob_fail(why, HPDOB_STEP_ERROR, "h = %s must be >= 0", hpdob_repr(h, v));
    }
    force = u - tau_in;
    t_switch = d->step_time;
    tolerance = HPDOB_STEP_TIME_TOLERANCE * max_one(fabs(t_switch));
    if (d->step_load != 0.0 && t0 + tolerance < t_switch && t_switch < t0 + h - tolerance) {
        ok = rk4(p, t0, t_switch - t0, &q1, &qd1, force) &&
             rk4(p, t_switch, t0 + h - t_switch, &q1, &qd1, force - d->step_load);
    } else {
        ok = rk4(p, t0, h, &q1, &qd1, load_on(d, t0 + 0.5 * h) ? force - d->step_load : force);
    }
    if (!ok) { /* math.sin of an infinite position */
        q1 = qd1 = NAN;
    }
    if (!(isfinite(q1) && isfinite(qd1))) {
        char v_q1[HPDOB_REPR_SIZE], v_qd1[HPDOB_REPR_SIZE], v_t[HPDOB_REPR_SIZE], v_q[HPDOB_REPR_SIZE],
            v_qd[HPDOB_REPR_SIZE], v_u[HPDOB_REPR_SIZE], v_tau[HPDOB_REPR_SIZE], v_h[HPDOB_REPR_SIZE];
        return hpdob_fail(why, HPDOB_NONFINITE_ERROR,
                          "plant state (q, qd) = (%s, %s) at t = %s is not finite; it started at (%s, %s) with "
                          "u = %s, tau_in = %s, h = %s (expected finite inputs and a step the integrator can "
                          "resolve)",
                          hpdob_repr(q1, v_q1), hpdob_repr(qd1, v_qd1), hpdob_repr(t0 + h, v_t), hpdob_repr(q, v_q),
                          hpdob_repr(qd, v_qd), hpdob_repr(u, v_u), hpdob_repr(tau_in, v_tau), hpdob_repr(h, v_h));
    }
    *q_out = q1;
    *qd_out = qd1;
    return HPDOB_OK;
}

HPDOB_API void hpdob_measure(const HpdobSensorParams *s, double q, double qd, HpdobRng *rng, double *q_m, double *qd_m)
{
    if (s->encoder_counts != 0) {
        double res = TWO_PI / (double)s->encoder_counts;
        q = rint(q / res) * res; /* round(x, 0): half even on the exact value, NaN/inf pass through */
    }
    if (s->velocity_noise != 0.0) {
        qd = qd + hpdob_rng_gauss(rng, 0.0, s->velocity_noise);
    }
    *q_m = q;
    *qd_m = qd;
}

HPDOB_API double hpdob_nominal_disturbance(double J, double b, double Jn, double bn, double qd, double u, double tau_d)
{
    /* eq. (2) corrected: the torque that makes Jn q'' + bn q' = u - tau_dn reproduce the true q'' */
    return (Jn / J) * (tau_d + b * qd - u) + u - bn * qd;
}
