/* PDController FMU: the hooks of HpdobModel over hpdob_controller.h (variables: hpdob_variables.h).
 *
 * Before the first doStep u = 0 (no sample taken yet) and the reference of sample 0; the doStep
 * at t_k computes u(k), q_ref(k), qd_ref(k) from the inputs set at t_k (hpdob_control).
 */
#include "hpdob_fp_contract.h" /* first: the order of floating-point operations as written */
#include "hpdob_variables.h"

#include "hpdob.h"
#include "hpdob_instance.h"

typedef struct {
    HpdobControllerParams params;
} ControllerData;

static HpdobStatus controller_setup(const double *values, void *data, HpdobReason *why) {
    ControllerData *d = (ControllerData *)data;
    HpdobReferenceParams reference;
    reference.q_set = values[HPDOB_VR_q_set];
    reference.t_track = values[HPDOB_VR_t_track];
    reference.track_amplitude = values[HPDOB_VR_track_amplitude];
    reference.track_frequency = values[HPDOB_VR_track_frequency];
    reference.blend_time = values[HPDOB_VR_blend_time];
    return hpdob_make_controller_params(values[HPDOB_VR_Kp], values[HPDOB_VR_Kd], values[HPDOB_VR_Jn],
                                        values[HPDOB_VR_bn], values[HPDOB_VR_Ts], values[HPDOB_VR_use_dob] != 0.0,
                                        &reference, &d->params, why);
}

static HpdobStatus controller_initial(double *values, double t0, void *data, HpdobReason *why) {
    const ControllerData *d = (const ControllerData *)data;
    double qdd_ref;
    (void)t0;
    values[HPDOB_VR_u] = 0.0;
    return hpdob_reference(&d->params.reference, 0.0, &values[HPDOB_VR_q_ref], &values[HPDOB_VR_qd_ref], &qdd_ref,
                           why);
}

static HpdobStatus controller_step(double *values, int64_t k, double t, double h, void *data, HpdobReason *why) {
    const ControllerData *d = (const ControllerData *)data;
    (void)t;
    (void)h;
    return hpdob_control(&d->params, k, values[HPDOB_VR_q], values[HPDOB_VR_qd], values[HPDOB_VR_tau_hat],
                         &values[HPDOB_VR_u], &values[HPDOB_VR_q_ref], &values[HPDOB_VR_qd_ref], why);
}

HPDOB_API const HpdobModel hpdob_model = {
    HPDOB_MODEL_IDENTIFIER, HPDOB_TOKEN, hpdob_variables, HPDOB_N_VARIABLES, HPDOB_FIXED_STEP, HPDOB_TS_VR,
    HPDOB_CLOCKED, HPDOB_CLOCK_VR,
    sizeof(ControllerData), controller_setup, controller_initial, controller_step,
    HPDOB_N_STATES, hpdob_state_vrs, hpdob_derivative_vrs, /* no continuous states: the core's sampled events */
    NULL, NULL, NULL, NULL,
};
