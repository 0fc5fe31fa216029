/* Parameter checks and the message format (mirrors hpdob_fmu/core/errors.py and parameters.check). */
#include "hpdob_errors.h"

#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Shortest decimal digits of a finite x > 0 that read back to x, and its exponent: x ~ 0.DIGITS x
 * 10^decpt.  For each precision p, the correctly rounded p digits (printf) are tried, then their
 * neighbours one unit up and down: at a power of two the interval of values that read back to x is
 * wider above x than below, so the nearest p digits can miss it while the next ones hit it (Python's
 * dtoa finds those too). */
static void shortest_digits(double x, char digits[20], int *decpt)
{
    char buf[48];
    int p;
    for (p = 1; p <= 17; ++p) {
        char mantissa[20];
        int exponent, n = 0, i;
        unsigned long long value, candidates[3];
        snprintf(buf, sizeof buf, "%.*e", p - 1, x);
        for (i = 0; buf[i] != 'e'; ++i) {
            if (buf[i] >= '0' && buf[i] <= '9') { /* any locale's decimal point */
                mantissa[n++] = buf[i];
            }
        }
        mantissa[n] = '\0';
        exponent = atoi(buf + i + 1) - (p - 1); /* x ~ mantissa * 10^exponent */
        value = strtoull(mantissa, NULL, 10);
        candidates[0] = value;
        candidates[1] = value + 1;
        candidates[2] = value - 1;
        for (i = 0; i < 3; ++i) {
            int length, k;
            if (candidates[i] == 0) {
                continue;
            }
            snprintf(buf, sizeof buf, "%llue%d", candidates[i], exponent);
            if (strtod(buf, NULL) != x) {
                continue;
            }
            length = snprintf(digits, 20, "%llu", candidates[i]);
            *decpt = exponent + length;
            for (k = length - 1; k > 0 && digits[k] == '0'; --k) {
                digits[k] = '\0';
            }
            return;
        }
    }
    /* not reached: 17 significant digits always read back */
    snprintf(buf, sizeof buf, "%.16e", x);
    digits[0] = buf[0];
    memcpy(digits + 1, buf + 2, 16);
    digits[17] = '\0';
    *decpt = atoi(buf + 19) + 1;
}

char *hpdob_repr(double x, char buf[HPDOB_REPR_SIZE])
{
    char digits[20];
    char *out = buf;
    int decpt, n, i;
    if (isnan(x)) {
        strcpy(buf, "nan");
        return buf;
    }
    if (signbit(x)) {
        *out++ = '-';
        x = -x;
    }
    if (isinf(x)) {
        strcpy(out, "inf");
        return buf;
    }
    if (x == 0.0) {
        strcpy(out, "0.0");
        return buf;
    }
    shortest_digits(x, digits, &decpt);
    n = (int)strlen(digits);
    if (decpt <= -4 || decpt > 16) { /* Python's repr: exponent form, no ".0" */
        *out++ = digits[0];
        if (n > 1) {
            *out++ = '.';
            memcpy(out, digits + 1, (size_t)(n - 1));
            out += n - 1;
        }
        sprintf(out, "e%c%02d", decpt - 1 < 0 ? '-' : '+', abs(decpt - 1));
    } else if (decpt <= 0) {
        *out++ = '0';
        *out++ = '.';
        for (i = 0; i < -decpt; ++i) {
            *out++ = '0';
        }
        strcpy(out, digits);
    } else if (decpt >= n) {
        memcpy(out, digits, (size_t)n);
        out += n;
        for (i = n; i < decpt; ++i) {
            *out++ = '0';
        }
        strcpy(out, ".0");
    } else {
        memcpy(out, digits, (size_t)decpt);
        out += decpt;
        *out++ = '.';
        strcpy(out, digits + decpt);
    }
    return buf;
}

/* errors.format_number: an integral bound without its ".0" (2.0 -> "2"), any other as repr. */
static char *format_number(double x, char buf[HPDOB_REPR_SIZE])
{
    /* from 2^52 up every double is integral; "%.0f" prints all its digits, as str(int(x)) does (a bound
     * is a table entry, short; a 309-digit one would be cut to the buffer) */
    if (isfinite(x) && (fabs(x) >= 0x1p52 || x == (double)(int64_t)x)) {
        snprintf(buf, HPDOB_REPR_SIZE, "%.0f", x == 0.0 ? 0.0 : x); /* str(int(-0.0)) is "0" */
        return buf;
    }
    return hpdob_repr(x, buf);
}

