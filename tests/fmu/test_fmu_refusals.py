"""What the FMUs refuse, and how: wrong steps, skipped or repeated samples, bad parameters (every
declared bound), NaN/Inf inputs.  A refused doStep returns fmi2Discard, logs the reason with status
fmi2Error and leaves the state unchanged; a bad parameter fails fmi2ExitInitializationMode with
fmi2Fatal (the only failure PythonFMU 0.7.0 can report there) and a message naming parameter, value
and bound.  The process survives all of it."""

import math
import subprocess
import sys
import textwrap

import pytest

from fmu_helpers import FMI_DISCARD, FMI_FATAL, FMI_OK, TS
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES
from hpdob_fmu.core import fmu_variables

FIXED_STEP = [n for n in FMU_NAMES if fmu_variables.FMUS[n].fixed_step]
ERROR_STATUS = 3  # status of the logged message: fmi2Error


def _inputs(name, value=0.1):
    return {v.name: value for v in fmu_variables.FMUS[name].variables if v.causality == "input"}


def _refusal(fmu):
    status, category, message = fmu.logs[-1]
    assert (status, category) == (ERROR_STATUS, "logStatusError")
    assert "refused, state unchanged" in message
    return message


@pytest.mark.parametrize("factor", [2.0, 0.5, 1 + 1e-5], ids=["double", "half", "1e-5_off"])
@pytest.mark.parametrize("name", FIXED_STEP)
def test_wrong_step_size_is_refused_and_says_what_to_pass(name, factor, open_fmu):
    fmu = open_fmu(name)
    assert fmu.initialize() == FMI_OK
    before = fmu.outputs()
    assert fmu.step(0.0, factor * TS, **_inputs(name)) == FMI_DISCARD
    message = _refusal(fmu)
    assert f"Ts = {TS!r} s" in message and f"--output-interval {TS!r}" in message
    assert fmu.outputs() == before
    assert fmu.step(0.0, TS) == FMI_OK  # the refused step changed nothing


@pytest.mark.parametrize("name", FIXED_STEP)
def test_round_off_in_step_and_time_is_accepted(name, open_fmu):
    fmu = open_fmu(name)
    assert fmu.initialize() == FMI_OK
    assert fmu.step(0.0, TS * (1 + 1e-12)) == FMI_OK
    assert fmu.step(TS * (1 - 1e-13), TS * (1 - 1e-12)) == FMI_OK
    assert fmu.step(2 * TS + 1e-18, TS) == FMI_OK
    assert fmu.step(3 * TS * (1 - 1e-7), TS * (1 + 1e-7)) == FMI_OK  # libcosim's step round-off, with margin
    assert fmu.step(4 * TS + 1e-4 * TS, TS) == FMI_OK  # ecos's accumulated time after ~10^6 steps


@pytest.mark.parametrize("name", FIXED_STEP)
def test_point_off_the_sample_grid_is_refused(name, open_fmu):
    fmu = open_fmu(name)
    assert fmu.initialize() == FMI_OK
    assert fmu.step(0.0, TS) == FMI_OK
    assert fmu.step(TS + 0.01 * TS, TS) == FMI_DISCARD
    assert "is not the next sample" in _refusal(fmu)


@pytest.mark.parametrize("t, expected_sample", [(2 * TS, 1), (0.0, 1), (1.5 * TS, 1), (-TS, 1)],
                         ids=["skip", "repeat", "off_grid", "backwards"])
@pytest.mark.parametrize("name", FIXED_STEP)
def test_skipped_or_repeated_sample_is_refused(name, t, expected_sample, open_fmu):
    fmu = open_fmu(name)
    assert fmu.initialize() == FMI_OK
    assert fmu.step(0.0, TS, **_inputs(name)) == FMI_OK
    before = fmu.outputs()
    assert fmu.step(t, TS, **_inputs(name, 0.2)) == FMI_DISCARD
    message = _refusal(fmu)
    assert f"expected sample {expected_sample} at t = {expected_sample * TS!r} s" in message
    assert fmu.outputs() == before
    assert fmu.step(TS, TS) == FMI_OK


def test_samples_count_from_the_start_time(open_fmu):
    fmu = open_fmu("HPDOb2")
    assert fmu.initialize(start_time=1.5) == FMI_OK
    assert fmu.step(0.0, TS) == FMI_DISCARD
    assert "expected sample 0 at t = 1.5 s" in _refusal(fmu)
    for k in range(3):
        assert fmu.step(1.5 + k * TS, TS) == FMI_OK


@pytest.mark.parametrize("t, h", [(0.02, 0.01), (0.0, 0.01), (0.01, 0.0), (0.01, -0.01), (0.01, math.nan)],
                         ids=["gap", "repeat", "zero", "negative", "nan"])
def test_plant_refuses_non_contiguous_or_empty_steps(t, h, open_fmu):
    fmu = open_fmu("ServoPlant")
    assert fmu.initialize() == FMI_OK
    assert fmu.step(0.0, 0.01, u=1.0) == FMI_OK
    before = fmu.outputs()
    assert fmu.step(t, h, u=2.0) == FMI_DISCARD
    _refusal(fmu)
    assert fmu.outputs() == before


