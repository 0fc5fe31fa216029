/* The master's macro-step loop in C, for systems of FMUs that run no Python (see c_loop.py).
 *
 * The same calls, in the same order, with the same arguments as the master's Python loop for the
 * gauss-seidel and jacobi schedules: per component set the inputs from the system's output buffer,
 * doStep, get the outputs into the buffer; FMI 2.0 and FMI 3.0 through one table of function pointers per
 * component.  Times are t0 + k * h in double (or the given points and steps), as in Python; compile
 * with -ffp-contract=off so that no multiply-add is fused.  Each recorded row gets the time and the
 * recorded outputs.  The first status above Warning stops the loop and is reported to Python,
 * which raises the master's error with the FMU's messages.
 */
#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32)
#define HPDOB_LOOP_EXPORT __declspec(dllexport)
#else
#define HPDOB_LOOP_EXPORT __attribute__((visibility("default")))
#endif

typedef void (*AnyFunction)(void); /* a function pointer of any type, cast back before the call */
typedef int (*Set2)(void *, const unsigned int *, size_t, const double *);
typedef int (*Get2)(void *, const unsigned int *, size_t, double *);
typedef int (*Step2)(void *, double, double, int);
typedef int (*Set3)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*Get3)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*Step3)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);

typedef struct {
    int version;                 /* 2 or 3 */
    void *instance;
    AnyFunction set, step, get;  /* fmi2SetReal/fmi3SetFloat64, fmi?DoStep, fmi2GetReal/fmi3GetFloat64 */
    const unsigned int *in_vrs;
    size_t n_in;
    double *in_values;
    const int64_t *sources;      /* index in the output buffer of each input */
    const unsigned int *out_vrs;
    size_t n_out;
    int64_t output_offset;       /* index of the first output in the buffer */
} HpdobLoopComponent;

typedef struct {
    int component, function, status; /* function: 0 set, 1 doStep, 2 get */
    int64_t k;
    double t;
} HpdobLoopFailure;

static int set_inputs(const HpdobLoopComponent *c, const double *buffer)
{
    size_t i;
    if (!c->n_in) return 0;
    for (i = 0; i < c->n_in; i++) c->in_values[i] = buffer[c->sources[i]];
    return c->version == 2 ? ((Set2)c->set)(c->instance, c->in_vrs, c->n_in, c->in_values)
                           : ((Set3)c->set)(c->instance, c->in_vrs, c->n_in, c->in_values, c->n_in);
}

static int do_step(const HpdobLoopComponent *c, double t, double h)
{
    _Bool event = 0, terminate = 0, early = 0;
    double last = 0.0;
    return c->version == 2 ? ((Step2)c->step)(c->instance, t, h, 1)
                           : ((Step3)c->step)(c->instance, t, h, 1, &event, &terminate, &early, &last);
}

static int get_outputs(const HpdobLoopComponent *c, double *buffer)
{
    if (!c->n_out) return 0;
    return c->version == 2 ? ((Get2)c->get)(c->instance, c->out_vrs, c->n_out, buffer + c->output_offset)
                           : ((Get3)c->get)(c->instance, c->out_vrs, c->n_out, buffer + c->output_offset, c->n_out);
}

static int failed(HpdobLoopFailure *f, int component, int function, int status, int64_t k, double t)
{
    f->component = component;
    f->function = function;
    f->status = status;
    f->k = k;
    f->t = t;
    return 1;
}

/* Macro steps k0 .. k1 - 1; returns 0, or 1 with *failure filled.  points/steps: NULL for
 * t0 + k h and h.  A row is recorded after step k when (k + 1) % decimation == 0, at
 * rows[*rows_done] (n_record values from buffer[record[j]]) and times[*rows_done]. */
HPDOB_LOOP_EXPORT int hpdob_loop_run(const HpdobLoopComponent *components, int n, int jacobi, int64_t k0, int64_t k1,
                                         double t0, double h, const double *points, const double *steps,
                                         double *buffer, const int64_t *record, int64_t n_record, int64_t decimation,
                                         double *rows, double *times, int64_t *rows_done, HpdobLoopFailure *failure)
{
    int64_t k, j;
    int i, status;
    for (k = k0; k < k1; k++) {
        double t = points ? points[k] : t0 + (double)k * h, step = steps ? steps[k] : h;
        double t_end = t + step;
        if (jacobi) {
            for (i = 0; i < n; i++)
                if ((status = set_inputs(&components[i], buffer)) > 1) return failed(failure, i, 0, status, k, t);
            for (i = 0; i < n; i++)
                if ((status = do_step(&components[i], t, step)) > 1) return failed(failure, i, 1, status, k, t);
            for (i = 0; i < n; i++)
                if ((status = get_outputs(&components[i], buffer)) > 1) return failed(failure, i, 2, status, k, t_end);
        } else {
            for (i = 0; i < n; i++) {
                if ((status = set_inputs(&components[i], buffer)) > 1) return failed(failure, i, 0, status, k, t);
                if ((status = do_step(&components[i], t, step)) > 1) return failed(failure, i, 1, status, k, t);
                if ((status = get_outputs(&components[i], buffer)) > 1) return failed(failure, i, 2, status, k, t_end);
            }
        }
        if ((k + 1) % decimation == 0) {
            double *row = rows + *rows_done * n_record;
            times[*rows_done] = points ? points[k + 1] : t0 + (double)(k + 1) * h;
            for (j = 0; j < n_record; j++) row[j] = buffer[record[j]];
            (*rows_done)++;
        }
    }
    return 0;
}
