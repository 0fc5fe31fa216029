/* Micro-benchmark: one observer sample in C, hpdob_observer_step, for every order 0..8.
 *
 * Build and run from the repository root (the flags of the model library):
 *
 *   cc -std=c99 -Wall -Wextra -pedantic -O2 -ffp-contract=off -I fmu_src/native/model_library \
 *      benchmarks/native/observer_step.c fmu_src/native/model_library/hpdob_*.c -o observer_step -lm
 *   ./observer_step [calls per run, default 10000000] [runs, default 5]
 *
 * Each run times `calls` consecutive steps of one observer (the state of one step feeds the next,
 * as in a controller, so nothing can be hoisted out of the loop) over 1024 precomputed inputs; the
 * line per order gives the median over the runs of the wall-clock time per sample, its minimum and
 * maximum, and the median of the process CPU time per sample (less sensitive to a loaded machine,
 * which deschedules the process), all in ns:
 *
 *   order=2 ns_per_sample=38.7 min=35.6 max=38.9 cpu_ns_per_sample=37.9 calls=10000000 runs=5
 */
#define _POSIX_C_SOURCE 199309L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "hpdob.h"

#define N_INPUTS 1024
#define MAX_RUNS 101

static double now_ns(clockid_t clock)
{
    struct timespec ts;
    clock_gettime(clock, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int compare(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    long calls = argc > 1 ? atol(argv[1]) : 10000000L;
    int runs = argc > 2 ? atoi(argv[2]) : 5;
    static double q[N_INPUTS], qd[N_INPUTS], u[N_INPUTS];
    double checksum = 0.0;
    int i, order;
    if (calls < 1 || runs < 1 || runs > MAX_RUNS) {
        fprintf(stderr, "usage: %s [calls >= 1] [1 <= runs <= %d]\n", argv[0], MAX_RUNS);
        return 2;
    }
    for (i = 0; i < N_INPUTS; ++i) { /* a slow sinusoidal motion with a torque to match */
        q[i] = 0.5 * sin(1e-3 * i);
        qd[i] = 0.5e3 * 1e-3 * cos(1e-3 * i);
        u[i] = 0.2 * sin(3e-3 * i) + 0.05;
    }
    for (order = 0; order <= HPDOB_MAX_ORDER; ++order) {
        HpdobObserverParams p;
        HpdobReason why;
        double ns[MAX_RUNS], cpu_ns[MAX_RUNS];
        int run;
        if (hpdob_make_observer_params(0.125, 0.045, 1e-4, 0.15, 0.15, order, &p, &why) != HPDOB_OK) {
            fprintf(stderr, "%s\n", why.text);
            return 1;
        }
        for (run = 0; run < runs; ++run) {
            HpdobObserverState s;
            double start, cpu_start;
            long k;
            hpdob_observer_start(&p, q[0], qd[0], 0.0, &s, &why);
            cpu_start = now_ns(CLOCK_PROCESS_CPUTIME_ID);
            start = now_ns(CLOCK_MONOTONIC);
            for (k = 0; k < calls; ++k) {
                int j = (int)(k & (N_INPUTS - 1));
                if (hpdob_observer_step(&p, &s, q[j], qd[j], u[j], &s, &why) != HPDOB_OK) {
                    fprintf(stderr, "%s\n", why.text);
                    return 1;
                }
            }
            ns[run] = (now_ns(CLOCK_MONOTONIC) - start) / (double)calls;
            cpu_ns[run] = (now_ns(CLOCK_PROCESS_CPUTIME_ID) - cpu_start) / (double)calls;
            checksum += s.tau_hat;
        }
        qsort(ns, (size_t)runs, sizeof ns[0], compare);
        qsort(cpu_ns, (size_t)runs, sizeof cpu_ns[0], compare);
        printf("order=%d ns_per_sample=%.3g min=%.3g max=%.3g cpu_ns_per_sample=%.3g calls=%ld runs=%d\n", order,
               ns[runs / 2], ns[0], ns[runs - 1], cpu_ns[runs / 2], calls, runs);
    }
    fprintf(stderr, "checksum %g\n", checksum); /* keeps the results observable */
    return 0;
}
