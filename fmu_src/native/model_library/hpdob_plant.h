/* Servo plant of the paper's simulations: dynamics, disturbance model and sensor
 * (mirrors hpdob_fmu/core/plant.py). */
#ifndef HPDOB_PLANT_H
#define HPDOB_PLANT_H

#include <stdint.h>

#include "hpdob_bounds.h"
#include "hpdob_random.h"
#include "hpdob_status.h"

#define HPDOB_STEP_TIME_TOLERANCE 1e-9                       /* STEP_TIME_TOLERANCE */
#define HPDOB_DEFAULT_N_SUBSTEPS HPDOB_DEFAULT_n_substeps /* DEFAULT_N_SUBSTEPS (2), at most HPDOB_N_SUBSTEPS_MAX */

/* tau_d = coulomb tanh(qd / coulomb_velocity) + gravity sin(q)
 *       + periodic_amplitude sin(2 pi periodic_frequency t + periodic_phase)
 *       + step_load [t >= step_time] + tau_in */
typedef struct {
    double coulomb, coulomb_velocity, gravity, periodic_amplitude, periodic_frequency, periodic_phase,
        step_load, step_time;
} HpdobDisturbanceParams;

/* Initialiser with the Python defaults of DisturbanceParams() (every term off; hpdob_bounds.h). */
#define HPDOB_DISTURBANCE_DEFAULTS                                                                          \
    { HPDOB_DEFAULT_coulomb, HPDOB_DEFAULT_coulomb_velocity, HPDOB_DEFAULT_gravity,                         \
      HPDOB_DEFAULT_periodic_amplitude, HPDOB_DEFAULT_periodic_frequency, HPDOB_DEFAULT_periodic_phase,     \
      HPDOB_DEFAULT_step_load, HPDOB_DEFAULT_step_time }

typedef struct {
    double J, b;
    HpdobDisturbanceParams disturbance;
    int64_t n_substeps;
} HpdobPlantParams;

typedef struct {
    int64_t encoder_counts; /* 0: no quantisation */
    double velocity_noise;  /* 0: no noise, nothing drawn */
    int64_t seed;
} HpdobSensorParams;

/* check_disturbance_params(d): the checked copy in *out. */
HpdobStatus hpdob_check_disturbance_params(const HpdobDisturbanceParams *d, HpdobDisturbanceParams *out,
                                           HpdobReason *why);

/* make_plant_params(J, b, disturbance, n_substeps). */
HpdobStatus hpdob_make_plant_params(double J, double b, const HpdobDisturbanceParams *disturbance,
                                    int64_t n_substeps, HpdobPlantParams *out, HpdobReason *why);

/* make_sensor_params(encoder_counts, velocity_noise, seed). */
HpdobStatus hpdob_make_sensor_params(int64_t encoder_counts, double velocity_noise, int64_t seed,
                                     HpdobSensorParams *out, HpdobReason *why);

/* make_rng(s): random.Random(s->seed). */
void hpdob_make_rng(const HpdobSensorParams *s, HpdobRng *out);

/* disturbance_torque(d, t, q, qd, tau_in).  An infinite sine argument (q = +-inf) is refused as
 * Python's math.sin refuses it: HPDOB_NONFINITE_ERROR, "math domain error". */
HpdobStatus hpdob_disturbance_torque(const HpdobDisturbanceParams *d, double t, double q, double qd,
                                     double tau_in, double *out, HpdobReason *why);

/* advance(p, t0, h, q, qd, u, tau_in): RK4 over [t0, t0 + h], split at step_time.  h < 0 or NaN:
 * HPDOB_STEP_ERROR; a non-finite new state: HPDOB_NONFINITE_ERROR.  Outputs untouched on error. */
HpdobStatus hpdob_advance(const HpdobPlantParams *p, double t0, double h, double q, double qd, double u,
                          double tau_in, double *q_out, double *qd_out, HpdobReason *why);

/* measure(s, q, qd, rng): encoder quantisation (round half even, as Python's round(x, 0)) and
 * Gaussian velocity noise (one gauss() draw, none when velocity_noise == 0). */
void hpdob_measure(const HpdobSensorParams *s, double q, double qd, HpdobRng *rng, double *q_m, double *qd_m);

/* nominal_disturbance: tau_dn = (Jn/J)(tau_d + b qd - u) + u - bn qd, eq. (2) corrected. */
double hpdob_nominal_disturbance(double J, double b, double Jn, double bn, double qd, double u, double tau_d);

#endif
