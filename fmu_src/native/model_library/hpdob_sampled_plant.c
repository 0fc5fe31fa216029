/* The ServoPlant at communication points (mirrors hpdob_fmu/core/sampled_plant.py).
 *
 * Outputs at a communication point t: measured q, qd (one draw of the sensor model per point),
 * u_applied (the torque held over the step that ended at t, 0 before the first step) and tau_d, the
 * true disturbance at t with the tau_in held over that step. */
#include "hpdob_sampled_plant.h"

HpdobStatus hpdob_plant_start(const HpdobPlantParams *p, const HpdobSensorParams *sensor, HpdobRng *rng,
                              double t0, double q0, double qd0, double tau_in, HpdobPlantSample *out,
                              HpdobReason *why)
{
    HpdobPlantSample sample;
    HpdobStatus status;
    hpdob_measure(sensor, q0, qd0, rng, &sample.q, &sample.qd);
    status = hpdob_disturbance_torque(&p->disturbance, t0, q0, qd0, tau_in, &sample.tau_d, why);
    if (status != HPDOB_OK) {
        return status;
    }
    sample.q_true = q0;
    sample.qd_true = qd0;
    sample.u_applied = 0.0;
    *out = sample;
    return HPDOB_OK;
}

HpdobStatus hpdob_plant_step(const HpdobPlantParams *p, const HpdobSensorParams *sensor, HpdobRng *rng,
                             const HpdobPlantSample *s, double t, double h, double u, double tau_in,
                             HpdobPlantSample *out, HpdobReason *why)
{
    HpdobPlantSample sample;
    HpdobStatus status = hpdob_advance(p, t, h, s->q_true, s->qd_true, u, tau_in, &sample.q_true, &sample.qd_true, why);
    if (status != HPDOB_OK) {
        return status; /* before anything is drawn from rng */
    }
    status = hpdob_disturbance_torque(&p->disturbance, t + h, sample.q_true, sample.qd_true, tau_in, &sample.tau_d,
                                      why);
    if (status != HPDOB_OK) {
        return status;
    }
    hpdob_measure(sensor, sample.q_true, sample.qd_true, rng, &sample.q, &sample.qd);
    sample.u_applied = u;
    *out = sample;
    return HPDOB_OK;
}
