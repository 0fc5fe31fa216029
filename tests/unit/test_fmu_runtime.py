"""The FMU runtime's standard-library parts, without building an FMU: the timing policies
(``fmu_src/timing.py``), the FMI 2.0 state table (``fmu_src/fmi_states.py``) and the PythonFMU
workarounds (``fmu_src/pythonfmu_fixes.py``).

The state table is checked against the fuzz model's table, written from the FMI 2.0 standard
(section 4.2.4) independently of the runtime; the timing cases are built from the step rules the
FMUs document (one doStep = one sample of ``Ts`` on ``t_start + k Ts``; continuous steps contiguous).
"""

import ast
import sys
from pathlib import Path

import pytest

from hpdob_fmu.fmu_src import fmi_states, pythonfmu_fixes, timing
from hpdob_fmu.fmu_src.timing import GRID_TOLERANCE, STEP_RTOL, TIME_RTOL, continuous_problem, fixed_step_problem

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "reliability"))
from reliability_helpers import load_module  # noqa: E402

STANDARD = load_module("fmi_fuzz_model", ROOT / "tests" / "reliability" / "fmi_fuzz_model.py").ALLOWED
Ts = 1e-4


def fixed(t, h=Ts, k=0, start=0.0, stop=None):
    return fixed_step_problem("HPDOb1", t, h, Ts, start, k, stop)


# -- timing: fixed step ---------------------------------------------------------------------------


@pytest.mark.parametrize("start", [0.0, -0.3, 12.5], ids=["t0=0", "t0<0", "t0>0"])
def test_fixed_step_accepts_every_grid_point_in_order(start):
    assert all(fixed(start + k * Ts, k=k, start=start) is None for k in range(0, 20001, 97))


def test_fixed_step_accepts_a_master_that_adds_up_its_time():
    t = 0.0
    for k in range(100_000):  # ecos-style t += Ts: drifts by about 1e-7 Ts after 1e5 steps
        assert fixed(t, k=k) is None, k
        t += Ts
    assert t != 100_000 * Ts  # the drift is real, and tolerated


@pytest.mark.parametrize("k, t, expected", [
    (5, 6 * Ts, "expected sample 5"),  # a skipped sample
    (5, 4 * Ts, "expected sample 5"),  # a repeated one
    (5, 5.5 * Ts, "not the next sample"),
    (5, (5 + 2 * GRID_TOLERANCE) * Ts, "not the next sample"),
    (5, float("nan"), "not the next sample"),
    (5, float("inf"), "not the next sample"),
], ids=["skipped", "repeated", "half", "beyond_grid_tolerance", "nan", "inf"])
def test_fixed_step_refuses_a_point_off_the_grid(k, t, expected):
    assert expected in fixed(t, k=k)


def test_fixed_step_grid_tolerance_edge():
    assert fixed((5 + 0.9 * GRID_TOLERANCE) * Ts, k=5) is None
    assert "not the next sample" in fixed((5 + 1.1 * GRID_TOLERANCE) * Ts, k=5)


@pytest.mark.parametrize("factor, accepted", [
    (1 + 0.9 * STEP_RTOL, True), (1 - 0.9 * STEP_RTOL, True),
    (1 + 1.1 * STEP_RTOL, False), (1 - 1.1 * STEP_RTOL, False), (2.0, False), (0.5, False),
])
def test_fixed_step_size_must_be_Ts_within_step_rtol(factor, accepted):
    problem = fixed(0.0, h=Ts * factor)
    assert (problem is None) == accepted
    if not accepted:
        assert "is not the sampling period Ts = 0.0001 s; HPDOb1 is fixed-step" in problem


def test_fixed_step_time_must_advance():
    assert "below the resolution" in fixed(1e20, k=0, start=1e20)


def test_fixed_step_stop_time():
    assert fixed(9 * Ts, k=9, stop=10 * Ts) is None  # the last sample ends at the stop time
    assert "would pass the stop time" in fixed(10 * Ts, k=10, stop=10 * Ts)


# -- timing: continuous ---------------------------------------------------------------------------


@pytest.mark.parametrize("h", [1e-9, 1e-4, 0.37, 10.0])
def test_continuous_accepts_any_positive_contiguous_step(h):
    assert continuous_problem(2.0, h, 2.0, None) is None
    assert continuous_problem(2.0 + 0.5 * STEP_RTOL * h, h, 2.0, None) is None  # round-off of the master


@pytest.mark.parametrize("h", [0.0, -1e-4, float("nan"), float("inf")])
def test_continuous_refuses_a_step_that_is_not_finite_and_positive(h):
    assert "must be finite and > 0" in continuous_problem(0.0, h, 0.0, None)


