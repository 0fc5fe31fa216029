"""Statuses of the native FMUs as the standard means them: a bad parameter or a refused step is
Error with the reason in the log (the Python flavour's wording), the instance keeps the last good
step, the error state allows what the standard allows, and Reset or a stored state recovers;
fmi2Terminated is never reported; arguments and the call sequence are checked."""

import ctypes

import pytest
from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

from native_helpers import FMI_ERROR, FMI_OK, VERSIONS
from hpdob_fmu.core import fmu_variables
from hpdob_fmu.core.errors import ParameterError

TS = fmu_variables.variable("HPDOb1", "Ts").start
BAD_PARAMETERS = [("HPDOb1", "g_o", 2.5), ("ConventionalDOb", "Jn", -1.0), ("ServoPlant", "n_substeps", 0),
                  ("ServoPlant", "coulomb_velocity", 0.0), ("PDController", "blend_time", float("inf")),
                  ("HPDOb2", "Ts", float("nan"))]


def python_message(fmu: str, name: str, value) -> str:
    """The PythonFMU flavour's text for a bad parameter (fmu_variables.check_parameter)."""
    with pytest.raises(ParameterError) as error:
        fmu_variables.check_parameter(fmu_variables.variable(fmu, name), value)
    return str(error.value)


def run_steps(fmu, n, h=TS, start=0, **inputs):
    for k in range(start, start + n):
        assert fmu.step(k * h, h, **inputs) == FMI_OK, fmu.messages()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("fmu_name,name,value", BAD_PARAMETERS, ids=[f"{f}.{n}" for f, n, _ in BAD_PARAMETERS])
def test_bad_parameter_is_error_with_the_python_message_and_reset_recovers(open_native, version, fmu_name, name,
                                                                         value):
    fmu = open_native(version, fmu_name)
    assert fmu.initialize(**{name: value}) == FMI_ERROR
    expected = (f"{fmu_name} '{fmu.instance_name}': {python_message(fmu_name, name, value)} "
                f"(fmi{version}ExitInitializationMode)")
    assert expected in fmu.messages()
    assert fmu.logs[-1][:2] == (FMI_ERROR, "logStatusError")
    assert fmu.call("doStep", 0.0, TS) == FMI_ERROR  # the error state forbids stepping
    assert fmu.call("reset") == FMI_OK
    assert fmu.initialize() == FMI_OK, fmu.messages()
    run_steps(fmu, 2, h=TS if fmu_name != "ServoPlant" else 1e-3)


@pytest.mark.parametrize("version", VERSIONS)
def test_overflowing_parameters_are_refused(open_native, version):
    fmu = open_native(version, "ConventionalDOb")
    assert fmu.initialize(Ts=1e300) == FMI_ERROR
    assert "Ts = 1e+300" in fmu.messages() and "non-finite coefficients" in fmu.messages()


def _refusals(name):
    """(description, step arguments, message fragment) of steps a fresh instance at sample 3 must refuse."""
    if name == "ServoPlant":
        return [("gap", (0.01, 1e-3), "does not continue the last step"), ("zero step", (3e-3, 0.0), "must be finite"),
                ("past stop", (3e-3, 1.0), "would pass the stop time 0.5 s"),
                ("nan input", (3e-3, 1e-3, {"u": float("nan")}), "input u = nan is not finite")]
    return [("wrong step", (3 * TS, 2 * TS), "is not the sampling period"),
            ("skipped", (5 * TS, TS), "expected sample 3"), ("repeated", (2 * TS, TS), "expected sample 3"),
            ("past stop", None, "would pass the stop time"),
            ("nan input", (3 * TS, TS, {"q": float("nan")}), "input q = nan is not finite")]


CASES = [(v, n, r) for v in VERSIONS for n in ("HPDOb2", "ServoPlant") for r in _refusals(n)]


