"""The clocked schedule of the master on the clocked native FMI 3.0 FMUs (docs/clocks.md).

On every configuration of ``models/`` the clocked master equals the monolithic zero-delay reference
(the Python core, :mod:`hpdob_fmu.loop.monolithic`) and the Gauss-Seidel master on the native FMI 2.0
FMUs, bit for bit; the SSP file may list its components in any order; the command line and
``verify`` run it; an FMU's refusal, in initialisation or in the tick loop, reaches the error with
its message; FMUs without clocks are refused before they are loaded.
"""

from __future__ import annotations

import csv
import itertools
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from hpdob_fmu import cli
from hpdob_fmu.core.errors import CosimError, SystemDefinitionError
from hpdob_fmu.loop.configurations import BY_KEY, CONFIGURATIONS, TS, loop_config
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.loop.monolithic import MASTER_COLUMNS as COLUMNS
from hpdob_fmu.loop.monolithic import simulate
from hpdob_fmu.cosim.system import NAMESPACES, read_ssd
from hpdob_fmu.verification import matrix

MODELS = Path(__file__).resolve().parents[2] / "models"
KEYS = [c.key for c in CONFIGURATIONS]
STOP = 0.5  # 5000 ticks


def _system(key: str, fmu_dir: Path):
    return read_ssd(MODELS / f"{key}.ssd", fmu_dir=fmu_dir)


def _same(a: np.ndarray, b: np.ndarray) -> None:
    """Same columns, same rows, bit for bit (compared by name: the column order follows the plan)."""
    assert sorted(a.dtype.names) == sorted(b.dtype.names) and len(a) == len(b)
    for name in a.dtype.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


@pytest.mark.parametrize("schedule", ["clocked", "scheduled"])
@pytest.mark.parametrize("key", KEYS)
def test_clocked_equals_the_zero_delay_reference_and_gauss_seidel_on_fmi2(clocked_dir, native_dirs, key, schedule):
    result = Master(_system(key, clocked_dir), schedule).run(stop_time=STOP)
    reference = simulate(loop_config(BY_KEY[key]), round(STOP / TS), "gauss-seidel")
    assert len(result) == len(reference) == 5001
    np.testing.assert_array_equal(result["time"], reference["time"])
    compared = [c for c in COLUMNS if c in result.dtype.names]
    for column in compared:
        np.testing.assert_array_equal(result[column], reference[COLUMNS[column]], err_msg=column)
    assert len(compared) >= 7 and np.ptp(result["plant.q"]) > 0  # the loop moved
    _same(result, Master(_system(key, native_dirs[2]), "gauss-seidel").run(stop_time=STOP))


def _reordered_ssd(key: str, order, folder: Path) -> Path:
    """``models/<key>.ssd`` with its components listed in ``order``."""
    tree = etree.parse(str(MODELS / f"{key}.ssd"))
    elements = tree.getroot().find("ssd:System/ssd:Elements", namespaces=NAMESPACES)
    components = {c.get("name"): c for c in elements}
    for c in list(elements):
        elements.remove(c)
    for name in order:
        elements.append(components[name])
    path = folder / f"{key}_{'_'.join(order)}.ssd"
    tree.write(str(path))
    return path


@pytest.mark.parametrize("schedule", ["clocked", "scheduled"])
def test_the_result_does_not_depend_on_the_order_of_the_components_in_the_ssp_file(clocked_dir, tmp_path, schedule):
    key = "hpdob2_g0.15"
    results = []
    for order in itertools.permutations(["observer", "controller", "plant"]):
        system = read_ssd(_reordered_ssd(key, order, tmp_path), fmu_dir=clocked_dir)
        assert [c.name for c in system.components] == list(order)
        master = Master(system, schedule)
        assert [c.component.name for c in master.plan.components] == ["observer", "controller", "plant"]
        results.append(master.run(stop_time=0.1))
    for other in results[1:]:
        _same(other, results[0])


