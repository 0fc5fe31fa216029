"""FMI call fuzzing of the native FMUs' Model Exchange interface, FMI 2.0 and FMI 3.0
(``fmi_me_fuzz_driver.py``, one subprocess per FMU and version; its docstring lists the
properties): random legal and illegal sequences over the Model Exchange state machine of each
standard, exactly OK or Error for every call, the error state after every refusal (then only
reset, free, the getters and the FMU-state calls), the time events of the sampled FMUs at
t_start + k Ts and of the plant within a sensor period, bad parameters refused at
fmi*ExitInitializationMode with the parameter's name.  The CI run fuzzes each of the ten
(FMU, version) pairs for :data:`CI_BATCHES` Hypothesis batches of fixed seeds (so the same
sequences everywhere); the ``slow`` one for :data:`SLOW_SECONDS` each."""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from hpdob_fmu.fmus.pythonfmu import FMU_NAMES
from .test_fuzz_fmi import WORKERS

DRIVER = Path(__file__).with_name("fmi_me_fuzz_driver.py")
CI_BATCHES = 3  # of 50 sequences: the same sequences on every machine, however loaded
SLOW_SECONDS = 60.0
CASES = [pytest.param(name, version, id=f"{name}-fmi{version}") for version in (2, 3) for name in FMU_NAMES]


def _fuzz(path: Path, name: str, seconds: float, seed: int, batches: int) -> dict:
    command = [sys.executable, str(DRIVER), name, str(path), "--seed", str(seed), "--seconds", str(seconds),
               "--min-batches", str(batches)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=seconds + 600)
    lines = done.stdout.strip().splitlines()
    report = json.loads(lines[-1]) if lines and lines[-1].startswith("{") else {}
    return {**report, "returncode": done.returncode, "stderr": done.stderr[-3000:]}


def _fuzz_all(folder_of, seconds: float, seed: int, batches: int = 1) -> dict:
    folders = {version: folder_of(version) for version in (2, 3)}
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        futures = {(n, v): pool.submit(_fuzz, folders[v] / f"{n}.fmu", n, seconds, seed, batches)
                   for v in (2, 3) for n in FMU_NAMES}
        return {key: future.result() for key, future in futures.items()}


@pytest.fixture(scope="module")
def me_fuzz(native_flavour_dir):
    return _fuzz_all(native_flavour_dir, 0.0, seed=1, batches=CI_BATCHES)


def _check(report: dict, name: str, version: int, min_sequences: int) -> None:
    assert report["returncode"] == 0 and report.get("failure") is None, (report.get("failure"), report["stderr"])
    assert report["fmi"] == version and report["interface"] == "ModelExchange", report
    assert report["sequences"] >= min_sequences, report
    update = "NewDiscreteStates" if version == 2 else "UpdateDiscreteStates"
    for key, least in (("event_iterations", min_sequences // 2), ("events", min_sequences // 20),
                       ("refusals", min_sequences), ("resets", min_sequences), ("state_calls", min_sequences // 10),
                       ("refused_parameters", 1), ("restores", 1)):
        assert report.get(key, 0) >= least, (key, report)
    statuses = report["statuses"]
    for function in (update, "EnterContinuousTimeMode", "EnterEventMode", "SetTime", "CompletedIntegratorStep",
                     "get_derivatives", "get_states"):
        assert statuses.get(f"{function}:0", 0) > 0 and statuses.get(f"{function}:3", 0) > 0, (function, statuses)
    assert statuses.get("DoStep:0", 0) == 0 and statuses.get("DoStep:3", 0) > 0, statuses
    if name == "ServoPlant":
        assert statuses.get("SetContinuousStates:0", 0) > 0, statuses


@pytest.mark.parametrize("name, version", CASES)
def test_model_exchange_fuzzing_holds_the_properties(me_fuzz, name, version):
    report = me_fuzz[(name, version)]
    _check(report, name, version, min_sequences=100)
    print(f"{name} FMI {version} ME: {report['sequences']} sequences, {report['calls']} calls, "
          f"{report['event_iterations']} event iterations, {report['refusals']} refusals")


@pytest.mark.slow
def test_model_exchange_fuzzing_long(native_flavour_dir):
    reports = _fuzz_all(native_flavour_dir, SLOW_SECONDS, seed=1000)
    print(json.dumps({f"{n}-fmi{v}": {k: r[k] for k in ("sequences", "calls", "event_iterations", "refusals")}
                      for (n, v), r in reports.items()}, indent=1))
    for (name, version), report in reports.items():
        _check(report, name, version, min_sequences=2000)
