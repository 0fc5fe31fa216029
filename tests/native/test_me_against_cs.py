"""The native FMUs' Model Exchange interface against their Co-Simulation interface, driven through fmpy alone.

- Each observer and the controller: seeded random inputs for 1 000 samples; the Model Exchange FMU
  takes sample ``k`` at its time event ``t_k`` (Event Mode, inputs set, the event update, outputs
  read) and the Co-Simulation FMU steps from ``t_k``: the outputs are the same bits, FMI 2.0 and 3.0.
- ``fmpy.simulate_fmu`` runs every Model Exchange FMU with its time events; the observers' and the
  controller's outputs after the event at ``t_k`` equal the Co-Simulation outputs after the step from
  ``t_k``.
- The plant integrated by FMPy's CVode (relative tolerance 1e-10) against the Co-Simulation plant with
  fine RK4 sub-steps, over 2 s with every disturbance term on (Coulomb, gravity, periodic, the step load
  inside an output interval): within :data:`PLANT_CVODE_BOUNDS` (measured: 2.3e-8 rad, 5.2e-8 rad/s,
  7.5e-7 N.m).
"""

from __future__ import annotations

import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from native_helpers import DRIVERS, FMI_OK, ME_DRIVERS, VERSIONS  # noqa: E402

from hpdob_fmu.loop import configurations as cfg  # noqa: E402
from hpdob_fmu.verification.matrix import REPLAY_PARAMETERS  # noqa: E402

TS = cfg.TS
EVENTS = 1_000
CONTROLLER = dict(cfg.BY_KEY["dob_g0.15"].parameters()["controller"], q_set=0.2, t_track=0.02, blend_time=0.03,
                  track_amplitude=0.4, track_frequency=5.0)  # the reference moves within the 0.1 s compared
SAMPLED = {name: dict(cfg.NOMINAL, **REPLAY_PARAMETERS[name]) for name in REPLAY_PARAMETERS}
SAMPLED["PDController"] = CONTROLLER
INPUTS = {"PDController": ("q", "qd", "tau_hat")}
INPUT_SCALES = {"q": 0.1, "qd": 1.0, "u": 0.5, "tau_hat": 0.5}
PLANT = dict(J=0.125, b=0.045, coulomb=0.5, coulomb_velocity=0.01, gravity=1.0, periodic_amplitude=0.3,
             periodic_frequency=2.0, periodic_phase=0.4, step_load=0.5, step_time=0.7123, q0=0.1, qd0=-0.5,
             u=0.3, tau_in=0.05)
PLANT_OUTPUT_INTERVAL = 1e-3
PLANT_CVODE_BOUNDS = {"q_true": 1e-7, "q": 1e-7, "qd_true": 2.5e-7, "qd": 2.5e-7, "tau_d": 4e-6}
"""``max |ME (CVode, rtol 1e-10) - CS (RK4, 64 sub-steps per 1 ms)|`` over 2 s [rad, rad/s, N.m]: the
measured 2.3e-8 rad, 5.2e-8 rad/s and 7.5e-7 N.m with a margin of about 4 (the CS plant with 16 sub-steps
differs from 64 by 1e-15: the difference is CVode's)."""

def inputs_of(name: str) -> tuple:
    return INPUTS.get(name, ("q", "qd", "u"))


def random_inputs(name: str, n: int, seed: int) -> dict:
    """Seeded random inputs of FMU ``name`` for ``n`` samples."""
    rng = np.random.default_rng(seed)
    return {i: rng.normal(0.0, INPUT_SCALES[i], n) for i in inputs_of(name)}


@pytest.fixture
def driven(native_unpacked):
    """``driven(version, name, interface, parameters)``: an initialised instance of the tests' drivers
    (native_helpers), freed afterwards."""
    made = []

    def factory(version: int, name: str, interface: str, parameters: dict):
        drivers = ME_DRIVERS if interface == "me" else DRIVERS
        made.append(drivers[version](name, native_unpacked[version], f"{interface}-{name}"))
        assert made[-1].initialize(**parameters) == FMI_OK, made[-1].messages()
        return made[-1]

    yield factory
    for instance in made:
        instance.free()


@pytest.mark.parametrize("version", VERSIONS, ids=lambda v: f"fmi{v}")
@pytest.mark.parametrize("name", list(SAMPLED))
def test_the_sampled_fmus_give_the_co_simulation_bits_at_each_time_event(driven, name, version):
    inputs = random_inputs(name, EVENTS, seed=sum(map(ord, name)))
    cs = driven(version, name, "cs", SAMPLED[name])
    me = driven(version, name, "me", SAMPLED[name])
    assert me.description.numberOfContinuousStates == 0
    got, expected, next_times = [], [], []
    for k in range(EVENTS):
        t = k * TS
        values = {i: float(inputs[i][k]) for i in inputs}
        assert cs.step(t, TS, **values) == FMI_OK, cs.messages()
        expected.append(cs.outputs())
        if k:
            status, next_time = me.event(t, **values)
        else:  # after initialisation the FMU is in Event Mode at t_0 already
            me.set(**values)
            status, next_time = me.update()
            status = status or me.call("enterContinuousTimeMode")
        assert status == FMI_OK, me.messages()
        next_times.append(np.nan if next_time is None else next_time)
        got.append(me.outputs())
    got, expected = np.array(got), np.array(expected)
    assert got.shape == (EVENTS, len(me.outputs())) and np.all(np.isfinite(expected))
    assert np.ptp(expected[:, 0]) > 0  # the outputs move: the comparison is not of constants
    np.testing.assert_array_equal(got, expected)  # every output of every event, bit for bit
    np.testing.assert_allclose(next_times, (np.arange(EVENTS) + 1) * TS, rtol=1e-12, atol=0)


