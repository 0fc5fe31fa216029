"""``PDController`` FMU: PD position control with disturbance feedback, docs/design.md section 3.

A fixed-step discrete FMU: the doStep at ``t_k`` computes, from the inputs set at ``t_k``,
``u(k) = Jn (qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)) + bn qd + use_dob * tau_hat(k)`` and the
reference ``q_ref``, ``qd_ref`` of sample ``k`` (regulation, then smooth tracking), all by
:func:`hpdob_fmu.core.controller.control`; before the first doStep ``u = 0``.  Variables:
:data:`hpdob_fmu.core.fmu_variables.FMUS` ``["PDController"]``.  The build replaces the
placeholder package ``_hpdob_bundle`` by the FMU's private package.
"""

from _hpdob_bundle import plumbing
from _hpdob_bundle.core import controller, fmu_records


class PDController(plumbing.FixedStepSlave):
    """PD + DOb compensation; stateless apart from the sample counter."""

    def make_params(self, values):
        return fmu_records.params_from_values("PDController", values)

    def initial(self, inputs):
        """Before the first doStep: no command yet (``u = 0``) and the reference at sample 0."""
        self.next_sample = 0
        q_ref, qd_ref, _ = controller.reference(self.params.reference, 0.0)
        return None, {"u": 0.0, "q_ref": q_ref, "qd_ref": qd_ref}

    def sample(self, k, state, inputs):
        u, q_ref, qd_ref = controller.control(self.params, k, inputs["q"], inputs["qd"], inputs["tau_hat"])
        return None, {"u": u, "q_ref": q_ref, "qd_ref": qd_ref}

    def export_state(self):
        return None

    def import_state(self, data):
        self.state = None
