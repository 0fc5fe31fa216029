"""The C host's Model Exchange mode (``fmi_host --interface me``, no Python in the process) on every
native FMU, FMI 2.0 and 3.0, against the same host's Co-Simulation run of the same FMU.

- The observers and the controller are sampled: time events at t_k = k Ts, the sample taken in the
  event at t_k from the inputs of t_k.  The ME output row at t_k (after the event) equals, bit for
  bit, the CS row at t_(k+1) (after the doStep from t_k): the one-sample shift of a CS step.
- The plant, integrated by the host's fixed-step RK4 with the FMU's ``n_substeps`` (the arithmetic
  of the CS plant's integrator), with every disturbance term on (Coulomb friction, gravity, the
  periodic load, the step load switching on inside a step: a time event that splits that step),
  encoder quantisation and velocity noise, and the sensor sampled at every output point
  (``sensor_period`` = the step): equal to the CS run bit for bit, every row; with the sensor
  sampled four times per output step (events inside each step) equal to the CS run at a quarter of
  the step, every fourth row; with other RK4 sub-steps it differs (so the comparison can fail).
- A bad parameter is refused by fmi*ExitInitializationMode under ME with the CS message: exit 1.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description

from host_helpers import N_STEPS, PARAMETERS, input_table, parameter_text, read_csv, run_host, unpack, write_csv
from hpdob_fmu.core.fmu_variables import FMU_NAMES

SAMPLED = [n for n in FMU_NAMES if n != "ServoPlant"]
VERSIONS = (2, 3)
PLANT = {  # every disturbance term and the whole sensor model on; n_substeps from PARAMETERS (3)
    **PARAMETERS["ServoPlant"], "gravity": 0.2, "periodic_amplitude": 0.05, "periodic_frequency": 7.0,
    "periodic_phase": 0.3, "step_load": 0.08, "coulomb_velocity": 0.05,
}
STEP_TIME_IN_STEPS = 37.4  # the step load switches on inside step 37


def _bits(column) -> np.ndarray:
    return np.ascontiguousarray(column, dtype=np.float64).view(np.uint64)


def _differing(a: np.ndarray, b: np.ndarray, columns) -> dict:
    """{column: number of rows whose bits differ}, for the columns that differ anywhere."""
    counts = {c: int(np.count_nonzero(_bits(a[c]) != _bits(b[c]))) for c in columns}
    return {c: n for c, n in counts.items() if n}


def _run(c_host, folder, tmp_path, label: str, options, assignments) -> np.ndarray:
    out = tmp_path / f"{label}.csv"
    result = run_host(c_host, folder, ["--quiet", *options, "--output", str(out)], assignments)
    assert result.returncode == 0, (label, result.stderr)
    return read_csv(out)


def _grid(folder, name: str, tmp_path, steps: int = N_STEPS, step: float = None):
    """(options, step) of a seeded run of ``steps`` steps on the FMU's default step (or ``step``)."""
    step = step or float(read_model_description(str(folder)).defaultExperiment.stepSize)
    inputs = write_csv(tmp_path / "in.csv", input_table(name, step))
    return ["--input", str(inputs), "--stop", repr(steps * step), "--step", repr(step)], step


@pytest.mark.parametrize("name, fmi_version", [pytest.param(n, v, id=f"{n}-fmi{v}") for v in VERSIONS for n in SAMPLED])
def test_sampled_fmu_under_me_equals_cs_shifted_by_one_sample(name, fmi_version, c_host, unpacked_native, tmp_path):
    folder = unpacked_native(name, fmi_version)
    options, _ = _grid(folder, name, tmp_path)
    assignments = [f"{n}={parameter_text(v)}" for n, v in PARAMETERS[name].items()]
    me = _run(c_host, folder, tmp_path, "me", [*options, "--interface", "me"], assignments)
    cs = _run(c_host, folder, tmp_path, "cs", [*options, "--interface", "cs"], assignments)
    outputs = [c for c in cs.dtype.names if c != "time"]
    assert me.dtype.names == cs.dtype.names and len(me) == len(cs) == N_STEPS + 1
    assert _bits(me["time"]).tolist() == _bits(cs["time"]).tolist()
    assert _differing(me[:-1], cs[1:], outputs) == {}  # ME after event k == CS after doStep from t_k
    assert max(np.unique(me[c]).size for c in outputs) > N_STEPS // 2  # a new sample at (nearly) every event