def test_the_command_line_runs_the_clocked_schedule(clocked_dir, tmp_path):
    out = tmp_path / "clocked.csv"
    code = cli.main(["simulate", str(MODELS / "dob_g0.25.ssd"), "--fmu-dir", str(clocked_dir), "--schedule", "clocked",
                     "--stop-time", "0.05", "--output-file", str(out)])
    assert code == 0
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    expected = simulate(loop_config(BY_KEY["dob_g0.25"]), 500, "gauss-seidel")
    assert len(rows) == 501
    assert [float(r["observer.tau_hat"]) for r in rows] == expected["tau_hat"].tolist()
    assert [float(r["controller.u"]) for r in rows] == expected["u"].tolist()


def test_fmi2_fmus_are_refused_by_the_clocked_schedule_in_one_line(native_dirs, capsys):
    code = cli.main(["simulate", str(MODELS / "dob_g0.15.ssd"), "--fmu-dir", str(native_dirs[2]),
                     "--schedule", "clocked", "--stop-time", "0.01"])
    err = capsys.readouterr().err
    assert code != 0 and "Traceback" not in err
    assert "'observer' (ConventionalDOb.fmu) is a fixed-step discrete FMU without an input clock" in err


@pytest.mark.parametrize("schedule", ["gauss-seidel", "jacobi"])
def test_clocked_fmus_are_refused_by_the_step_schedules_in_one_line(clocked_dir, capsys, schedule):
    code = cli.main(["simulate", str(MODELS / "hpdob2_g0.15.ssd"), "--fmu-dir", str(clocked_dir),
                     "--schedule", schedule, "--stop-time", "0.01"])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert (f"schedule = '{schedule}': component(s) 'observer' (HPDOb2.fmu), 'controller' (PDController.fmu) "
            "have an input clock") in err and "run them with the schedule 'clocked' or 'scheduled'" in err


def test_another_ts_is_refused_by_the_fmu_at_initialisation(clocked_dir):
    master = Master(_system("dob_g0.15", clocked_dir), "clocked", start_values={"observer.Ts": 2e-4})
    with pytest.raises(CosimError, match=r"'observer': fmi3ExitInitializationMode returned Error .*Ts = 0\.0002"):
        master.run(stop_time=0.01)


def test_a_skipped_tick_is_refused_in_the_tick_loop_and_keeps_the_rows(clocked_dir):
    points = [0.0, TS, 2 * TS, 4 * TS, 5 * TS]  # the step from 2 Ts skips the tick at 3 Ts
    steps = [b - a for a, b in zip(points, points[1:])]
    master = Master(_system("dob_g0.15", clocked_dir), "clocked")
    with pytest.raises(CosimError, match=r"component 'observer': fmi3DoStep returned Error at t = 0\.0002") as error:
        master.run(timing=(points, steps))
    assert len(error.value.result) == 3  # t_0, t_1, t_2


def test_verify_runs_the_clocked_rows_on_clocked_fmus_and_skips_them_elsewhere(clocked_dir, native_dirs):
    rows = matrix.run_matrix(clocked_dir, stop_time=0.05, quick=True, groups=("validate", "clocked", "replay"))
    by_group = {}
    for r in rows:
        by_group.setdefault(r.check.split()[0], []).append(r)
    assert [r.status for r in by_group["clocked"]] == [matrix.PASS] * len(matrix.QUICK_KEYS)
    assert [r.status for r in by_group["scheduled"]] == [matrix.PASS] * len(matrix.QUICK_KEYS)
    assert all(r.status == matrix.PASS for r in by_group["validate"]) and len(by_group["validate"]) == 5
    assert [(r.check, r.status) for r in by_group["replay:"]] == [("replay: all checks", matrix.SKIPPED)]
    elsewhere = matrix.check_clocked(native_dirs[3], MODELS, ["pd"], 0.05)
    assert [r.status for r in elsewhere] == [matrix.SKIPPED]


def test_the_clock_interval_must_be_the_system_step(clocked_dir):
    system = _system("pd", clocked_dir)
    with pytest.raises(SystemDefinitionError, match=r"'controller'.*interval 0\.0001 s, but the system step is 0\.0002"):
        Master(replace(system, step_size=2e-4), "clocked")


