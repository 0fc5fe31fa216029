/* Test entry points of the native model library: the struct sizes the C compiler sees (so that the
 * ctypes mirrors of tests/native/model_library/model_lib.py are checked against the headers), and the
 * monolithic closed loop of hpdob_fmu/loop/monolithic.py composed of the library's functions. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "hpdob.h"

size_t hpdob_test_sizeof(const char *name);

#define SIZE_OF(type) if (strcmp(name, #type) == 0) return sizeof(type)

size_t hpdob_test_sizeof(const char *name)
{
    SIZE_OF(HpdobReason);
    SIZE_OF(HpdobDiscreteServo);
    SIZE_OF(HpdobLoopCoefficients);
    SIZE_OF(HpdobObserverParams);
    SIZE_OF(HpdobObserverState);
    SIZE_OF(HpdobRng);
    SIZE_OF(HpdobDisturbanceParams);
    SIZE_OF(HpdobPlantParams);
    SIZE_OF(HpdobSensorParams);
    SIZE_OF(HpdobReferenceParams);
    SIZE_OF(HpdobControllerParams);
    SIZE_OF(HpdobPlantSample);
    return 0;
}

/* hpdob_fmu.reference.simulate in C: the monolithic closed loop (plant + observer + PD) with the
 * Gauss-Seidel (gauss_seidel = 1) or Jacobi schedule.  rows holds (n_steps + 1) rows of the 13
 * fields of reference.FIELDS; obs = NULL is the PD-only loop.  Returns the first refusal. */
int hpdob_test_closed_loop(const HpdobPlantParams *plant, const HpdobSensorParams *sensor,
                           const HpdobControllerParams *c, const HpdobObserverParams *obs, double q0, double qd0,
                           double tau_in, double tau_hat_start, int64_t n_steps, int gauss_seidel, double *rows,
                           HpdobReason *why);

#define N_FIELDS 13

static void record(double *row, double t, const HpdobPlantSample *y, const double estimate[3],
                   const double command[3])
{
    double values[N_FIELDS];
    values[0] = t;
    values[1] = y->q;
    values[2] = y->qd;
    values[3] = y->u_applied;
    values[4] = y->tau_d;
    memcpy(values + 5, estimate, 3 * sizeof(double));
    memcpy(values + 8, command, 3 * sizeof(double));
    values[11] = y->q_true;
    values[12] = y->qd_true;
    memcpy(row, values, sizeof values);
}

int hpdob_test_closed_loop(const HpdobPlantParams *plant, const HpdobSensorParams *sensor,
                           const HpdobControllerParams *c, const HpdobObserverParams *obs, double q0, double qd0,
                           double tau_in, double tau_hat_start, int64_t n_steps, int gauss_seidel, double *rows,
                           HpdobReason *why)
{
    double Ts = c->Ts, estimate[3], command[3], qdd_ref0;
    HpdobRng rng;
    HpdobPlantSample y;
    HpdobObserverState s;
    HpdobStatus status;
    int64_t k;
    hpdob_make_rng(sensor, &rng);
    if ((status = hpdob_plant_start(plant, sensor, &rng, 0.0, q0, qd0, tau_in, &y, why)) != HPDOB_OK) {
        return status;
    }
    estimate[0] = tau_hat_start;
    estimate[1] = obs != NULL && obs->order ? tau_hat_start : 0.0;
    estimate[2] = 0.0;
    command[0] = 0.0; /* controller outputs before its first step */
    if ((status = hpdob_reference(&c->reference, 0.0, &command[1], &command[2], &qdd_ref0, why)) != HPDOB_OK) {
        return status;
    }
    record(rows, 0.0, &y, estimate, command);
    for (k = 0; k < n_steps; ++k) {
        double t = (double)k * Ts, new_estimate[3], new_command[3], u_held;
        if (obs != NULL) { /* the observer reads the plant's outputs at t_k (both schedules) */
            status = k == 0 ? hpdob_observer_start(obs, y.q, y.qd, tau_hat_start, &s, why)
                            : hpdob_observer_step(obs, &s, y.q, y.qd, y.u_applied, &s, why);
            if (status != HPDOB_OK) {
                return status;
            }
            new_estimate[0] = s.tau_hat;
            new_estimate[1] = s.tau_hat_p;
            new_estimate[2] = s.delta_hat;
        } else {
            memcpy(new_estimate, estimate, sizeof estimate);
        }
        status = hpdob_control(c, k, y.q, y.qd, (gauss_seidel ? new_estimate : estimate)[0], &new_command[0],
                               &new_command[1], &new_command[2], why);
        if (status != HPDOB_OK) {
            return status;
        }
        u_held = (gauss_seidel ? new_command : command)[0];
        if ((status = hpdob_plant_step(plant, sensor, &rng, &y, t, Ts, u_held, tau_in, &y, why)) != HPDOB_OK) {
            return status;
        }
        memcpy(estimate, new_estimate, sizeof estimate);
        memcpy(command, new_command, sizeof command);
        record(rows + (k + 1) * N_FIELDS, (double)(k + 1) * Ts, &y, estimate, command);
    }
    return HPDOB_OK;
}