@pytest.mark.parametrize("version,name,refusal", CASES, ids=[f"fmi{v}-{n}-{r[0]}" for v, n, r in CASES])
def test_refused_step_is_error_and_keeps_the_last_good_step(open_native, version, name, refusal):
    what, args, fragment = refusal
    h = 1e-3 if name == "ServoPlant" else TS
    stop = 0.5 if name == "ServoPlant" else 3 * TS if what == "past stop" else 1.0
    fmu = open_native(version, name)
    inputs = {"u": 0.5} if name == "ServoPlant" else {"q": 0.1, "qd": 0.2, "u": 0.3}
    assert fmu.initialize(stop_time=stop, **inputs) == FMI_OK
    run_steps(fmu, 3, h=h)
    kept = fmu.outputs()
    saved = fmu.fmu.getFMUstate() if version == 2 else fmu.fmu.getFMUState()
    if args is None:
        args = (3 * TS, TS)  # sample 3 would end after the stop time 3 Ts
    t, step, extra = args[0], args[1], (args[2] if len(args) > 2 else {})
    assert fmu.step(t, step, **extra) == FMI_ERROR
    assert fragment in fmu.messages() and "refused, state unchanged" in fmu.messages()
    assert fmu.outputs() == kept
    if version == 2:
        assert not fmu.fmu.getBooleanStatus(fmi2Terminated)
        assert fmu.fmu.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(3 * h, rel=1e-12)
    assert fmu.call("doStep", 3 * h, h) == FMI_ERROR  # error state: no stepping until recovered
    assert fmu.call("setFMUstate" if version == 2 else "setFMUState", saved) == FMI_OK
    if what != "past stop":
        fmu.set(**inputs)
        assert fmu.call("doStep", 3 * h, h) == FMI_OK, fmu.messages()


def test_fmi3_do_step_reports_no_termination_after_a_refusal(open_native):
    fmu = open_native(3, "HPDOb1")
    assert fmu.initialize() == FMI_OK
    run_steps(fmu, 2)
    status = fmu.fmu.dll.fmi3DoStep
    flags = [ctypes.c_bool(True) for _ in range(3)]
    last = ctypes.c_double(-1.0)
    assert status(fmu.fmu.component, ctypes.c_double(5 * TS), ctypes.c_double(TS), ctypes.c_bool(True),
                  *[ctypes.byref(f) for f in flags], ctypes.byref(last)) == FMI_ERROR
    assert [f.value for f in flags] == [False, False, False]
    assert last.value == pytest.approx(2 * TS, rel=1e-12)


@pytest.mark.parametrize("version", VERSIONS)
def test_call_sequence_and_arguments_are_checked(open_native, version):
    fmu = open_native(version, "PDController")
    if version == 2:  # fmi2GetReal is not allowed before initialisation mode
        assert fmu.call("getReal", [fmu.variables["u"].valueReference]) == FMI_ERROR
        assert "not allowed in state instantiated" in fmu.messages()
        assert fmu.call("reset") == FMI_OK
    assert fmu.call("doStep", 0.0, TS) == FMI_ERROR
    assert fmu.call("reset") == FMI_OK
    assert fmu.initialize() == FMI_OK
    kp, u = fmu.variables["Kp"].valueReference, fmu.variables["u"].valueReference
    real = "Real" if version == 2 else "Float64"
    checks = [
        (f"set{real}", [kp], [1.0], "Kp (parameter) cannot be set now"),
        (f"set{real}", [u], [1.0], "u (output) cannot be set now"),
        (f"get{real}", [999], None, "unknown value reference 999"),
        ("getInteger" if version == 2 else "getInt32", [kp], None, "a Real variable, not Integer"),
    ]
    for method, vrs, values, fragment in checks:
        args = (vrs,) if values is None else (vrs, values)
        assert fmu.call(method, *args) == FMI_ERROR, method
        assert fragment in fmu.logs[-1][2]
        assert fmu.call("reset") == FMI_OK and fmu.initialize() == FMI_OK


