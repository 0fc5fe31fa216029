"""FMI call fuzzing of the native FMI 2.0 FMUs, with the native flavour's stricter statuses.

The same driver and properties as ``test_fuzz_fmi.py`` (one subprocess per FMU), with the driver's
``native`` profile (:data:`fmi_fuzz_model.PROFILES`): every refusal is exactly ``fmi2Error`` (never
``fmi2Discard``, except a status query the FMU cannot answer, and never ``fmi2Fatal``), puts the
instance into FMI's error state (a step is then refused, the values are those of before the call)
and ``fmi2SetFMUstate`` of an earlier state recovers from it; ``fmi2Terminated`` is never true
before ``fmi2Terminate``; ``fmi2LastSuccessfulTime`` is exact; corrupt FMU states are refused when
deserialized; none of PythonFMU's limitations remain.

The FMI 3.0 FMUs get a smaller driver of their own (``fmi3_fuzz_driver.py``, no twin; its
docstring lists the properties), with the same statuses: exactly ``fmi3Error`` for every refusal,
the error state after it, ``fmi3Reset`` out of it, and an FMU state that repeats a step bit for bit.
The clocked FMI 3.0 FMUs (``build --clocked``) go through the same driver's Event-Mode and clock
state machine (``ClockedFuzzer``), for a quarter of the time each (at least 100 sequences).

Every call the FMI 2.0 driver made is also written as a call script of the C host (``tests/native/host``,
``fmi_host --script``; see ``fmi_call_script.py``), with the statuses fmpy saw; when the host's
sources are in the checkout and a C compiler is on ``PATH``, the scripts are replayed there, in a
process with no Python, and every status must be the same.
"""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from hpdob_fmu.fmus import flavours
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES
from .test_fuzz_fmi import CI_SECONDS, SLOW_SECONDS, WORKERS, _check, _fuzz_all

ROOT = Path(__file__).resolve().parents[2]
HOST_SOURCES = ROOT / "tests" / "native" / "host"
sys.path.insert(0, str(HOST_SOURCES))
import host_helpers  # noqa: E402  (the C host's build and run helpers, tests/native/host)

pytestmark = pytest.mark.skipif(importlib.util.find_spec("hpdob_fmu.fmus.native") is None,
                                reason="the native flavour (hpdob_fmu.fmus.native) is not in this checkout")


@pytest.fixture(scope="module")
def native_fmu_paths(native_flavour_dir):
    """The five native FMI 2.0 FMUs (built once per session)."""
    dest = native_flavour_dir(2)
    return {name: dest / f"{name}.fmu" for name in FMU_NAMES}


def _scripts(folder: Path):
    return ["--script", str(folder / "{name}.script")]


@pytest.fixture(scope="module")
def native_fuzz(native_fmu_paths, tmp_path_factory):
    """``(folder of the call scripts, reports)`` of the CI fuzzing of the five native FMUs."""
    folder = tmp_path_factory.mktemp("native_fuzz")
    return folder, _fuzz_all(native_fmu_paths, folder, CI_SECONDS, seed=1, extra=_scripts(folder))


def _check_native(report: dict, min_sequences: int) -> None:
    _check(report, min_sequences)
    assert report["flavour"] == "native"
    statuses = report["statuses"]  # "function:status" -> count
    assert not [k for k in statuses if k.endswith(":4")], statuses  # never fmi2Fatal
    discards = [k for k in statuses if k.endswith(":2")]
    assert all(re.fullmatch(r"fmi2Get\w*Status:2", k) for k in discards), discards  # only unanswerable queries
    assert sum(n for k, n in statuses.items() if k.endswith(":3")) >= min_sequences // 5, statuses
    assert report["error_state_recoveries"] >= min_sequences // 5, report
    assert report["limitations"] == {}, report["limitations"]
    script = report["script"]
    assert script["sequences"] == report["sequences"] and script["calls"] > report["calls"], script
    assert script["cut_sequences"] <= report["sequences"] // 3, script  # most sequences replay whole


@pytest.mark.parametrize("name", FMU_NAMES)
def test_native_fuzzing_holds_the_stricter_properties(native_fuzz, name):
    _check_native(native_fuzz[1][name], min_sequences=100)


def _compiled_host(folder: Path, flags=("-O1",)) -> Path:
    if host_helpers.compiler() is None:
        pytest.skip("no C compiler: the scripts are not replayed in the C host")
    return host_helpers.compile_host(folder / "fmi_host", flags=flags)


