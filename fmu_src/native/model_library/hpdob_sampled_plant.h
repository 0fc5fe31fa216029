/* The ServoPlant at communication points: its outputs and one step of it
 * (mirrors hpdob_fmu/core/sampled_plant.py). */
#ifndef HPDOB_SAMPLED_PLANT_H
#define HPDOB_SAMPLED_PLANT_H

#include "hpdob_plant.h"
#include "hpdob_random.h"
#include "hpdob_status.h"

typedef struct {
    double q_true, qd_true;
    double q, qd; /* measured */
    double u_applied, tau_d;
} HpdobPlantSample;

/* plant_start(p, sensor, rng, t0, q0, qd0, tau_in): outputs at the start time (one draw). */
HpdobStatus hpdob_plant_start(const HpdobPlantParams *p, const HpdobSensorParams *sensor, HpdobRng *rng,
                              double t0, double q0, double qd0, double tau_in, HpdobPlantSample *out,
                              HpdobReason *why);

/* plant_step(p, sensor, rng, s, t, h, u, tau_in): one step from t to t + h.  A refused step
 * (from hpdob_advance) leaves *out and *rng untouched; out may be the same object as s. */
HpdobStatus hpdob_plant_step(const HpdobPlantParams *p, const HpdobSensorParams *sensor, HpdobRng *rng,
                             const HpdobPlantSample *s, double t, double h, double u, double tau_in,
                             HpdobPlantSample *out, HpdobReason *why);

#endif
