/* PD position controller with disturbance feedback and its reference trajectory (paper section IV)
 * (mirrors hpdob_fmu/core/controller.py, whose docstring gives the trajectory).
 *
 *   u(k) = Jn (qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)) + bn qd + use_dob * tau_hat(k)
 */
#include "hpdob_controller.h"

#include <math.h>

#include "hpdob_errors.h"

#define TWO_PI (2.0 * 3.141592653589793) /* _TWO_PI = 2.0 * math.pi */

HpdobStatus hpdob_check_reference_params(const HpdobReferenceParams *r, HpdobReferenceParams *out,
                                         HpdobReason *why)
{
    HpdobStatus status;
    if ((status = HPDOB_CHECK_REAL(q_set, r->q_set, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(t_track, r->t_track, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(track_amplitude, r->track_amplitude, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(track_frequency, r->track_frequency, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(blend_time, r->blend_time, why)) != HPDOB_OK) {
        return status;
    }
    *out = *r;
    return HPDOB_OK;
}

HpdobStatus hpdob_make_controller_params(double Kp, double Kd, double Jn, double bn, double Ts, int use_dob,
                                         const HpdobReferenceParams *reference, HpdobControllerParams *out,
                                         HpdobReason *why)
{
    HpdobControllerParams c;
    HpdobStatus status;
    if ((status = HPDOB_CHECK_REAL(Kp, Kp, why)) != HPDOB_OK || (status = HPDOB_CHECK_REAL(Kd, Kd, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(Jn, Jn, why)) != HPDOB_OK || (status = HPDOB_CHECK_REAL(bn, bn, why)) != HPDOB_OK ||
        (status = HPDOB_CHECK_REAL(Ts, Ts, why)) != HPDOB_OK ||
        (status = hpdob_check_boolean("use_dob", use_dob, why)) != HPDOB_OK ||
        (status = hpdob_check_reference_params(reference, &c.reference, why)) != HPDOB_OK) {
        return status;
    }
    c.Kp = Kp;
    c.Kd = Kd;
    c.Jn = Jn;
    c.bn = bn;
    c.Ts = Ts;
    c.use_dob = use_dob;
    *out = c;
    return HPDOB_OK;
}

HpdobStatus hpdob_reference(const HpdobReferenceParams *r, double t, double *q_ref, double *qd_ref,
                            double *qdd_ref, HpdobReason *why)
{
    double tau = t - r->t_track;
    double omega, sin_wt, cos_wt, T, s, ds, dds, A;
    if (tau <= 0.0) {
        *q_ref = r->q_set;
        *qd_ref = 0.0;
        *qdd_ref = 0.0;
        return HPDOB_OK;
    }
    omega = TWO_PI * r->track_frequency;
    if (isinf(omega * tau)) { /* math.sin raises ValueError */
        return hpdob_fail(why, HPDOB_NONFINITE_ERROR, "math domain error");
    }
    sin_wt = sin(omega * tau);
    cos_wt = cos(omega * tau);
    T = r->blend_time;
    if (tau < T) {
        double x = tau / T;
        double x2 = x * x;
        if (T * T == 0.0) { /* ZeroDivisionError in Python */
            return hpdob_fail(why, HPDOB_NONFINITE_ERROR, "float division by zero");
        }
        /* s = 10x^3 - 15x^4 + 6x^5 and its derivatives with respect to tau */
        s = x2 * x * (10.0 + x * (-15.0 + 6.0 * x));
        ds = x2 * (30.0 + x * (-60.0 + 30.0 * x)) / T;
        dds = x * (60.0 + x * (-180.0 + 120.0 * x)) / (T * T);
    } else {
        s = 1.0;
        ds = 0.0;
        dds = 0.0;
    }
    A = r->track_amplitude;
    *q_ref = r->q_set + A * s * sin_wt;
    *qd_ref = A * (ds * sin_wt + s * omega * cos_wt);
    *qdd_ref = A * (dds * sin_wt + 2.0 * ds * omega * cos_wt - s * omega * omega * sin_wt);
    return HPDOB_OK;
}

HpdobStatus hpdob_control(const HpdobControllerParams *c, int64_t k, double q, double qd, double tau_hat,
                          double *u, double *q_ref, double *qd_ref, HpdobReason *why)
{
    double r_q, r_qd, r_qdd, torque;
    HpdobStatus status = hpdob_reference(&c->reference, (double)k * c->Ts, &r_q, &r_qd, &r_qdd, why);
    if (status != HPDOB_OK) {
        return status;
    }
    /* u = Jn (qdd_ref + Kp e + Kd e') + bn q' + tau_hat */
    torque = c->Jn * (r_qdd + c->Kp * (r_q - q) + c->Kd * (r_qd - qd)) + c->bn * qd;
    if (c->use_dob) {
        torque += tau_hat;
    }
    *u = torque;
    *q_ref = r_q;
    *qd_ref = r_qd;
    return HPDOB_OK;
}