def test_the_fuzzed_sequences_replay_in_the_c_host_with_the_same_statuses(native_fuzz, native_fmu_paths, tmp_path):
    folder, reports = native_fuzz
    host = _compiled_host(tmp_path)
    for name, fmu in native_fmu_paths.items():
        unpacked = tmp_path / name
        zipfile.ZipFile(fmu).extractall(unpacked)
        done = subprocess.run([str(host), "--script", str(folder / f"{name}.script"), "--quiet", str(unpacked)],
                              capture_output=True, text=True, timeout=600)
        summary = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""
        assert done.returncode == 0 and "status mismatches: 0" in summary, (name, summary, done.stderr[-2000:])
        replayed = int(re.search(r"calls: (\d+)", summary).group(1))
        assert replayed >= reports[name]["script"]["calls"], (name, summary, reports[name]["script"])


def test_the_fuzzed_sequences_replay_under_valgrind_with_no_finding(native_fuzz, native_fmu_paths, tmp_path):
    """Memcheck over the host and the FMU: no invalid access, no uninitialised value used, no leak."""
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed (Debian package valgrind)")
    folder, reports = native_fuzz
    host = _compiled_host(tmp_path)
    for name, fmu in native_fmu_paths.items():
        unpacked = tmp_path / name
        zipfile.ZipFile(fmu).extractall(unpacked)
        command = ["valgrind", "-q", "--error-exitcode=9", "--leak-check=full", "--errors-for-leak-kinds=definite",
                   str(host), "--script", str(folder / f"{name}.script"), "--quiet", str(unpacked)]
        done = subprocess.run(command, capture_output=True, text=True, timeout=1200)
        assert done.returncode == 0, (name, done.stderr[-3000:])
        assert "status mismatches: 0" in done.stdout, (name, done.stdout[-500:])


def test_the_fuzzed_sequences_replay_under_asan_and_ubsan_with_no_finding(native_fuzz, native_fmu_paths, tmp_path):
    """The same scripts, host and FMU binary (compiled from the FMU's own sources/) both built with
    AddressSanitizer + UBSan (no recovery): no finding, no status mismatch."""
    folder, reports = native_fuzz
    host = _compiled_host(tmp_path, flags=("-O1", *host_helpers.SANITIZE))
    for name, fmu in native_fmu_paths.items():
        unpacked = host_helpers.unpack(fmu, tmp_path / name)
        binary = host_helpers.compile_sanitized_binary(unpacked, tmp_path / f"{name}_asan.so")
        done = host_helpers.run_host(host, unpacked, ["--quiet", "--script", str(folder / f"{name}.script"),
                                                      "--binary", str(binary)],
                                     env=host_helpers.clean_env(**host_helpers.SANITIZER_ENV))
        output = done.stdout + done.stderr
        assert "AddressSanitizer" not in output and "runtime error:" not in output, (name, output[-3000:])
        assert done.returncode == 0 and "status mismatches: 0" in done.stdout, (name, output[-3000:])
        replayed = int(re.search(r"calls: (\d+)", done.stdout).group(1))
        assert replayed >= reports[name]["script"]["calls"], (name, done.stdout[-500:], reports[name]["script"])
        print(f"{name}: {replayed} fuzzed calls under ASan+UBSan, 0 findings")


FMI3_DRIVER = Path(__file__).with_name("fmi3_fuzz_driver.py")


def _fuzz_fmi3(name: str, path: Path, seconds: float, seed: int, min_batches: int = 1) -> dict:
    command = [sys.executable, str(FMI3_DRIVER), name, str(path), "--seed", str(seed), "--seconds", str(seconds),
               "--min-batches", str(min_batches)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=seconds + 600)
    lines = done.stdout.strip().splitlines()
    report = json.loads(lines[-1]) if lines and lines[-1].startswith("{") else {}
    return {**report, "returncode": done.returncode, "stderr": done.stderr[-3000:]}


@pytest.fixture(scope="module")
def fmi3_fuzz(native_flavour_dir):
    """The CI fuzzing of the five native FMI 3.0 FMUs (``fmi3_fuzz_driver.py``), one process each."""
    dest = native_flavour_dir(3)
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        futures = {n: pool.submit(_fuzz_fmi3, n, dest / f"{n}.fmu", CI_SECONDS, 1) for n in FMU_NAMES}
        return {n: f.result() for n, f in futures.items()}


