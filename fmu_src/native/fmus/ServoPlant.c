/* ServoPlant FMU: the hooks of HpdobModel over hpdob_sampled_plant.h (variables: hpdob_variables.h).
 *
 * Continuous time: any positive, contiguous communication step [t, t + h] with u and tau_in held;
 * the noise generator is part of the data, so a refused step (which the core discards) and a
 * restored FMU state leave it exactly where it was.
 *
 * Model Exchange: continuous states q_true, qd_true (hpdob_plant_derivatives, one stage of the
 * Co-Simulation RK4); time events at the sensor's samples t_start + j sensor_period, where q, qd,
 * u_applied and tau_d are sampled as a Co-Simulation step's end samples them (u and tau_in as they
 * held just before the event), and at step_time, where the step load switches on.
 */
#include "hpdob_fp_contract.h" /* first: the order of floating-point operations as written */
#include "hpdob_variables.h"

#include <math.h>
#include <stdio.h>

#include "hpdob.h"
#include "hpdob_instance.h"
#include "hpdob_timing.h"

typedef struct {
    HpdobPlantParams params;
    HpdobSensorParams sensor;
    HpdobRng rng;
    HpdobPlantSample sample;
    /* Model Exchange */
    double t_start, sensor_period;
    int64_t next_sensor;          /* j of the sensor sample due next, at t_start + j sensor_period */
    int load_on;                  /* the step load acts (switched on at the time event step_time) */
    double u_held, tau_in_held;   /* u and tau_in just before the event (fmi?EnterEventMode) */
} PlantData;

static HpdobStatus plant_setup(const double *values, void *data, HpdobReason *why) {
    PlantData *d = (PlantData *)data;
    HpdobStatus status;
    HpdobDisturbanceParams disturbance;
    disturbance.coulomb = values[HPDOB_VR_coulomb];
    disturbance.coulomb_velocity = values[HPDOB_VR_coulomb_velocity];
    disturbance.gravity = values[HPDOB_VR_gravity];
    disturbance.periodic_amplitude = values[HPDOB_VR_periodic_amplitude];
    disturbance.periodic_frequency = values[HPDOB_VR_periodic_frequency];
    disturbance.periodic_phase = values[HPDOB_VR_periodic_phase];
    disturbance.step_load = values[HPDOB_VR_step_load];
    disturbance.step_time = values[HPDOB_VR_step_time];
    status = hpdob_make_plant_params(values[HPDOB_VR_J], values[HPDOB_VR_b], &disturbance,
                                     (int64_t)values[HPDOB_VR_n_substeps], &d->params, why);
    if (status != HPDOB_OK) return status;
    return hpdob_make_sensor_params((int64_t)values[HPDOB_VR_encoder_counts], values[HPDOB_VR_velocity_noise],
                                    (int64_t)values[HPDOB_VR_seed], &d->sensor, why);
}

static void plant_outputs(double *values, const HpdobPlantSample *s) {
    values[HPDOB_VR_q] = s->q;
    values[HPDOB_VR_qd] = s->qd;
    values[HPDOB_VR_u_applied] = s->u_applied;
    values[HPDOB_VR_tau_d] = s->tau_d;
    values[HPDOB_VR_q_true] = s->q_true;
    values[HPDOB_VR_qd_true] = s->qd_true;
}

static HpdobStatus plant_initial(double *values, double t0, void *data, HpdobReason *why) {
    PlantData *d = (PlantData *)data;
    HpdobStatus status;
    hpdob_make_rng(&d->sensor, &d->rng);
    status = hpdob_plant_start(&d->params, &d->sensor, &d->rng, t0, values[HPDOB_VR_q0], values[HPDOB_VR_qd0],
                               values[HPDOB_VR_tau_in], &d->sample, why);
    if (status == HPDOB_OK) plant_outputs(values, &d->sample);
    d->t_start = t0;
    d->sensor_period = values[HPDOB_VR_sensor_period];
    d->next_sensor = 1;  /* sample 0: the start */
    d->load_on = d->params.disturbance.step_load != 0.0 && hpdob_load_on(&d->params.disturbance, t0);
    d->u_held = values[HPDOB_VR_u];
    d->tau_in_held = values[HPDOB_VR_tau_in];
    return status;
}

