/* Test harness of the README's embedded control loop: the board functions it calls, backed by the
 * model library's own servo (plant + sensor), and a main that prints every sample.
 *
 * Compiled with -DHPDOB_EMBEDDED_SNIPPET="path of the extracted README block" and the library.
 * Prints one line per sample k: "k u q qd" (C99 %a, exact), q and qd being what the loop read. */
#include <stdint.h>
#include <stdio.h>

#include "hpdob.h"

#define N_SAMPLES 35000 /* 3.5 s at 1e-4 s: regulation, the tracking blend from 2 s, tracking from 3 s */
#define TS 1e-4

static int wait_for_sample(void);
static double read_position(void);
static double read_velocity(void);
static void write_torque(double u);
static int report_error(const char *text);

#include HPDOB_EMBEDDED_SNIPPET

static HpdobPlantParams plant;
static HpdobSensorParams sensor;
static HpdobRng rng;
static HpdobPlantSample sample;
static int64_t k_now = -1;
static double q_read, qd_read;

static int wait_for_sample(void)
{
    return ++k_now < N_SAMPLES;
}

static double read_position(void)
{
    return q_read = sample.q;
}

static double read_velocity(void)
{
    return qd_read = sample.qd;
}

static void write_torque(double u)
{
    HpdobReason why;
    printf("%lld %a %a %a\n", (long long)k_now, u, q_read, qd_read);
    if (hpdob_plant_step(&plant, &sensor, &rng, &sample, (double)k_now * TS, TS, u, 0.0, &sample, &why) != HPDOB_OK) {
        fprintf(stderr, "plant: %s\n", why.text);
        k_now = N_SAMPLES;
    }
}

static int report_error(const char *text)
{
    fprintf(stderr, "controller: %s\n", text);
    return 1;
}

int main(void)
{
    HpdobDisturbanceParams d = HPDOB_DISTURBANCE_DEFAULTS;
    HpdobReason why;
    d.coulomb = 0.1;
    d.gravity = 0.3;
    d.periodic_amplitude = 0.2;
    d.periodic_frequency = 2.0;
    d.step_load = 0.5;
    d.step_time = 1.0;
    if (hpdob_make_plant_params(0.15, 0.05, &d, 2, &plant, &why) != HPDOB_OK ||
        hpdob_make_sensor_params(4096, 0.001, 3, &sensor, &why) != HPDOB_OK) {
        fprintf(stderr, "%s\n", why.text);
        return 1;
    }
    hpdob_make_rng(&sensor, &rng);
    if (hpdob_plant_start(&plant, &sensor, &rng, 0.0, 0.0, 0.0, 0.0, &sample, &why) != HPDOB_OK) {
        fprintf(stderr, "%s\n", why.text);
        return 1;
    }
    return motor_controller();
}
