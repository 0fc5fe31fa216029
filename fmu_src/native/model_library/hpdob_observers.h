/* The conventional DOb and the HPDOb of order 1..8, per sample, paper eq. (5)-(21)
 * (mirrors hpdob_fmu/core/observers.py). */
#ifndef HPDOB_OBSERVERS_H
#define HPDOB_OBSERVERS_H

#include <stdint.h>

#include "hpdob_discretization.h"
#include "hpdob_status.h"

#define HPDOB_MAX_ORDER 8

/* One auxiliary-variable recursion, eq. (7): a = 1 - L'D, c = L'(A + D L' - I), lb = L'B, L. */
typedef struct {
    double a, c1, c2, lb, l1, l2;
} HpdobLoopCoefficients;

/* Delta_hat(k) = sum_{j=0..order} weights[j] tau_hat_p(k - j); weights[j > order] are 0. */
typedef struct {
    int order;
    double Jn, bn, Ts, g_o, g_p;
    HpdobDiscreteServo model;
    HpdobLoopCoefficients observer, predictor;
    double weights[HPDOB_MAX_ORDER + 1];
} HpdobObserverParams;

/* State after sample k; history[0..order-1] = tau_hat_p(k-1), ..., tau_hat_p(k-order), the rest 0.
 * For order 0, z_p, tau_hat_p, delta_hat and history are 0 (as the Python core's empty tuple). */
typedef struct {
    int64_t k;
    double z, z_p, tau_hat, tau_hat_p, delta_hat;
    double history[HPDOB_MAX_ORDER];
    double q, qd;
} HpdobObserverState;

/* gain_vector: L = g / |D_Dn|_1 [1, 1]^T, eq. (21). */
void hpdob_gain_vector(const HpdobDiscreteServo *model, double g, double *l1, double *l2);

/* loop_coefficients: the recursion eq. (7) for gain g on model. */
void hpdob_loop_coefficients(const HpdobDiscreteServo *model, double g, HpdobLoopCoefficients *out);

/* change_weights(order), 0 <= order <= HPDOB_MAX_ORDER: the same doubles as the Python core's exact
 * Fraction sum rounded once.  Writes order + 1 weights (none for order 0) and zeros up to
 * HPDOB_MAX_ORDER; HPDOB_PARAMETER_ERROR for an order out of range. */
HpdobStatus hpdob_change_weights(int order, double weights[HPDOB_MAX_ORDER + 1], HpdobReason *why);

/* make_observer_params(Jn, bn, Ts, g_o, g_p, order).  The Python g_p=None has no C twin: pass the
 * value; for order 0 it must be finite and is stored as is (the ConventionalDOb passes g_p = g,
 * which gives the same params as Python's None). */
HpdobStatus hpdob_make_observer_params(double Jn, double bn, double Ts, double g_o, double g_p, int order,
                                       HpdobObserverParams *out, HpdobReason *why);

/* start(p, q0, qd0, tau_hat_start): state at sample 0.  Non-finite q0/qd0: HPDOB_NONFINITE_ERROR
 * ("input q = nan is not finite"); non-finite tau_hat_start: HPDOB_PARAMETER_ERROR. */
HpdobStatus hpdob_observer_start(const HpdobObserverParams *p, double q0, double qd0, double tau_hat_start,
                                 HpdobObserverState *out, HpdobReason *why);

/* step(p, s, q, qd, u_prev): sample k from k-1 with x(k) = (q, qd) and u(k-1).  Non-finite input or
 * estimate: HPDOB_NONFINITE_ERROR and *out untouched.  out may be the same object as s. */
HpdobStatus hpdob_observer_step(const HpdobObserverParams *p, const HpdobObserverState *s, double q, double qd,
                                double u_prev, HpdobObserverState *out, HpdobReason *why);

#endif
