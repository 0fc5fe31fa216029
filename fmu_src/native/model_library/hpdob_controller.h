/* PD position controller with disturbance feedback and its reference trajectory (paper section IV)
 * (mirrors hpdob_fmu/core/controller.py). */
#ifndef HPDOB_CONTROLLER_H
#define HPDOB_CONTROLLER_H

#include <stdint.h>

#include "hpdob_bounds.h"
#include "hpdob_status.h"

typedef struct {
    double q_set, t_track, track_amplitude, track_frequency, blend_time;
} HpdobReferenceParams;

/* Initialiser with the Python defaults of ReferenceParams() (hpdob_bounds.h). */
#define HPDOB_REFERENCE_DEFAULTS                                                                   \
    { HPDOB_DEFAULT_q_set, HPDOB_DEFAULT_t_track, HPDOB_DEFAULT_track_amplitude,                   \
      HPDOB_DEFAULT_track_frequency, HPDOB_DEFAULT_blend_time }

typedef struct {
    double Kp, Kd, Jn, bn, Ts;
    int use_dob; /* 0 or 1 */
    HpdobReferenceParams reference;
} HpdobControllerParams;

/* check_reference_params(r): the checked copy in *out. */
HpdobStatus hpdob_check_reference_params(const HpdobReferenceParams *r, HpdobReferenceParams *out,
                                         HpdobReason *why);

/* make_controller_params(Kp, Kd, Jn, bn, Ts, use_dob, reference); use_dob must be 0 or 1. */
HpdobStatus hpdob_make_controller_params(double Kp, double Kd, double Jn, double bn, double Ts, int use_dob,
                                         const HpdobReferenceParams *reference, HpdobControllerParams *out,
                                         HpdobReason *why);

/* reference(r, t) -> (q_ref, qd_ref, qdd_ref).  Refuses (HPDOB_NONFINITE_ERROR) where Python raises:
 * an infinite sine argument ("math domain error"), a blend_time whose square underflows to 0
 * ("float division by zero"). */
HpdobStatus hpdob_reference(const HpdobReferenceParams *r, double t, double *q_ref, double *qd_ref,
                            double *qdd_ref, HpdobReason *why);

/* control(c, k, q, qd, tau_hat) -> (u, q_ref, qd_ref), reference at t_k = k * Ts. */
HpdobStatus hpdob_control(const HpdobControllerParams *c, int64_t k, double q, double qd, double tau_hat,
                          double *u, double *q_ref, double *qd_ref, HpdobReason *why);

#endif
