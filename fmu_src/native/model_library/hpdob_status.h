/* Status and reason of every model function that can refuse (mirrors hpdob_fmu/core/errors.py).
 *
 * A function that refuses returns a status other than HPDOB_OK and writes the Python core's message
 * (same wording, floats formatted as Python's repr) into why->text; why may be NULL.  On a refusal
 * the outputs are untouched unless the function's comment says otherwise.
 */
#ifndef HPDOB_STATUS_H
#define HPDOB_STATUS_H

typedef enum {
    HPDOB_OK = 0,
    HPDOB_PARAMETER_ERROR = 1, /* ParameterError: a parameter out of its bounds or not finite */
    HPDOB_NONFINITE_ERROR = 2, /* NonFiniteError (and ArithmeticError): NaN/inf input or result */
    HPDOB_STEP_ERROR = 3       /* StepError: a step the model cannot take (negative or NaN length) */
} HpdobStatus;

#define HPDOB_REASON_SIZE 512 /* the longest message (a non-finite plant state) needs 327 */

typedef struct {
    char text[HPDOB_REASON_SIZE];
} HpdobReason;

#endif
