/* Parameter checks and the message format, in one place (mirrors hpdob_fmu/core/errors.py and the
 * check of hpdob_fmu/core/parameters.py, whose table of bounds hpdob_bounds.h copies).
 *
 * Every message of the model library is written by the functions of this file, so a change of the
 * Python core's wording is mirrored here only.
 */
#ifndef HPDOB_ERRORS_H
#define HPDOB_ERRORS_H

#include <stddef.h>
#include <stdint.h>

#include "hpdob_bounds.h"
#include "hpdob_status.h"

/* Longest text of hpdob_repr: "-2.2250738585072014e-308" has 24 characters. */
#define HPDOB_REPR_SIZE 32

/* Python's repr(float): the shortest digits that read back to x, an exponent when the decimal
 * exponent is < -4 or >= 16, a trailing ".0" on integral values, "inf", "-inf", "nan".
 * Writes at most HPDOB_REPR_SIZE bytes (NUL included) into buf; returns buf. */
char *hpdob_repr(double x, char buf[HPDOB_REPR_SIZE]);

/* Fill why->text with a printf-style message (no-op when why is NULL); returns status. */
HpdobStatus hpdob_fail(HpdobReason *why, HpdobStatus status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* require_finite: "NAME = VALUE must be finite" (the zoh_servo checks, inputs of the core). */
HpdobStatus hpdob_require_finite(const char *name, double value, HpdobReason *why);
/* require_positive: finite and > 0, else "NAME = VALUE must be > 0". */
HpdobStatus hpdob_require_positive(const char *name, double value, HpdobReason *why);
/* require_nonnegative: finite and >= 0, else "NAME = VALUE must be >= 0". */
HpdobStatus hpdob_require_nonnegative(const char *name, double value, HpdobReason *why);

/* parameters.check of a Real: finite ("NAME = VALUE must be finite"), then within bound, else the one
 * message of parameters.violation: "g = 2.5 must satisfy 0 < g < 2", "Jn = 0.0 must be > 0". */
HpdobStatus hpdob_check_real(const char *name, double value, HpdobBound bound, HpdobReason *why);
/* parameters.check of an Integer: within bound, else "seed = -1 must be >= 0",
 * "n_substeps = 0 must satisfy 1 <= n_substeps <= 10000" (the bound's ends are integers below 2^53). */
HpdobStatus hpdob_check_integer(const char *name, int64_t value, HpdobBound bound, HpdobReason *why);
/* parameters.check of a Boolean: 0 or 1 (Python's True/False, 0/1), else "NAME = VALUE must be a Boolean". */
HpdobStatus hpdob_check_boolean(const char *name, int value, HpdobReason *why);

/* parameters.check(NAME, value): the bound of NAME in the table (hpdob_bounds.h), NAME in the message. */
#define HPDOB_CHECK_REAL(name, value, why) hpdob_check_real(#name, value, HPDOB_BOUND_##name, why)
#define HPDOB_CHECK_INTEGER(name, value, why) hpdob_check_integer(#name, value, HPDOB_BOUND_##name, why)

#endif