def _plant_assignments(step: float, **extra) -> list:
    values = {**PLANT, "step_time": STEP_TIME_IN_STEPS * step, **extra}
    return [f"{n}={parameter_text(v)}" for n, v in values.items()]


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_plant_under_me_by_the_hosts_rk4_equals_cs_bit_for_bit(fmi_version, c_host, unpacked_native, tmp_path):
    folder = unpacked_native("ServoPlant", fmi_version)
    options, step = _grid(folder, "ServoPlant", tmp_path)
    assignments = _plant_assignments(step, sensor_period=step)
    me = _run(c_host, folder, tmp_path, "me", [*options, "--interface", "me"], assignments)
    cs = _run(c_host, folder, tmp_path, "cs", options, assignments)
    columns = cs.dtype.names
    assert me.dtype.names == columns and len(me) == len(cs) == N_STEPS + 1
    assert _differing(me, cs, columns) == {}
    assert np.unique(cs["qd"] - cs["qd_true"]).size > N_STEPS // 2  # the noise is on
    unloaded = _run(c_host, folder, tmp_path, "unloaded", options, _plant_assignments(step, step_load=0.0))
    switch = int(STEP_TIME_IN_STEPS) + 1  # the first row after the step load switched on
    assert _differing(cs[:switch], unloaded[:switch], ["q_true", "tau_d"]) == {}
    assert np.all(cs["tau_d"][switch:] != unloaded["tau_d"][switch:])  # on from inside that step
    other = _run(c_host, folder, tmp_path, "me5", [*options, "--interface", "me", "--substeps", "5"], assignments)
    assert "qd_true" in _differing(other, cs, columns)  # other sub-steps: other bits


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_plant_with_sensor_events_inside_each_step_equals_cs_at_the_sensor_period(fmi_version, c_host,
                                                                                  unpacked_native, tmp_path):
    """sensor_period = step / 4: four time events per output step, each a segment of the host's RK4;
    the CS plant stepped at the sensor period (the same inputs: the table's rows are the output
    steps') gives the same bits at every fourth row."""
    folder = unpacked_native("ServoPlant", fmi_version)
    steps = 50
    options, step = _grid(folder, "ServoPlant", tmp_path, steps=steps)
    period = step / 4  # a power of two: the event times are the CS grid's, exactly
    assignments = _plant_assignments(step, sensor_period=period)
    me = _run(c_host, folder, tmp_path, "me", [*options, "--interface", "me"], assignments)
    fine = [options[0], options[1], "--stop", repr(steps * step), "--step", repr(period)]
    cs = _run(c_host, folder, tmp_path, "cs", fine, assignments)
    assert len(me) == steps + 1 and len(cs) == 4 * steps + 1
    assert _differing(me, cs[::4], cs.dtype.names) == {}


@pytest.mark.parametrize("name, bad", [("ConventionalDOb", "Jn=-1"), ("ServoPlant", "J=-1")])
@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_bad_parameter_is_refused_under_me_with_the_cs_message(name, bad, fmi_version, c_host, unpacked_native):
    folder = unpacked_native(name, fmi_version)
    runs = {interface: run_host(c_host, folder, ["--quiet", "--interface", interface], [bad])
            for interface in ("me", "cs")}
    for interface, result in runs.items():
        assert result.returncode == 1, (interface, result.stderr)
        assert "ExitInitializationMode at t = 0 returned ERROR" in result.stderr, (interface, result.stderr)
    assert runs["me"].stderr == runs["cs"].stderr
    assert bad.split("=")[0] in runs["me"].stderr and "-1" in runs["me"].stderr


def test_interface_the_fmu_does_not_have_is_a_usage_error(c_host, tmp_path):
    """A clocked FMI 3.0 FMU has no Model Exchange interface: exit 2 with the reason."""
    from hpdob_fmu.fmus.native.fmu import build_native

    clocked, = build_native(tmp_path / "clocked", names=["HPDOb2"], fmi_version=3, clocked=True)
    result = run_host(c_host, unpack(clocked, tmp_path / "unpacked"), ["--interface", "me"])
    assert result.returncode == 2 and "has no <ModelExchange> interface" in result.stderr, result.stderr


@pytest.mark.parametrize("option", [["--interface", "xx"], ["--substeps", "0"], ["--substeps", "two"]])
def test_bad_model_exchange_options_are_usage_errors(option, c_host, unpacked_native):
    result = run_host(c_host, unpacked_native("ServoPlant", 2), option)
    assert result.returncode == 2 and option[0] in result.stderr, result.stderr



@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_set_time_in_event_mode_past_the_due_sample_is_refused_as_a_skipped_event(fmi_version, c_host,
                                                                                   unpacked_native, tmp_path):
    """In Event Mode before the event iteration a SetTime re-arms the events for the new time: past
    the due sample it is Error ("was skipped"), then the error state; at the due time it is OK."""
    folder = unpacked_native("HPDOb2", fmi_version)
    start = ["InstantiateModelExchange 0 m0 - 1 -> OK"] + (["SetupExperiment 0 0 0 0 0 0 -> OK"] if fmi_version == 2
                                                             else [])
    start += ["EnterInitializationMode 0 -> OK", "ExitInitializationMode 0 -> OK"]  # Event Mode, sample 0 due
    lines = start + ["SetTime 0 0.00015 -> ERROR", "NewDiscreteStates 0 -> ERROR", "Reset 0 -> OK"]
    lines += start[1:] + ["SetTime 0 0 -> OK", "NewDiscreteStates 0 -> OK", "FreeInstance 0 -> OK"]
    path = tmp_path / "set_time.script"
    path.write_text("\n".join(lines) + "\n")
    result = run_host(c_host, folder, ["--quiet", "--script", str(path)])
    assert result.returncode == 0, result.stdout + result.stderr  # every call returned the status its line expects