static HpdobStatus plant_step(double *values, int64_t k, double t, double h, void *data, HpdobReason *why) {
    PlantData *d = (PlantData *)data;
    HpdobStatus status;
    (void)k;
    status = hpdob_plant_step(&d->params, &d->sensor, &d->rng, &d->sample, t, h, values[HPDOB_VR_u],
                              values[HPDOB_VR_tau_in], &d->sample, why);
    if (status == HPDOB_OK) plant_outputs(values, &d->sample);
    d->load_on = d->params.disturbance.step_load != 0.0 && hpdob_load_on(&d->params.disturbance, t + h);
    return status;
}

/* ---- Model Exchange ------------------------------------------------------------------------------- */

static HpdobStatus plant_derivatives(const double *values, double t, const void *data, double *dx, HpdobReason *why) {
    const PlantData *d = (const PlantData *)data;
    return hpdob_plant_derivatives(&d->params, t, values[HPDOB_VR_q_true], values[HPDOB_VR_qd_true],
                                   values[HPDOB_VR_u], values[HPDOB_VR_tau_in], d->load_on, &dx[0], &dx[1], why);
}

static void plant_enter_event(const double *values, void *data) {
    PlantData *d = (PlantData *)data;
    d->u_held = values[HPDOB_VR_u];
    d->tau_in_held = values[HPDOB_VR_tau_in];
}

static double sensor_time(const PlantData *d) { return d->t_start + (double)d->next_sensor * d->sensor_period; }

static HpdobStatus plant_event(double *values, double t, void *data, HpdobReason *why) {
    PlantData *d = (PlantData *)data;
    double t_j = sensor_time(d), tolerance = HPDOB_GRID_TOLERANCE * d->sensor_period;
    HpdobPlantSample *s = &d->sample;
    HpdobStatus status;
    if (!d->load_on && d->params.disturbance.step_load != 0.0 && hpdob_load_on(&d->params.disturbance, t))
        d->load_on = 1;
    if (t > t_j + tolerance) {
        char a[HPDOB_REPR_SIZE], b[HPDOB_REPR_SIZE];
        return hpdob_fail(why, HPDOB_STEP_ERROR, "the sensor's time event at t = %s s (sample %lld, t_start + j "
                          "sensor_period, sensor_period = %s s) was skipped: enter Event Mode at every nextEventTime "
                          "the FMU reports", hpdob_repr(t_j, a), (long long)d->next_sensor,
                          hpdob_repr(d->sensor_period, b));
    }
    if (!(fabs(t - t_j) <= tolerance)) return HPDOB_OK;
    /* the sample at the end of a Co-Simulation step (hpdob_plant_step), from the integrated state */
    s->q_true = values[HPDOB_VR_q_true];
    s->qd_true = values[HPDOB_VR_qd_true];
    status = hpdob_disturbance_torque(&d->params.disturbance, t, s->q_true, s->qd_true, d->tau_in_held, &s->tau_d,
                                      why);
    if (status != HPDOB_OK) return status;
    hpdob_measure(&d->sensor, s->q_true, s->qd_true, &d->rng, &s->q, &s->qd);
    s->u_applied = d->u_held;
    plant_outputs(values, s);
    d->next_sensor += 1;
    return HPDOB_OK;
}

static int plant_next_event(const double *values, const void *data, double *t) {
    const PlantData *d = (const PlantData *)data;
    double t_j = sensor_time(d);
    (void)values;
    *t = !d->load_on && d->params.disturbance.step_load != 0.0 && d->params.disturbance.step_time < t_j
             ? d->params.disturbance.step_time : t_j;
    return 1;
}

HPDOB_API const HpdobModel hpdob_model = {
    HPDOB_MODEL_IDENTIFIER, HPDOB_TOKEN, hpdob_variables, HPDOB_N_VARIABLES, HPDOB_FIXED_STEP, HPDOB_TS_VR,
    HPDOB_CLOCKED, HPDOB_CLOCK_VR,
    sizeof(PlantData), plant_setup, plant_initial, plant_step,
    HPDOB_N_STATES, hpdob_state_vrs, hpdob_derivative_vrs,
    plant_derivatives, plant_enter_event, plant_event, plant_next_event,
};