def test_the_clocked_fmus_own_dependencies_make_a_controller_to_observer_wire_an_algebraic_loop(clocked_dir):
    system = _system("dob_g0.15", clocked_dir)
    wires = tuple(c for c in system.connections if c.target != ("observer", "u"))
    wires += (type(system.connections[0])(("controller", "u"), ("observer", "u")),)
    with pytest.raises(SystemDefinitionError, match="algebraic loop at one tick") as error:
        Master(replace(system, connections=wires), "clocked")
    loop = re.search(r"tick: (.*?) \(", str(error.value)).group(1).split(" -> ")
    expected = ["controller.u", "observer.u", "observer.tau_hat", "controller.tau_hat"]  # the wires, in flow order
    assert loop[0] == loop[-1] and len(loop) == 5
    start = expected.index(loop[0])
    assert loop[:-1] == expected[start:] + expected[:start]


def test_each_tick_makes_the_event_mode_calls_in_dependency_order(clocked_dir, monkeypatch):
    """The call sequence of the master written from the protocol of docs/clocks.md, for three ticks."""
    from hpdob_fmu.cosim import master as master_module

    calls = []
    original = master_module._Instance.__init__
    event_functions = ("fmi3EnterEventMode", "fmi3SetClock", "fmi3UpdateDiscreteStates", "fmi3EnterStepMode")

    def recording_init(self, *args, **kwargs):
        original(self, *args, **kwargs)

        def recorder(function, label):
            def wrapped(*a):
                calls.append((self.name, label))
                return function(*a)
            return wrapped

        for attribute, label in (("_set_real", "set"), ("_get_real", "get"), ("_do_step", "step")):
            setattr(self, attribute, recorder(getattr(self, attribute), label))
        for name in event_functions:
            self.fmu._functions[name] = recorder(self.fmu._functions[name], name[4:])

    monkeypatch.setattr(master_module._Instance, "__init__", recording_init)
    Master(_system("dob_g0.15", clocked_dir), "clocked").run(stop_time=3 * TS)

    def tick(first: bool):
        enter = [] if first else ["EnterEventMode"]
        sequence = [("observer", c) for c in enter + ["set", "SetClock", "get"]]
        sequence += [("controller", c) for c in enter + ["set", "SetClock", "get"]]
        for name in ("observer", "controller"):
            sequence += [(name, c) for c in ("UpdateDiscreteStates", "EnterStepMode", "step")]
        return sequence + [("plant", "set"), ("plant", "step"), ("plant", "get")]

    initial = [("observer", "get"), ("controller", "get"), ("plant", "get")]
    assert calls == initial + tick(True) + tick(False) + tick(False)


def test_each_scheduled_activation_sets_activates_and_gets_in_dependency_order(clocked_dir, monkeypatch):
    """Scheduled Execution: no doStep for the clocked FMUs, one fmi3ActivateModelPartition per tick at t_k."""
    from hpdob_fmu.cosim import master as master_module

    calls = []
    original = master_module._Instance.__init__

    def recording_init(self, *args, **kwargs):
        original(self, *args, **kwargs)

        def recorder(function, label):
            def wrapped(*a):
                calls.append((self.name, label, a[2].value if label == "activate" else None))
                return function(*a)
            return wrapped

        for attribute, label in (("_set_real", "set"), ("_get_real", "get"), ("_do_step", "step")):
            setattr(self, attribute, recorder(getattr(self, attribute), label))
        self.fmu._functions["fmi3ActivateModelPartition"] = recorder(
            self.fmu._functions["fmi3ActivateModelPartition"], "activate")

    monkeypatch.setattr(master_module._Instance, "__init__", recording_init)
    Master(_system("dob_g0.15", clocked_dir), "scheduled").run(stop_time=3 * TS)
    expected = [("observer", "get", None), ("controller", "get", None), ("plant", "get", None)]
    for k in range(3):
        for name in ("observer", "controller"):
            expected += [(name, "set", None), (name, "activate", k * TS), (name, "get", None)]
        expected += [("plant", "set", None), ("plant", "step", None), ("plant", "get", None)]
    assert calls == expected
