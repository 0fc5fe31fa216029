"""API misuse: random FMI 2.0 call sequences on every FMU, and the findings pinned.

The fuzzing runs :mod:`fmi_fuzz_driver` (Hypothesis, fixed seeds, bounded in wall-clock time) in one
subprocess per FMU, at most one per core, because a crash of the FMU would kill pytest; each
subprocess must exit cleanly and report that every property held (the driver's docstring lists
them).  The CI variant fuzzes each FMU for :data:`CI_SECONDS`; the ``slow`` variant for
:data:`SLOW_SECONDS` from other seeds.

The deterministic tests below pin what the fuzzer found (each failed before its fix in
``fmu_src/plumbing.py``), and :func:`test_pythonfmu_limitation` documents, as strict expected
failures, what PythonFMU 0.7.0's C++ layer does before any Python code runs and the slaves therefore
cannot fix.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from fmu_helpers import FMI_DISCARD, FMI_FATAL, FMI_OK, TS
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES
from .reliability_helpers import HERE

DRIVER = HERE / "fmi_fuzz_driver.py"
CI_SECONDS = 8.0
SLOW_SECONDS = 150.0
WORKERS = max(1, min(len(FMU_NAMES), os.cpu_count() or 1))


def _fuzz(name: str, path: Path, seconds: float, seed: int, trace: Path, extra=()) -> dict:
    """Run the driver on one FMU; its report, with the exit code and the end of the call trace
    (``extra``: more driver arguments, ``{name}`` replaced by the FMU's name)."""
    command = [sys.executable, str(DRIVER), name, str(path), "--seed", str(seed), "--seconds", str(seconds),
               "--trace", str(trace)] + [a.format(name=name) for a in extra]
    result = subprocess.run(command, capture_output=True, text=True, timeout=seconds + 600)
    lines = result.stdout.strip().splitlines()
    try:
        report = json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        report = {}
    tail = trace.read_text().splitlines()[-15:] if trace.exists() else []
    return {**report, "returncode": result.returncode, "stderr": result.stderr[-3000:], "trace_tail": tail}


def _fuzz_all(fmu_paths, tmp_path: Path, seconds: float, seed: int, extra=()) -> dict:
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        futures = {name: pool.submit(_fuzz, name, path, seconds, seed, tmp_path / f"{name}.trace", extra)
                   for name, path in fmu_paths.items()}
        return {name: future.result() for name, future in futures.items()}


@pytest.fixture(scope="module")
def fuzz_reports(fmu_paths, tmp_path_factory):
    """The CI fuzzing of all five FMUs, run once for the module (in parallel, one core each)."""
    return _fuzz_all(fmu_paths, tmp_path_factory.mktemp("fuzz"), CI_SECONDS, seed=1)


def _check(report: dict, min_sequences: int) -> None:
    crashed = report["returncode"] != 0 and not report.get("failure")
    assert not crashed, (f"the fuzz driver died (exit {report['returncode']}); last calls:\n"
                         + "\n".join(report["trace_tail"]) + "\n" + report["stderr"])
    assert report.get("failure") is None, report["failure"]
    assert report["returncode"] == 0
    # the run explored: deep sequences, every kind of misuse, accepted steps, states, resets
    assert report["sequences"] >= min_sequences, report
    for key, least in (("accepted_steps", min_sequences // 10), ("refused_steps", min_sequences // 10),
                       ("forbidden_calls", min_sequences // 10), ("bad_values", min_sequences // 5),
                       ("resets", min_sequences // 20), ("state_calls", min_sequences // 5),
                       ("comparisons", min_sequences)):
        assert report.get(key, 0) >= least, (key, report)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fuzzed_call_sequences_hold_every_property(fuzz_reports, name):
    _check(fuzz_reports[name], min_sequences=100)


@pytest.mark.slow
def test_fuzzed_call_sequences_hold_every_property_long(fmu_paths, tmp_path):
    reports = _fuzz_all(fmu_paths, tmp_path, SLOW_SECONDS, seed=1000)
    print(json.dumps({name: {k: v for k, v in r.items() if k not in ("statuses", "refusal_examples", "stderr")}
                      for name, r in reports.items()}, indent=1))
    for report in reports.values():
        _check(report, min_sequences=2000)


# -- what the fuzzer found, pinned -----------------------------------------------------------------------


def _initialized(fmu, **kwargs):
    assert fmu.initialize(**kwargs) == FMI_OK, fmu.messages()
    return fmu


def _inputs(fmu):
    return {v.name: 0.1 for v in fmu.description.modelVariables if v.causality == "input"}


FORBIDDEN = {  # call -> (how to reach the state, the call, the state named in the message)
    "setupExperiment-after-init": (_initialized, lambda f: f.call("setupExperiment", None, 0.0), "stepComplete"),
    "enterInitializationMode-twice": (lambda f: (f.fmu.setupExperiment(startTime=0.0), f.fmu.enterInitializationMode()),
                                      lambda f: f.call("enterInitializationMode"), "initializationMode"),
    "exitInitializationMode-without-enter": (lambda f: f.fmu.setupExperiment(startTime=0.0),
                                             lambda f: f.call("exitInitializationMode"), "instantiated"),
    "exitInitializationMode-twice": (_initialized, lambda f: f.call("exitInitializationMode"), "stepComplete"),
    "terminate-before-init": (lambda f: None, lambda f: f.call("terminate"), "instantiated"),
    "terminate-twice": (lambda f: (_initialized(f), f.fmu.terminate()), lambda f: f.call("terminate"), "terminated"),
    "getReal-before-init": (lambda f: None, lambda f: f.call("getReal", [0]), "instantiated"),
    "getInteger-before-init": (lambda f: None, lambda f: f.call("getInteger", []), "instantiated"),
    "setReal-after-terminate": (lambda f: (_initialized(f), f.fmu.terminate()),
                                lambda f: f.call("setReal", [f.variables[min(_inputs(f))].valueReference], [0.2]),
                                "terminated"),
    "doStep-after-terminate": (lambda f: (_initialized(f), f.fmu.terminate()),
                               lambda f: f.call("doStep", 0.0, TS), "terminated"),
    "doStep-before-init": (lambda f: None, lambda f: f.call("doStep", 0.0, TS), "instantiated"),
}


@pytest.mark.parametrize("name", ["HPDOb2", "ServoPlant", "PDController"])
@pytest.mark.parametrize("case", list(FORBIDDEN), ids=list(FORBIDDEN))
def test_call_the_state_machine_forbids_is_refused_naming_call_and_state(open_fmu, name, case):
    reach, call, state = FORBIDDEN[case]
    fmu = open_fmu(name)
    reach(fmu)
    status = call(fmu)
    assert status in (FMI_DISCARD if case.startswith("doStep") else FMI_FATAL,), (status, fmu.messages())
    assert f"state {state}" in fmu.logs[-1][2], fmu.messages()


@pytest.mark.parametrize("name", ["HPDOb1", "ServoPlant"])
def test_refused_step_then_terminate_and_state_restore_follow_the_state_machine(open_fmu, name):
    fmu = _initialized(open_fmu(name))
    assert fmu.step(0.0, TS, **_inputs(fmu)) == FMI_OK
    state = fmu.fmu.getFMUstate()
    assert fmu.step(5 * TS, TS) == FMI_DISCARD  # refused: stays in stepComplete, may retry
    assert fmu.step(TS, TS) == FMI_OK
    fmu.fmu.terminate()
    assert fmu.step(2 * TS, TS) == FMI_DISCARD and "state terminated" in fmu.logs[-1][2]
    fmu.fmu.setFMUstate(state)  # the FMU state includes the FMI state: back in stepComplete after step 0
    assert fmu.step(TS, TS) == FMI_OK
    fmu.fmu.freeFMUstate(state)


@pytest.mark.parametrize("start, stop", [(math.nan, None), (math.inf, None), (0.0, -1.0), (0.0, math.nan)],
                         ids=["nan-start", "inf-start", "stop-before-start", "nan-stop"])
def test_setup_experiment_with_invalid_times_is_refused(open_fmu, start, stop):
    fmu = open_fmu("HPDOb1")
    assert fmu.call("setupExperiment", None, start, stop) == FMI_FATAL
    assert "fmi2SetupExperiment(startTime" in fmu.logs[-1][2]


@pytest.mark.parametrize("name, h", [("ConventionalDOb", TS), ("PDController", TS), ("ServoPlant", 1e-3)])
def test_step_past_the_stop_time_is_refused(open_fmu, name, h):
    fmu = open_fmu(name)
    fmu.fmu.setupExperiment(startTime=0.5, stopTime=0.5 + 3 * h)
    fmu.fmu.enterInitializationMode()
    assert fmu.call("exitInitializationMode") == FMI_OK
    for k in range(3):
        assert fmu.step(0.5 + k * h, h) == FMI_OK, fmu.messages()
    assert fmu.step(0.5 + 3 * h, h) == FMI_DISCARD
    assert "would pass the stop time 0.5" in fmu.logs[-1][2]


@pytest.mark.parametrize("t0", [100.0, 1e4])
def test_plant_refuses_a_skipped_step_late_in_a_run(open_fmu, t0):
    """With a tolerance relative to t, the plant took a skipped 1e-4 s step at t = 100 s silently."""
    fmu = open_fmu("ServoPlant")
    assert fmu.initialize(start_time=t0) == FMI_OK
    assert fmu.step(t0, TS, u=1.0) == FMI_OK
    assert fmu.step(t0 + 2 * TS, TS, u=1.0) == FMI_DISCARD  # a step skipped
    assert "does not continue the last step" in fmu.logs[-1][2]
    assert fmu.step(t0 + TS, TS, u=1.0) == FMI_OK


@pytest.mark.parametrize("t", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
def test_fixed_step_refuses_a_non_finite_time_saying_what_it_expected(open_fmu, t):
    fmu = _initialized(open_fmu("HPDOb2"))
    assert fmu.step(t, TS) == FMI_DISCARD
    message = fmu.logs[-1][2]
    assert "expected sample 0 at t = 0.0 s" in message and "internal error" not in message


CRASH_PROBE = textwrap.dedent("""
    import ctypes, gc, sys
    from fmpy.fmi2 import FMU2Slave
    guid, directory, name, function = sys.argv[1:5]
    for i in range(30):
        fmu = FMU2Slave(guid=guid, unzipDirectory=directory, modelIdentifier=name, instanceName=f"probe{i}")
        fmu.instantiate()
        f, c = fmu._functions, fmu.component
        f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0)
        f["fmi2EnterInitializationMode"](c)
        f["fmi2ExitInitializationMode"](c)
        vr = (ctypes.c_uint * 1)(999)
        kind = {"fmi2GetReal": ctypes.c_double, "fmi2GetInteger": ctypes.c_int, "fmi2GetBoolean": ctypes.c_int,
                "fmi2GetString": ctypes.c_char_p, "fmi2SetReal": ctypes.c_double, "fmi2SetInteger": ctypes.c_int,
                "fmi2SetBoolean": ctypes.c_int, "fmi2SetString": ctypes.c_char_p}[function]
        values = (kind * 1)(b"x") if kind is ctypes.c_char_p else (kind * 1)()
        assert f[function](c, vr, 1, values) == 4
        fmu.freeInstance()
        gc.collect()
    print("SURVIVED")
""")


@pytest.mark.parametrize("function", ["fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString",
                                      "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"])
def test_a_bad_value_reference_in_any_getter_or_setter_does_not_crash_the_host(unpacked, function):
    """fmi2GetInteger/Boolean/String with an unknown reference crashed the host (SIGSEGV) within a few
    instances: PythonFMU 0.7.0's error handler drops references the plumbing must compensate."""
    md, directory = unpacked["HPDOb1"]
    result = subprocess.run([sys.executable, "-c", CRASH_PROBE, md.guid, directory, "HPDOb1", function],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "SURVIVED" in result.stdout, (result.returncode, result.stderr[-2000:])


# -- PythonFMU 0.7.0's C++ layer, before any Python code runs --------------------------------------------

LIMITATION_PROBE = textwrap.dedent("""
    import ctypes, gc, sys
    from pathlib import Path
    from fmpy import calloc, free
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    guid, directory, name, case = sys.argv[1:5]
    holder = FMU2Slave(guid=guid, unzipDirectory=directory, modelIdentifier=name)
    f = holder._functions
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda *args: None)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    resources = Path(directory, "resources").as_uri().encode()
    arguments = {"instance": [b"probe", 1, guid.encode(), resources],
                 "wrong-guid": [b"probe", 1, b"{00000000-0000-0000-0000-000000000000}", resources],
                 "model-exchange": [b"probe", 0, guid.encode(), resources],
                 "no-resources": [b"probe", 1, guid.encode(), b"file:///nonexistent"],
                 "null-name": [None, 1, guid.encode(), resources],
                 "non-utf8-name": [b"\\xff\\xfe", 1, guid.encode(), resources],
                 "non-utf8-string": [b"probe", 1, guid.encode(), resources]}[case]
    refused = 0
    for i in range(20):
        c = f["fmi2Instantiate"](*arguments, ctypes.byref(callbacks), 0, 0)
        if not c:
            refused += 1
            continue
        if case == "non-utf8-string":
            f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0)
            f["fmi2EnterInitializationMode"](c)
            f["fmi2ExitInitializationMode"](c)
            status = f["fmi2SetString"](c, (ctypes.c_uint * 1)(0), 1, (ctypes.c_char_p * 1)(b"\\xff"))
            refused += status > 1
        f["fmi2FreeInstance"](c)
        gc.collect()
    print("REFUSED", refused)
""")

LIMITATIONS = {  # case -> what PythonFMU 0.7.0 does
    "wrong-guid": "fmi2Instantiate ignores the GUID: an FMU of another build is not refused",
    "model-exchange": "fmi2Instantiate accepts fmi2ModelExchange for a Co-Simulation-only FMU",
    "no-resources": "fmi2Instantiate with a resource location that holds no FMU resources: SIGSEGV",
    "null-name": "fmi2Instantiate with a NULL instance name: std::logic_error, abort",
    "non-utf8-name": "fmi2Instantiate with an instance name that is not UTF-8: SIGSEGV",
    "non-utf8-string": "fmi2SetString with a value that is not UTF-8: the error handler drops references "
                       "before the slave runs; SIGSEGV a few instances later",
}


def test_limitation_probe_accepts_a_valid_instance(unpacked):
    md, directory = unpacked["HPDOb1"]
    result = subprocess.run([sys.executable, "-c", LIMITATION_PROBE, md.guid, directory, "HPDOb1", "instance"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "REFUSED 0" in result.stdout, result.stderr[-2000:]


@pytest.mark.xfail(strict=True, reason="PythonFMU 0.7.0's C++ layer (see LIMITATIONS and docs/reliability.md)")
@pytest.mark.parametrize("case", list(LIMITATIONS), ids=list(LIMITATIONS))
def test_pythonfmu_limitation(unpacked, case):
    """The FMU should refuse each of these and survive; PythonFMU's C++ layer handles them itself."""
    md, directory = unpacked["HPDOb1"]
    result = subprocess.run([sys.executable, "-c", LIMITATION_PROBE, md.guid, directory, "HPDOb1", case],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "REFUSED 20" in result.stdout, LIMITATIONS[case]


def test_fuzz_driver_models_the_declared_variables(unpacked):
    """The driver's state machine and bounds come from the declarations, which match the FMUs."""
    from hpdob_fmu.core import fmu_variables

    for name, (md, _) in unpacked.items():
        declared = [(v.name, v.causality, v.type) for v in fmu_variables.FMUS[name].variables]
        assert [(v.name, v.causality, v.type) for v in md.modelVariables] == declared
