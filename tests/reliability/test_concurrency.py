"""Concurrency: co-simulations in separate processes, co-simulations in threads of one
process, and several instances of every FMU in one process, interleaved step by step, give
bit for bit what the same runs give one after the other."""

from __future__ import annotations

import logging
import random
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

from fmu_helpers import FMI_OK, TS
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES
from hpdob_fmu.core import fmu_variables
from hpdob_fmu.core.errors import CosimError
from hpdob_fmu.cosim.master import Master
from .reliability_helpers import HERE, MODELS, as_args, command_output, hpdob_fmu_command

NOISE = [("plant.velocity_noise", 0.02), ("plant.seed", 5), ("plant.encoder_counts", 4096)]
RUNS = {  # two different co-simulations: configuration, schedule, start values
    "hpdob2": ("hpdob2_g0.15", "gauss-seidel", NOISE),
    "dob-jacobi": ("dob_g0.35", "jacobi", [("controller.Jn", 0.25), ("observer.Jn", 0.25)] + NOISE),
}


def _command(key: str, out) -> list:
    model, schedule, start_values = RUNS[key]
    return hpdob_fmu_command("simulate", MODELS / f"{model}.ssd", "--stop-time", "0.5", "--schedule", schedule,
                             "--start-values", *as_args(start_values), "--output-file", out)


