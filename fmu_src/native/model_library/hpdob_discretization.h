/* Exact zero-order-hold discretisation of the servo model, paper eq. (1)-(4)
 * (mirrors hpdob_fmu/core/discretization.py). */
#ifndef HPDOB_DISCRETIZATION_H
#define HPDOB_DISCRETIZATION_H

#include "hpdob_status.h"

#define HPDOB_SERIES_BELOW 0.05 /* _SERIES_BELOW: phi2 from its Taylor series below this x */
#define HPDOB_SERIES_TERMS 12   /* _SERIES_TERMS */

/* x(k+1) = A_D x(k) + B_D u(k) - D_D tau(k), D_D = B_D; A_D row-major, a21 always 0. */
typedef struct {
    double a11, a12, a21, a22, b1, b2;
} HpdobDiscreteServo;

/* zoh_servo(J, b, Ts): J > 0, b >= 0, Ts > 0 (HPDOB_PARAMETER_ERROR otherwise). */
HpdobStatus hpdob_zoh_servo(double J, double b, double Ts, HpdobDiscreteServo *out, HpdobReason *why);

#endif
