"""Numerical guards: a step that would produce a non-finite value is refused with a message
naming the variable and the time, the FMU keeps its last good state, and a master can roll back
with get/set FMU state and continue exactly like a clean run (and, for the observers, like the core).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_helpers import FMI_DISCARD, FMI_FATAL, FMI_OK, OBSERVERS, TS, core_observer, recorded_sequence
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES
from hpdob_fmu.core import fmu_variables

POISONS = [  # FMU, parameters, finite inputs whose result overflows, text naming the variable
    ("ConventionalDOb", {}, {"q": 1e308}, "tau_hat = "),
    ("HPDOb1", {"g_p": 0.3}, {"qd": 1e308}, "tau_hat = "),
    ("HPDOb2", {}, {"q": -1e308}, "tau_hat = "),
    ("ServoPlant", {}, {"u": 1e308}, "plant state (q, qd) = "),
    ("ServoPlant", {"gravity": 1.0, "coulomb": 0.5, "velocity_noise": 0.01}, {"tau_in": -1e308},
     "plant state (q, qd) = "),
    ("PDController", {}, {"q": 1e308}, "output u = "),
]
POISON_IDS = ["DOb-q", "HPDOb1-qd", "HPDOb2-q", "plant-u", "plant-nonlinear-tau_in", "controller-q"]


def _inputs(name: str, k: int) -> dict:
    """Ordinary inputs of sample ``k`` (small, smooth)."""
    names = [v.name for v in fmu_variables.FMUS[name].variables if v.causality == "input"]
    return {n: 0.1 * (i + 1) * math.sin(0.05 * k + i) for i, n in enumerate(names)}


def _run(fmu, k0: int, k1: int) -> list:
    rows = []
    for k in range(k0, k1):
        assert fmu.step(k * TS, TS, **_inputs(fmu.name, k)) == FMI_OK, fmu.messages()
        rows.append(fmu.outputs())
    return rows


@pytest.mark.parametrize("name, parameters, poison, variable", POISONS, ids=POISON_IDS)
def test_step_that_would_be_non_finite_is_refused_naming_variable_and_time(open_fmu, name, parameters, poison,
                                                                           variable):
    fmu, twin = open_fmu(name, "guarded"), open_fmu(name, "twin")
    for instance in (fmu, twin):
        assert instance.initialize(**parameters) == FMI_OK
        _run(instance, 0, 20)
    before = fmu.outputs()
    t = 20 * TS
    assert fmu.step(t, TS, **{**_inputs(name, 20), **poison}) == FMI_DISCARD
    status, category, message = fmu.logs[-1]
    assert (status, category) == (3, "logStatusError")
    assert f"doStep(t = {t!r} s, h = {TS!r} s) refused, state unchanged" in message
    assert variable in message and ("is not finite" in message or "would not be finite" in message), message
    assert "internal error" not in message
    assert fmu.outputs() == before == twin.outputs()
    # the last good state is kept: the guarded instance continues exactly like one that never saw it
    assert _run(fmu, 20, 60) == _run(twin, 20, 60)


@pytest.mark.parametrize("name", OBSERVERS)
def test_observer_refuses_a_first_sample_whose_state_would_overflow(open_fmu, name):
    """At sample 0 the estimate is tau_hat_start whatever x(0) is, but the state z(0) = L'x(0) + ...
    overflowed: it was accepted, and every later sample refused."""
    fmu, fresh = open_fmu(name, "guarded"), open_fmu(name, "fresh")
    for instance in (fmu, fresh):
        assert instance.initialize() == FMI_OK
    assert fmu.step(0.0, TS, q=1e308) == FMI_DISCARD
    message = fmu.logs[-1][2]
    assert f"doStep(t = 0.0 s, h = {TS!r} s) refused" in message
    assert "sample 0: the observer state is not finite (z = " in message
    for instance in (fmu, fresh):
        assert instance.step(0.0, TS, q=0.1, qd=0.2) == FMI_OK
        assert instance.step(TS, TS, q=0.1, qd=0.2, u=0.5) == FMI_OK
    assert fmu.outputs() == fresh.outputs()


NON_FINITE_INPUTS = [
    pytest.param(name, v.name, value, id=f"{name}-{v.name}-{value}")
    for name in FMU_NAMES
    for v in fmu_variables.FMUS[name].variables
    if v.causality == "input"
    for value in (math.nan, -math.inf)
]


@pytest.mark.parametrize("name, input_name, value", NON_FINITE_INPUTS)
def test_non_finite_input_is_refused_naming_input_and_time(open_fmu, name, input_name, value):
    fmu = open_fmu(name)
    assert fmu.initialize() == FMI_OK
    _run(fmu, 0, 5)
    assert fmu.step(5 * TS, TS, **{input_name: value}) == FMI_DISCARD
    message = fmu.logs[-1][2]
    assert f"doStep(t = {5 * TS!r} s" in message and f"input {input_name} = {value!r} is not finite" in message


@pytest.mark.parametrize("name, parameters, poison, variable", POISONS, ids=POISON_IDS)
def test_master_rolls_back_with_fmu_state_and_continues_like_a_clean_run(open_fmu, name, parameters, poison,
                                                                         variable):
    """getFMUstate before a step, the step fails, setFMUstate, continue = a run that never failed."""
    fmu, clean = open_fmu(name, "rolled-back"), open_fmu(name, "clean")
    for instance in (fmu, clean):
        assert instance.initialize(**parameters) == FMI_OK
        _run(instance, 0, 30)
    state = fmu.fmu.getFMUstate()
    _run(fmu, 30, 34)  # the master went on for a few steps, then one fails
    assert fmu.step(34 * TS, TS, **poison) == FMI_DISCARD
    assert fmu.fmu.getRealStatus(2) == 34 * TS  # fmi2LastSuccessfulTime: the end of the last good step
    fmu.fmu.setFMUstate(state)
    fmu.fmu.freeFMUstate(state)
    assert fmu.outputs() == clean.outputs()
    assert _run(fmu, 30, 80) == _run(clean, 30, 80)


@pytest.mark.parametrize("name", OBSERVERS)
def test_rolled_back_observer_continues_the_core_sequence(open_fmu, name):
    seq = recorded_sequence(n=200)
    expected = core_observer(name, seq)
    fmu = open_fmu(name)
    assert fmu.initialize() == FMI_OK

    def step(k, **override):
        inputs = {"q": seq["q"][k], "qd": seq["qd"][k], "u": seq["u"][k], **override}
        return fmu.step(k * TS, TS, **inputs)

    for k in range(100):
        assert step(k) == FMI_OK
    serialized = fmu.fmu.serializeFMUstate(fmu.fmu.getFMUstate())
    assert step(100, q=math.nan) == FMI_DISCARD
    assert step(100, u=1e308, q=1e308) == FMI_DISCARD
    for k in range(100, 110):  # continue on corrupted measurements ...
        assert step(k, qd=seq["qd"][k] + 5.0) == FMI_OK
    fmu.fmu.setFMUstate(fmu.fmu.deSerializeFMUstate(serialized))  # ... then roll back
    got = []
    for k in range(100, 200):
        assert step(k) == FMI_OK
        got.append(fmu.get("tau_hat")[0])
    np.testing.assert_array_equal(got, expected["tau_hat"][100:])


@pytest.mark.parametrize("name", OBSERVERS)
@pytest.mark.parametrize("Ts", [1e300, 5e-324], ids=["huge-Ts", "denormal-Ts"])
def test_parameters_that_overflow_the_discretisation_are_refused_at_initialization(open_fmu, name, Ts):
    """Within its bounds (Ts > 0) but too large or small for the exact ZOH: the observer used to start
    with NaN coefficients and refuse every later sample; now fmi2ExitInitializationMode says why."""
    fmu = open_fmu(name)
    assert fmu.initialize(Ts=Ts) == FMI_FATAL
    message = fmu.logs[-1][2]
    assert f"Ts = {Ts!r}" in message and "give non-finite coefficients" in message, message


def test_extreme_but_finite_parameters_never_yield_non_finite_outputs(open_fmu):
    """Parameters at the edge of double range: exitInitializationMode or every step refuses, or the
    outputs are finite; a non-finite number is never returned."""
    for name, parameters in [("HPDOb2", {"Jn": 1e-300}), ("HPDOb1", {"Ts": 1e300}), ("ConventionalDOb", {"bn": 1e300}),
                             ("ServoPlant", {"J": 1e-300}), ("PDController", {"Kp": 1e308}),
                             ("ServoPlant", {"gravity": 1e308, "q0": 1.0})]:
        fmu = open_fmu(name)
        h = parameters.get("Ts", TS)
        if fmu.initialize(**parameters) != FMI_OK:
            assert any(p in fmu.messages() for p in parameters), fmu.messages()
            continue
        for k in range(5):
            status = fmu.step(k * h, h, **_inputs(name, k))
            assert status in (FMI_OK, FMI_DISCARD)
            assert all(math.isfinite(x) for x in fmu.outputs()), (name, parameters, fmu.outputs())
            if status == FMI_DISCARD:
                assert "finite" in fmu.logs[-1][2] and "internal error" not in fmu.logs[-1][2]
                break
