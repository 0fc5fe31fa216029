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

/* Initialiser with the default disturbance parameters (every term off; HPDOB_DEFAULT_* of hpdob_bounds.h). */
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
HPDOB_API HpdobStatus hpdob_check_disturbance_params(const HpdobDisturbanceParams *d, HpdobDisturbanceParams *out,
                                           HpdobReason *why);

/* make_plant_params(J, b, disturbance, n_substeps). */
HPDOB_API HpdobStatus hpdob_make_plant_params(double J, double b, const HpdobDisturbanceParams *disturbance,
                                    int64_t n_substeps, HpdobPlantParams *out, HpdobReason *why);

/* make_sensor_params(encoder_counts, velocity_noise, seed). */
HPDOB_API HpdobStatus hpdob_make_sensor_params(int64_t encoder_counts, double velocity_noise, int64_t seed,
                                     HpdobSensorParams *out, HpdobReason *why);

/* make_rng(s): random.Random(s->seed). */
HPDOB_API void hpdob_make_rng(const HpdobSensorParams *s, HpdobRng *out);

/* disturbance_torque(d, t, q, qd, tau_in).  An infinite sine argument (q = +-inf) has no sine: it is
 * refused with HPDOB_NONFINITE_ERROR, "math domain error". */
HPDOB_API HpdobStatus hpdob_disturbance_torque(const HpdobDisturbanceParams *d, double t, double q, double qd,
                                     double tau_in, double *out, HpdobReason *why);

/* advance(p, t0, h, q, qd, u, tau_in): RK4 over [t0, t0 + h], split at step_time.  h < 0 or NaN:
 * HPDOB_STEP_ERROR; a non-finite new state: HPDOB_NONFINITE_ERROR.  Outputs untouched on error. */
HPDOB_API HpdobStatus hpdob_advance(const HpdobPlantParams *p, double t0, double h, double q, double qd, double u,
                          double tau_in, double *q_out, double *qd_out, HpdobReason *why);

/* Whether the step load acts at t: t >= step_time within HPDOB_STEP_TIME_TOLERANCE max(1, |step_time|). */
HPDOB_API int hpdob_load_on(const HpdobDisturbanceParams *d, double t);

/* The plant's state derivatives at (t, q, qd) with u and tau_in, the step load on if `load`: one
 * stage of hpdob_advance's RK4, written as it is there, so an integrator that forms the same stages
 * from these derivatives reproduces hpdob_advance bit for bit.  An infinite sine argument:
 * HPDOB_NONFINITE_ERROR, "math domain error"; a non-finite derivative: HPDOB_NONFINITE_ERROR. */
HPDOB_API HpdobStatus hpdob_plant_derivatives(const HpdobPlantParams *p, double t, double q, double qd, double u,
                                              double tau_in, int load, double *dq, double *dqd, HpdobReason *why);

/* measure(s, q, qd, rng): encoder quantisation (to the nearest count, ties to even) and Gaussian
 * velocity noise (one hpdob_rng_gauss draw, none when velocity_noise == 0). */
HPDOB_API void hpdob_measure(const HpdobSensorParams *s, double q, double qd, HpdobRng *rng, double *q_m, double *qd_m);

/* nominal_disturbance: tau_dn = (Jn/J)(tau_d + b qd - u) + u - bn qd, eq. (2) corrected. */
HPDOB_API double hpdob_nominal_disturbance(double J, double b, double Jn, double bn, double qd, double u, double tau_d);

#endif
