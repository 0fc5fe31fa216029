"""``ServoPlant`` FMU: the servo ``J q'' + b q' = u - tau_d`` with disturbance and sensor models.

Continuous time: any positive communication step, integrated inside with ``n_substeps`` RK4
sub-steps per step (:func:`hpdob_fmu.core.plant.advance`), ``u`` and ``tau_in`` held over the
step.  Outputs (:mod:`hpdob_fmu.core.sampled_plant`): measured ``q``, ``qd`` (one sensor draw per
communication point), ``u_applied`` and the true ``tau_d``.  Variables:
:data:`hpdob_fmu.core.fmu_variables.FMUS` ``["ServoPlant"]``.  The build replaces the placeholder
package ``_hpdob_bundle`` by the FMU's private package.
"""

import random

from _hpdob_bundle import plumbing
from _hpdob_bundle.core import fmu_records, plant, sampled_plant


class ServoPlant(plumbing.ContinuousSlave):
    """True servo plant; ``self.state`` is ``(PlantSample, random.Random)``."""

    def make_params(self, values):
        return fmu_records.params_from_values("ServoPlant", values)

    def initial_at(self, t0, inputs):
        params, sensor = self.params
        rng = plant.make_rng(sensor)
        sample = sampled_plant.plant_start(params, sensor, rng, t0, self.values["q0"], self.values["qd0"],
                                           inputs["tau_in"])
        return (sample, rng), self._outputs_of(sample)

    def advance(self, t, h, inputs):
        params, sensor = self.params
        sample, rng = self.state  # plant_step draws from rng; a refused step restores it (volatile_state)
        sample = sampled_plant.plant_step(params, sensor, rng, sample, t, h, inputs["u"], inputs["tau_in"])
        return (sample, rng), self._outputs_of(sample)

    def _outputs_of(self, sample):
        return {name: getattr(sample, name) for name in self._outputs}

    def volatile_state(self):
        """The noise generator, which :func:`plant_step` draws from (only when there is noise)."""
        if self.state is None or not self.params[1].velocity_noise:
            return None
        return self.state[1].getstate()

    def restore_volatile_state(self, saved):
        if saved is not None:
            self.state[1].setstate(saved)

    def export_state(self):
        sample, rng = self.state
        return {"sample": sample._asdict(), "rng": rng.getstate()}

    def import_state(self, data):
        version, internal, gauss_next = data["rng"]
        rng = random.Random()
        rng.setstate((version, tuple(internal), gauss_next))
        self.state = (sampled_plant.PlantSample(**data["sample"]), rng)
