/* Parameter checks and the message format, in one place (mirrors hpdob_fmu/core/errors.py).
 *
 * Every message of the model library is written by the functions of this file, so a change of the
 * Python core's wording is mirrored here only.
 */
#ifndef HPDOB_ERRORS_H
#define HPDOB_ERRORS_H

#include <stddef.h>
#include <stdint.h>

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

/* require_finite: "NAME = VALUE must be finite". */
HpdobStatus hpdob_require_finite(const char *name, double value, HpdobReason *why);
/* require_positive: finite and > 0, else "NAME = VALUE must be > 0". */
HpdobStatus hpdob_require_positive(const char *name, double value, HpdobReason *why);
/* require_nonnegative: finite and >= 0, else "NAME = VALUE must be >= 0". */
HpdobStatus hpdob_require_nonnegative(const char *name, double value, HpdobReason *why);
/* require_open_interval: low < value < high, else "NAME = VALUE must satisfy LOW < NAME < HIGH". */
HpdobStatus hpdob_require_open_interval(const char *name, double value, double low, double high,
                                        HpdobReason *why);
/* make_controller_params' use_dob check: 0 or 1, else "NAME = VALUE must be a bool". */
HpdobStatus hpdob_require_bool(const char *name, int value, HpdobReason *why);
/* _require_int of plant.py: value >= low, else "NAME = VALUE must be an integer >= LOW". */
HpdobStatus hpdob_require_int(const char *name, int64_t value, int64_t low, HpdobReason *why);

#endif
