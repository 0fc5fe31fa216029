/* ServoPlant FMU: the glue of fmu_src/ServoPlant.py over hpdob_sampled_plant.h.
 *
 * Continuous time: any positive, contiguous communication step [t, t + h] with u and tau_in held;
 * the noise generator is part of the data, so a refused step (which the core discards) and a
 * restored FMU state leave it exactly where it was.
 */
#include "hpdob_variables.h"

#include "hpdob.h"
#include "hpdob_instance.h"

typedef struct {
    HpdobPlantParams params;
    HpdobSensorParams sensor;
    HpdobRng rng;
    HpdobPlantSample sample;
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
    return status;
}

static HpdobStatus plant_step(double *values, int64_t k, double t, double h, void *data, HpdobReason *why) {
    PlantData *d = (PlantData *)data;
    HpdobStatus status;
    (void)k;
    status = hpdob_plant_step(&d->params, &d->sensor, &d->rng, &d->sample, t, h, values[HPDOB_VR_u],
                              values[HPDOB_VR_tau_in], &d->sample, why);
    if (status == HPDOB_OK) plant_outputs(values, &d->sample);
    return status;
}

const HpdobModel hpdob_model = {
    HPDOB_MODEL_IDENTIFIER, HPDOB_TOKEN, hpdob_variables, HPDOB_N_VARIABLES, HPDOB_FIXED_STEP, HPDOB_TS_VR,
    HPDOB_CLOCKED, HPDOB_CLOCK_VR,
    sizeof(PlantData), plant_setup, plant_initial, plant_step,
};