def _signal(name: str, n: int, seed: int) -> np.ndarray:
    """Inputs of FMU ``name`` at ``k Ts``, ``k = 0 .. n``, as fmpy's input array."""
    values = random_inputs(name, n + 1, seed)
    signal = np.zeros(n + 1, dtype=[("time", float)] + [(i, float) for i in values])
    signal["time"] = np.arange(n + 1) * TS
    for i, column in values.items():
        signal[i] = column
    return signal


@pytest.mark.parametrize("version", VERSIONS, ids=lambda v: f"fmi{v}")
@pytest.mark.parametrize("name", list(SAMPLED))
def test_fmpy_simulates_each_sampled_fmu_with_time_events_and_the_outputs_are_the_co_simulation_ones(
        native_dirs, name, version):
    fmu = str(native_dirs[version] / f"{name}.fmu")
    n = 300
    signal = _signal(name, n, seed=7)
    outputs = [v.name for v in fmpy.read_model_description(fmu).modelVariables if v.causality == "output"]
    common = dict(stop_time=n * TS, output_interval=TS, input=signal, output=outputs, start_values=SAMPLED[name])
    me = fmpy.simulate_fmu(fmu, fmi_type="ModelExchange", **common)
    cs = fmpy.simulate_fmu(fmu, fmi_type="CoSimulation", step_size=TS, **common)
    after = me[np.r_[me["time"][1:] != me["time"][:-1], True]]  # the row after each time's event
    assert len(after) == n + 1 and len(me) == 2 * n + 1  # a row before and one after each event k >= 1
    np.testing.assert_array_equal(after["time"], cs["time"])
    for output in outputs:  # after the event at t_k = after the doStep from t_k, read at t_(k+1)
        np.testing.assert_array_equal(after[output][:-1], cs[output][1:], err_msg=output)


@pytest.mark.parametrize("version", VERSIONS, ids=lambda v: f"fmi{v}")
def test_fmpy_simulates_the_plant_with_its_time_events(native_dirs, version):
    fmu = str(native_dirs[version] / "ServoPlant.fmu")
    result = fmpy.simulate_fmu(fmu, fmi_type="ModelExchange", stop_time=0.1, output_interval=1e-3, record_events=True,
                               start_values=dict(PLANT, step_time=0.0505, sensor_period=1e-3, encoder_counts=4096))
    assert np.all(np.isfinite(result["q_true"]))
    times = result["time"]
    assert np.sum(np.isclose(times, 0.0505, rtol=0, atol=1e-12)) == 2  # the step load's event, between two samples
    grid = np.isclose(times / 1e-3, np.round(times / 1e-3), rtol=0, atol=1e-9)
    resolution = 2 * np.pi / 4096
    np.testing.assert_allclose(result["q"][grid] / resolution, np.round(result["q"][grid] / resolution), atol=1e-6)


@pytest.mark.parametrize("version", VERSIONS, ids=lambda v: f"fmi{v}")
def test_the_plant_integrated_by_cvode_is_the_co_simulation_plant_within_the_stated_bounds(native_dirs, version):
    fmu = str(native_dirs[version] / "ServoPlant.fmu")
    outputs = list(PLANT_CVODE_BOUNDS)
    common = dict(stop_time=2.0, output_interval=PLANT_OUTPUT_INTERVAL, output=outputs)
    me = fmpy.simulate_fmu(fmu, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10, record_events=False,
                           start_values=dict(PLANT, sensor_period=PLANT_OUTPUT_INTERVAL), **common)
    cs = fmpy.simulate_fmu(fmu, fmi_type="CoSimulation", step_size=PLANT_OUTPUT_INTERVAL,
                           start_values=dict(PLANT, n_substeps=64), **common)
    np.testing.assert_allclose(me["time"], cs["time"], rtol=1e-12, atol=0)
    assert len(cs) == 2_001
    assert np.max(np.abs(np.diff(cs["tau_d"]))) > 0.3  # the step load (0.5 N.m, less the Coulomb term it flips) is in the run
    for output, bound in PLANT_CVODE_BOUNDS.items():
        difference = float(np.max(np.abs(me[output] - cs[output])))
        assert difference <= bound, f"{output}: {difference:.3e} > {bound:.1e}"