def test_two_simulations_in_separate_processes_equal_serial_runs(tmp_path, fmu_dir):
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    serial.mkdir(), parallel.mkdir()
    for key in RUNS:
        result = subprocess.run(_command(key, serial / f"{key}.csv") + ["--fmu-dir", fmu_dir], cwd=serial,
                                capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, command_output(result)
    processes = [subprocess.Popen(_command(key, parallel / f"{key}.csv") + ["--fmu-dir", fmu_dir], cwd=parallel,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for key in RUNS]
    for process in processes:
        _, stderr = process.communicate(timeout=300)
        assert process.returncode == 0, stderr
    for key in RUNS:
        assert (parallel / f"{key}.csv").read_bytes() == (serial / f"{key}.csv").read_bytes(), key


def _master_run(system, key: str) -> np.ndarray:
    model, schedule, start_values = RUNS[key]
    return Master(system(model), schedule=schedule, start_values=dict(start_values)).run(stop_time=0.2)


def test_co_simulations_in_threads_of_one_process_equal_serial_runs(system):
    """Two runs of each system, and one that fails, in five threads at once."""
    logger = logging.getLogger("hpdob_fmu.fmu")
    before = (logger.propagate, list(logger.handlers))
    serial = {key: _master_run(system, key) for key in RUNS}
    results, errors = {}, []

    def run(key):
        try:
            results.setdefault(key, []).append(_master_run(system, key))
        except BaseException as error:  # noqa: BLE001 - reported below
            errors.append(error)

    def failing_run():
        overflow = {"plant.step_load": 1e308, "plant.step_time": 0.01}
        try:
            Master(system("pd"), start_values=overflow).run(stop_time=0.2)
        except CosimError as error:
            results["failing"] = error

    threads = [threading.Thread(target=run, args=(key,)) for key in RUNS for _ in range(2)]
    threads.append(threading.Thread(target=failing_run))
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=300)
    assert not errors
    for key in RUNS:
        assert [r.tobytes() for r in results[key]] == [serial[key].tobytes()] * 2, key
    # the failing run's error carries its own plant's message, whatever else the other threads logged
    assert "component 'plant': fmi2DoStep returned Discard" in str(results["failing"])
    assert "plant state (q, qd)" in str(results["failing"])
    assert (logger.propagate, logger.handlers) == before  # the masters' muting of the FMU logger is undone


AFTER_A_RUN = textwrap.dedent("""
    import sys
    from pathlib import Path
    sys.path.insert(0, sys.argv[3])
    from fmpy import extract, read_model_description
    from fmu_helpers import Instance
    from hpdob_fmu.cosim.master import Master
    from hpdob_fmu.cosim.system import read_ssd
    fmu_dir, models = Path(sys.argv[1]), Path(sys.argv[2])
    path = str(fmu_dir / "HPDOb1.fmu")
    fmu = Instance("HPDOb1", {"HPDOb1": (read_model_description(path), extract(path))})
    assert fmu.initialize() == 0
    Master(read_ssd(models / "pd.ssd", fmu_dir=fmu_dir)).run(stop_time=0.01)  # registers its own logger
    assert fmu.step(0.0, 5e-4) == 2  # refused: the FMU logs through fmpy's logger proxy
    print("SURVIVED")
""")


def test_fmpy_logger_proxy_still_works_after_a_master_run(fmu_dir):
    """fmpy's logger proxy has one target per process; a master run used to leave it pointing to its
    freed callback, so the next message of any FMU instance crashed the process (SIGSEGV)."""
    result = subprocess.run([sys.executable, "-c", AFTER_A_RUN, str(fmu_dir), str(MODELS), str(HERE.parent / "fmu")],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and "SURVIVED" in result.stdout, command_output(result)


PARAMETERS = {  # three parameter sets per FMU, so that every instance computes something else
    "ConventionalDOb": [{}, {"g": 0.4}, {"g": 1.2, "Jn": 0.3}],
    "HPDOb1": [{}, {"g_p": 0.3}, {"g_o": 0.5, "bn": 0.0}],
    "HPDOb2": [{}, {"g_p": 0.3, "g_o": 0.2}, {"tau_hat_start": 0.4}],
    "ServoPlant": [{}, {"velocity_noise": 0.05, "seed": 2, "coulomb": 0.2},
                   {"velocity_noise": 0.05, "seed": 3, "gravity": 0.5, "encoder_counts": 1024}],
    "PDController": [{}, {"Kp": 50.0, "use_dob": False}, {"t_track": 0.001, "blend_time": 0.002}],
}
STEPS = 60


def _inputs(name: str, k: int, which: int) -> dict:
    names = [v.name for v in fmu_variables.FMUS[name].variables if v.causality == "input"]
    return {n: (which + 1) * 0.1 * np.sin(0.11 * k + i) for i, n in enumerate(names)}


def _alone(open_fmu, name: str, which: int) -> list:
    fmu = open_fmu(name, f"alone{which}")
    assert fmu.initialize(**PARAMETERS[name][which]) == FMI_OK
    rows = []
    for k in range(STEPS):
        assert fmu.step(k * TS, TS, **_inputs(name, k, which)) == FMI_OK
        rows.append(fmu.outputs())
    fmu.free()
    return rows


def test_every_fmu_three_times_in_one_process_interleaved_equals_serial_runs(open_fmu):
    expected = {(name, which): _alone(open_fmu, name, which) for name in FMU_NAMES for which in range(3)}
    live = {key: open_fmu(key[0], f"together{key[1]}") for key in expected}
    for (name, which), fmu in live.items():
        assert fmu.initialize(**PARAMETERS[name][which]) == FMI_OK
    got = {key: [] for key in live}
    order = list(live)
    rng = random.Random(11)
    for k in range(STEPS):
        rng.shuffle(order)  # a different interleaving at every step
        for key in order:
            assert live[key].step(k * TS, TS, **_inputs(key[0], k, key[1])) == FMI_OK
        for key in order:
            got[key].append(live[key].outputs())
    for key in live:
        assert got[key] == expected[key], key
    assert len({str(rows) for rows in got.values()}) == len(got)  # and they all differ


@pytest.mark.parametrize("name", FMU_NAMES)
def test_states_of_one_instance_restore_into_another(open_fmu, name):
    """An FMU state taken from one instance sets another live instance of the same FMU exactly."""
    a, b = open_fmu(name, "a"), open_fmu(name, "b")
    assert a.initialize(**PARAMETERS[name][1]) == FMI_OK and b.initialize() == FMI_OK
    for k in range(10):
        assert a.step(k * TS, TS, **_inputs(name, k, 1)) == FMI_OK
        assert b.step(k * TS, TS, **_inputs(name, k, 0)) == FMI_OK
    state = a.fmu.getFMUstate()
    b.fmu.setFMUstate(state)
    a.fmu.freeFMUstate(state)
    for k in range(10, 20):
        for fmu in (a, b):
            assert fmu.step(k * TS, TS, **_inputs(name, k, 1)) == FMI_OK
        assert a.outputs() == b.outputs()


def test_fmu_logger_muting_of_overlapping_runs_is_undone_in_any_order():
    """Each run mutes the FMUs' standard-library logger (their messages come through FMI); two
    overlapping runs in threads used to leave it muted when the first one to start ended first."""
    from hpdob_fmu.cosim.master import _QuietFmuLogger

    logger = logging.getLogger("hpdob_fmu.fmu")
    before = (logger.propagate, list(logger.handlers))
    first, second = _QuietFmuLogger(), _QuietFmuLogger()
    assert logger.propagate is False
    first.restore()
    assert logger.propagate is False  # the second run is still going
    second.restore()
    assert (logger.propagate, logger.handlers) == before