def _bad_values(v):
    """Values just outside each declared bound of ``v``, then the non-finite ones."""
    step = 1 if v.type == "Integer" else 0.5
    cases = []
    if v.low is not None:
        cases.append(("low", v.low if v.low_open else v.low - step))
    if v.high is not None:
        cases.append(("high", v.high if v.high_open else v.high + step))
    if v.type == "Real":
        cases += [("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf)]
    return cases


BAD_PARAMETERS = [
    pytest.param(name, v.name, value, id=f"{name}-{v.name}-{kind}")
    for name in FMU_NAMES
    for v in fmu_variables.FMUS[name].variables
    if v.causality == "parameter"
    for kind, value in _bad_values(v)
]


@pytest.mark.parametrize("name, parameter, value", BAD_PARAMETERS)
def test_bad_parameter_fails_exit_initialization_with_message(name, parameter, value, open_fmu):
    fmu = open_fmu(name)
    assert fmu.initialize(**{parameter: value}) == FMI_FATAL
    status, _, message = fmu.logs[-1]
    assert status == FMI_FATAL
    assert f"{parameter} = {value!r}" in message or f"{parameter} = {float(value)!r}" in message
    bound = fmu_variables.bound_text(fmu_variables.variable(name, parameter))
    assert (bound in message) if math.isfinite(value) else "must be finite" in message


BOUNDARY_VALUES = [
    pytest.param(name, v.name, v.low, id=f"{name}-{v.name}={v.low}")
    for name in FMU_NAMES
    for v in fmu_variables.FMUS[name].variables
    if v.causality == "parameter" and v.low is not None and not v.low_open
]


@pytest.mark.parametrize("name, parameter, value", BOUNDARY_VALUES)
def test_closed_bounds_are_accepted(name, parameter, value, open_fmu):
    fmu = open_fmu(name)
    assert fmu.initialize(**{parameter: value}) == FMI_OK, fmu.messages()
    assert fmu.step(0.0, TS) == FMI_OK


NON_FINITE_INPUTS = [
    pytest.param(name, v.name, value, id=f"{name}-{v.name}-{value}")
    for name in FMU_NAMES
    for v in fmu_variables.FMUS[name].variables
    if v.causality == "input"
    for value in (math.nan, math.inf, -math.inf)
]


@pytest.mark.parametrize("name, input_name, value", NON_FINITE_INPUTS)
def test_non_finite_input_is_refused_and_state_kept(name, input_name, value, open_fmu):
    h = TS
    fmu, twin = open_fmu(name, "refused"), open_fmu(name, "twin")
    for instance in (fmu, twin):
        assert instance.initialize() == FMI_OK
        assert instance.step(0.0, h, **_inputs(name)) == FMI_OK
    assert fmu.step(h, h, **{input_name: value}) == FMI_DISCARD
    assert f"input {input_name} = {value!r} is not finite" in _refusal(fmu)
    assert fmu.outputs() == twin.outputs()
    for instance in (fmu, twin):  # the refused instance continues exactly like one that never saw it
        assert instance.step(h, h, **_inputs(name, 0.3)) == FMI_OK
        assert instance.step(2 * h, h, **_inputs(name, -0.2)) == FMI_OK
    assert fmu.outputs() == twin.outputs()


def test_a_step_that_would_produce_non_finite_outputs_is_refused(open_fmu):
    fmu = open_fmu("PDController")
    assert fmu.initialize(Kp=1e308) == FMI_OK, fmu.messages()
    assert fmu.step(0.0, TS, q=-1e10) == FMI_DISCARD
    assert "would not be finite" in _refusal(fmu)


def test_log_messages_also_reach_python_logging(open_fmu, caplog):
    fmu = open_fmu("ConventionalDOb")
    assert fmu.initialize() == FMI_OK
    with caplog.at_level("ERROR", logger="hpdob_fmu.fmu"):
        assert fmu.step(0.0, 3 * TS) == FMI_DISCARD
    assert "--output-interval" in caplog.text


def test_process_survives_many_failures(unpacked, tmp_path):
    """Fatal parameter errors and refused steps, repeatedly, in one fresh process (PythonFMU 0.7.0
    would crash it without the reference-count workarounds of the plumbing)."""
    md, folder = unpacked["HPDOb1"]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    script = textwrap.dedent(f"""
        import gc
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Slave
        vr = {vr!r}
        def run(g_o, steps):
            fmu = FMU2Slave(guid={md.guid!r}, unzipDirectory={str(folder)!r}, modelIdentifier="HPDOb1")
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.setReal([vr["g_o"]], [g_o])
            try:
                fmu.exitInitializationMode()
                k = 0
                for i in range(steps):
                    fmu.setReal([vr["q"]], [float("nan") if i % 2 else 0.1])
                    try:
                        fmu.doStep(k * {TS!r}, {TS!r})
                        k += 1
                    except FMICallException:
                        pass
                assert k == (steps + 1) // 2, k
                fmu.terminate()
            except FMICallException:
                pass
            fmu.freeInstance()
            gc.collect()
        for i in range(40):
            run(2.5 if i % 2 else 0.15, 5)
        run(0.15, 50)
        print("SURVIVED")
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "SURVIVED" in result.stdout, result.stderr[-2000:]