def test_continuous_refuses_a_gap_even_late_in_the_run():
    # one skipped 1e-4 s step at t = 150 s is a gap below 1e-6 relative to t: a tolerance relative
    # to t alone (STEP_RTOL |t|) would let it pass
    assert "does not continue the last step" in continuous_problem(150.0 + 1e-4, 1e-4, 150.0, None)
    assert "does not continue the last step" in continuous_problem(150.0 - 1e-4, 1e-4, 150.0, None)
    assert continuous_problem(150.0 * (1 + 0.5 * TIME_RTOL), 1e-4, 150.0, None) is None


def test_continuous_time_must_advance():
    assert "below the resolution" in continuous_problem(1e20, 1e-4, 1e20, None)


def test_continuous_stop_time():
    assert continuous_problem(0.9, 0.1, 0.9, 1.0) is None
    assert continuous_problem(0.9, 0.1 * (1 + 0.5 * GRID_TOLERANCE), 0.9, 1.0) is None
    assert "would pass the stop time 1.0 s" in continuous_problem(0.9, 0.1 * (1 + 2 * GRID_TOLERANCE), 0.9, 1.0)


def test_tolerances_are_plain_named_floats():
    # other implementations of the FMUs read these constants: plain numbers, one module
    assert {name: type(getattr(timing, name)) for name in ("STEP_RTOL", "GRID_TOLERANCE", "TIME_RTOL")} == {
        "STEP_RTOL": float, "GRID_TOLERANCE": float, "TIME_RTOL": float}
    assert 0 < TIME_RTOL < STEP_RTOL < GRID_TOLERANCE < 0.5  # a sample off is always refused


# -- the FMI 2.0 state table ----------------------------------------------------------------------


@pytest.mark.parametrize("function", sorted(fmi_states.ALLOWED))
def test_state_table_row_is_the_standards(function):
    assert set(fmi_states.ALLOWED[function]) == STANDARD[function]


@pytest.mark.parametrize("function", sorted(fmi_states.ALLOWED))
def test_state_table_lists_states_in_life_cycle_order(function):
    allowed = fmi_states.ALLOWED[function]
    assert list(allowed) == [s for s in fmi_states.STATES if s in allowed]


def test_state_table_covers_every_call_the_slaves_guard():
    plumbing = (ROOT / "fmu_src" / "plumbing.py").read_text()
    guarded = {node.args[0].value for node in ast.walk(ast.parse(plumbing))
               if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None))
               in ("_allowed_in", "is_allowed", "_refuse_call", "refusal") and isinstance(node.args[0], ast.Constant)}
    assert guarded == set(fmi_states.ALLOWED)


def test_a_life_cycle_is_allowed_and_calls_out_of_order_are_not():
    life = [("fmi2SetupExperiment", "instantiated"), ("fmi2SetReal", "instantiated"),
            ("fmi2EnterInitializationMode", "instantiated"), ("fmi2GetReal", "initializationMode"),
            ("fmi2ExitInitializationMode", "initializationMode"), ("fmi2DoStep", "stepComplete"),
            ("fmi2SetReal", "stepComplete"), ("fmi2Terminate", "stepComplete"), ("fmi2GetReal", "terminated")]
    assert all(fmi_states.is_allowed(f, s) for f, s in life)
    out_of_order = [("fmi2GetReal", "instantiated"), ("fmi2DoStep", "initializationMode"),
                    ("fmi2DoStep", "terminated"), ("fmi2SetupExperiment", "stepComplete"),
                    ("fmi2SetReal", "terminated"), ("fmi2Terminate", "initializationMode")]
    assert not any(fmi_states.is_allowed(f, s) for f, s in out_of_order)


def test_refusal_names_the_call_the_state_and_the_allowed_states():
    assert fmi_states.refusal("fmi2GetReal", "instantiated") == (
        "fmi2GetReal is not allowed in state instantiated (FMI 2.0 Co-Simulation state machine: only in "
        "initializationMode or stepComplete or terminated)")


# -- PythonFMU workarounds and the runtime's imports ----------------------------------------------


def test_printf_safe_doubles_every_percent():
    error = ValueError("100% of %n", 3, {"k": "%s"})
    pythonfmu_fixes.printf_safe(error)
    assert error.args == ("100%% of %%n", 3, "{'k': '%%s'}")


def test_fatal_on_error_keeps_the_slave_alive_by_one_reference_each():
    class Slave:
        log_queue = []

        @pythonfmu_fixes.fatal_on_error
        def fail(self):
            raise RuntimeError("50% done")

    slave = Slave()
    before = [sys.getrefcount(o) for o in (Slave, slave, Slave.log_queue)]
    with pytest.raises(RuntimeError, match="50%% done"):
        slave.fail()
    after = [sys.getrefcount(o) for o in (Slave, slave, Slave.log_queue)]
    assert [a - b for a, b in zip(after, before)] == [1, 1, 1]


@pytest.mark.parametrize("module", ["fmi_states", "pythonfmu_fixes", "timing"])
def test_runtime_module_imports_only_the_standard_library(module):
    tree = ast.parse((ROOT / "fmu_src" / f"{module}.py").read_text())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module}
    relative = [node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.level]
    assert imported <= set(sys.stdlib_module_names) and not relative