HpdobStatus hpdob_fail(HpdobReason *why, HpdobStatus status, const char *format, ...)
{
    if (why != NULL) {
        va_list args;
        va_start(args, format);
        vsnprintf(why->text, sizeof why->text, format, args);
        va_end(args);
    }
    return status;
}

HpdobStatus hpdob_require_finite(const char *name, double value, HpdobReason *why)
{
    char v[HPDOB_REPR_SIZE];
    if (!isfinite(value)) {
        return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "%s = %s must be finite", name, hpdob_repr(value, v));
    }
    return HPDOB_OK;
}

HpdobStatus hpdob_require_positive(const char *name, double value, HpdobReason *why)
{
    char v[HPDOB_REPR_SIZE];
    HpdobStatus status = hpdob_require_finite(name, value, why);
    if (status == HPDOB_OK && !(value > 0.0)) {
        return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "%s = %s must be > 0", name, hpdob_repr(value, v));
    }
    return status;
}

HpdobStatus hpdob_require_nonnegative(const char *name, double value, HpdobReason *why)
{
    char v[HPDOB_REPR_SIZE];
    HpdobStatus status = hpdob_require_finite(name, value, why);
    if (status == HPDOB_OK && !(value >= 0.0)) {
        return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "%s = %s must be >= 0", name, hpdob_repr(value, v));
    }
    return status;
}

/* parameters.violation: "NAME = VALUE must satisfy LOW < NAME < HIGH" or "NAME = VALUE must be > LOW". */
static HpdobStatus violation(const char *name, const char *value, HpdobBound bound, HpdobReason *why)
{
    char lo[HPDOB_REPR_SIZE], hi[HPDOB_REPR_SIZE];
    const char *low_op = bound.low_open ? "<" : "<=", *high_op = bound.high_open ? "<" : "<=";
    if (bound.has_low && bound.has_high) {
        return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "%s = %s must satisfy %s %s %s %s %s", name, value,
                          format_number(bound.low, lo), low_op, name, high_op, format_number(bound.high, hi));
    }
    if (bound.has_low) {
        return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "%s = %s must be %s %s", name, value,
                          bound.low_open ? ">" : ">=", format_number(bound.low, lo));
    }
    return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "%s = %s must be %s %s", name, value, high_op,
                      format_number(bound.high, hi));
}

/* parameters.check's too_low or too_high (value finite, or an integer exact in a double's compare). */
static int outside(double value, HpdobBound bound)
{
    int too_low = bound.has_low && (bound.low_open ? value <= bound.low : value < bound.low);
    int too_high = bound.has_high && (bound.high_open ? value >= bound.high : value > bound.high);
    return too_low || too_high;
}

HpdobStatus hpdob_check_real(const char *name, double value, HpdobBound bound, HpdobReason *why)
{
    char v[HPDOB_REPR_SIZE];
    HpdobStatus status = hpdob_require_finite(name, value, why);
    if (status == HPDOB_OK && outside(value, bound)) {
        return violation(name, hpdob_repr(value, v), bound, why);
    }
    return status;
}

HpdobStatus hpdob_check_integer(const char *name, int64_t value, HpdobBound bound, HpdobReason *why)
{
    /* (double)value rounds monotonically and the ends are integers below 2^53, exact as doubles:
     * the compare of the rounded value gives the verdict of the exact one */
    if (outside((double)value, bound)) {
        char v[HPDOB_REPR_SIZE];
        snprintf(v, sizeof v, "%" PRId64, value);
        return violation(name, v, bound, why);
    }
    return HPDOB_OK;
}

HpdobStatus hpdob_check_boolean(const char *name, int value, HpdobReason *why)
{
    if (value != 0 && value != 1) { /* Python accepts True/False and 0/1 */
        return hpdob_fail(why, HPDOB_PARAMETER_ERROR, "%s = %d must be a Boolean", name, value);
    }
    return HPDOB_OK;
}