@pytest.mark.parametrize("version", VERSIONS)
def test_null_instance_and_null_arrays_are_errors(open_native, version):
    fmu = open_native(version, "HPDOb1")
    dll = fmu.fmu.dll
    prefix = f"fmi{version}"
    flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
    out = [ctypes.byref(f) for f in flags] if version == 3 else []
    assert getattr(dll, f"{prefix}DoStep")(None, ctypes.c_double(0.0), ctypes.c_double(TS), 1, *out) == FMI_ERROR
    assert getattr(dll, f"{prefix}Reset")(None) == FMI_ERROR
    assert fmu.initialize() == FMI_OK
    getter = getattr(dll, f"{prefix}GetReal" if version == 2 else "fmi3GetFloat64")
    args = (fmu.fmu.component, None, ctypes.c_size_t(1), None) + ((ctypes.c_size_t(1),) if version == 3 else ())
    assert getter(*args) == FMI_ERROR and "must not be NULL" in fmu.messages()


def test_fmi3_nvalues_mismatch_is_an_error(open_native):
    fmu = open_native(3, "HPDOb1")
    assert fmu.initialize() == FMI_OK
    vr = (ctypes.c_uint32 * 1)(fmu.variables["tau_hat"].valueReference)
    out = (ctypes.c_double * 2)()
    assert fmu.fmu.dll.fmi3GetFloat64(fmu.fmu.component, vr, ctypes.c_size_t(1), out, ctypes.c_size_t(2)) == FMI_ERROR
    assert "nValues = 2 but nValueReferences = 1" in fmu.messages()


@pytest.mark.parametrize("version", VERSIONS)
def test_debug_logging_categories(open_native, version):
    fmu = open_native(version, "HPDOb1")
    assert fmu.call("setDebugLogging", True, ["logStatusError"]) == FMI_OK
    assert fmu.call("setDebugLogging", True, ["noSuchCategory"]) == FMI_ERROR
    assert "unknown log category" in fmu.messages()
    assert fmu.call("reset") == FMI_OK
    assert fmu.call("setDebugLogging", False, ["logStatusError"]) == FMI_OK
    logged = len(fmu.logs)
    assert fmu.initialize(g_o=5.0) == FMI_ERROR
    assert len(fmu.logs) == logged  # errors switched off: nothing logged


FORBIDDEN = {  # (FMI version, calls that bring the instance into a state, the call that state forbids)
    "enter init twice": (2, [("setupExperiment",), ("enterInitializationMode",)], ("enterInitializationMode",)),
    "setup after init": (2, [("enterInitializationMode",)], ("setupExperiment",)),
    "terminate before init": (2, [], ("terminate",)),
    "step after terminate": (2, [("enterInitializationMode",), ("exitInitializationMode",), ("terminate",)],
                             ("doStep", 0.0, TS)),
    "cancel step": (2, [("enterInitializationMode",), ("exitInitializationMode",)], ("cancelStep",)),
    "fmi3 enter init twice": (3, [("enterInitializationMode",)], ("enterInitializationMode",)),
    "fmi3 exit before enter": (3, [], ("exitInitializationMode",)),
    "fmi3 event mode": (3, [("enterInitializationMode",), ("exitInitializationMode",)], ("enterEventMode",)),
}


@pytest.mark.parametrize("case", FORBIDDEN, ids=list(FORBIDDEN))
def test_state_machine_forbids_calls_outside_their_states(open_native, case):
    version, prelude, call = FORBIDDEN[case]
    fmu = open_native(version, "HPDOb1")
    for step in prelude:
        assert fmu.call(*step) == FMI_OK, (step, fmu.messages())
    assert fmu.call(*call) == FMI_ERROR
    assert "not allowed in state" in fmu.messages() or "not provided" in fmu.messages()
    assert fmu.call("reset") == FMI_OK and fmu.initialize() == FMI_OK  # Reset recovers from the error
