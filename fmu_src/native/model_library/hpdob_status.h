/* Status and reason of every model function that can refuse (mirrors hpdob_fmu/core/errors.py).
 *
 * A function that refuses returns a status other than HPDOB_OK and writes a one-line message
 * naming the quantity, its value and what was expected into why->text (floats in their shortest
 * round-trip form, hpdob_repr: the same text as the Python core's); why may be NULL.  On a refusal
 * the outputs are untouched unless the function's comment says otherwise.
 */
#ifndef HPDOB_STATUS_H
#define HPDOB_STATUS_H

/* The linkage of every function and object of the model library and of the FMI instance core:
 * HPDOB_API on their definitions and function declarations, HPDOB_DATA on the declarations of
 * objects.  Compiled file by file (the library on its own, in a controller), they are external.
 * An FMU's entry file <Name>_fmu.c defines both as static before it includes every C file, so
 * that in its object only the FMI functions are external and several FMUs link into one program. */
#ifndef HPDOB_API
#define HPDOB_API
#endif
#ifndef HPDOB_DATA
#define HPDOB_DATA extern
#endif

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