def _check_fmi3(report: dict, min_sequences: int) -> None:
    assert report["returncode"] == 0 and report.get("failure") is None, (report.get("failure"), report["stderr"])
    assert report["sequences"] >= min_sequences, report
    for key, least in (("accepted_steps", min_sequences), ("refusals", min_sequences), ("resets", min_sequences),
                       ("state_calls", min_sequences), ("state_repeats", min_sequences // 50)):
        assert report.get(key, 0) >= least, (key, report)
    statuses = report["statuses"]
    assert not [k for k in statuses if k.endswith((":2", ":4"))], statuses  # no fmi3Discard, no fmi3Fatal


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmi3_fuzzing_holds_the_stricter_properties(fmi3_fuzz, name):
    _check_fmi3(fmi3_fuzz[name], min_sequences=50)


CLOCKED_FMUS = ("ConventionalDOb", "HPDOb1", "HPDOb2", "PDController")


@pytest.fixture(scope="module")
def clocked_fuzz(tmp_path_factory):
    """The CI fuzzing of the four clocked FMI 3.0 FMUs, one process each: a quarter of the others' time,
    but at least two batches (100 sequences) on a loaded machine."""
    from hpdob_fmu.fmus.native.fmu import build_native

    dest = tmp_path_factory.mktemp("native3_clocked_fuzz")
    build_native(dest, names=CLOCKED_FMUS, fmi_version=3, clocked=True)
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        futures = {n: pool.submit(_fuzz_fmi3, n, dest / f"{n}.fmu", CI_SECONDS / 4, 1, 2) for n in CLOCKED_FMUS}
        return {n: f.result() for n, f in futures.items()}


def _check_clocked(report: dict, min_sequences: int) -> None:
    assert report["returncode"] == 0 and report.get("failure") is None, (report.get("failure"), report["stderr"])
    assert report["clocked"] and report["sequences"] >= min_sequences, report
    for key, least in (("committed_ticks", min_sequences // 15), ("taken_ticks", min_sequences // 5),
                       ("refused_ticks", min_sequences // 50), ("accepted_steps", min_sequences // 50),
                       ("refusals", min_sequences * 2 // 3), ("resets", min_sequences * 2 // 3),
                       ("state_repeats", min_sequences // 50)):
        assert report.get(key, 0) >= least, (key, report)
    for function in ("fmi3EnterEventMode", "fmi3SetClock", "fmi3UpdateDiscreteStates", "fmi3EnterStepMode"):
        assert report["statuses"].get(f"{function}:0", 0) > 0, (function, report["statuses"])
    assert not [k for k in report["statuses"] if k.endswith((":2", ":4"))], report["statuses"]


@pytest.mark.parametrize("name", CLOCKED_FMUS)
def test_clocked_fmi3_fuzzing_holds_the_event_mode_properties(clocked_fuzz, name):
    _check_clocked(clocked_fuzz[name], min_sequences=100)


@pytest.mark.slow
def test_native_fuzzing_long(native_fmu_paths, tmp_path):
    reports = _fuzz_all(native_fmu_paths, tmp_path, SLOW_SECONDS, seed=1000, extra=_scripts(tmp_path))
    print(json.dumps({name: {k: v for k, v in r.items() if k not in ("statuses", "refusal_examples", "stderr")}
                      for name, r in reports.items()}, indent=1))
    for report in reports.values():
        _check_native(report, min_sequences=2000)
    dest = flavours.build("native3", tmp_path / "native3")
    fmi3 = {n: _fuzz_fmi3(n, dest / f"{n}.fmu", SLOW_SECONDS / 3, 1000) for n in FMU_NAMES}
    print(json.dumps({n: {k: v for k, v in r.items() if k not in ("statuses", "stderr")} for n, r in fmi3.items()},
                     indent=1))
    for report in fmi3.values():
        _check_fmi3(report, min_sequences=500)
    clocked = tmp_path / "native3-clocked"
    flavours.build("native3-clocked", clocked)
    reports = {n: _fuzz_fmi3(n, clocked / f"{n}.fmu", SLOW_SECONDS / 3, 1000) for n in CLOCKED_FMUS}
    for report in reports.values():
        _check_clocked(report, min_sequences=500)
