/* Exact zero-order-hold discretisation of the servo model, paper eq. (1)-(4)
 * (mirrors hpdob_fmu/core/discretization.py, which derives the closed form).
 *
 * With a = b/J and x = a Ts:  A_D = [[1, Ts phi1(x)], [0, exp(-x)]],
 * B_D = D_D = (1/J) [Ts^2 phi2(x), Ts phi1(x)]^T, phi1 = (1 - e^-x)/x, phi2 = (x - 1 + e^-x)/x^2;
 * phi2 is summed from its Taylor series below HPDOB_SERIES_BELOW. */
#include "hpdob_discretization.h"

#include <math.h>

#include "hpdob_errors.h"

/* (1 - e^-x) / x, accurate for all x >= 0 (1 at x = 0). */
static double phi1(double x)
{
    if (x == 0.0) {
        return 1.0;
    }
    return -expm1(-x) / x;
}

/* (x - 1 + e^-x) / x^2, accurate for all x >= 0 (1/2 at x = 0). */
static double phi2(double x)
{
    if (x < HPDOB_SERIES_BELOW) {
        double total = 0.0;
        double term = 0.5; /* n = 0: 1/2! */
        int n;
        for (n = 0; n < HPDOB_SERIES_TERMS; ++n) {
            total += term;
            term *= -x / (double)(n + 3);
        }
        return total;
    }
    return (x + expm1(-x)) / (x * x);
}

HpdobStatus hpdob_zoh_servo(double J, double b, double Ts, HpdobDiscreteServo *out, HpdobReason *why)
{
    HpdobStatus status;
    double x, p1;
    if ((status = hpdob_require_positive("J", J, why)) != HPDOB_OK ||
        (status = hpdob_require_nonnegative("b", b, why)) != HPDOB_OK ||
        (status = hpdob_require_positive("Ts", Ts, why)) != HPDOB_OK) {
        return status;
    }
    x = (b / J) * Ts;
    p1 = phi1(x);
    out->a11 = 1.0;
    out->a12 = Ts * p1;
    out->a21 = 0.0;
    out->a22 = exp(-x);
    out->b1 = Ts * Ts * phi2(x) / J;
    out->b2 = Ts * p1 / J;
    return HPDOB_OK;
}
