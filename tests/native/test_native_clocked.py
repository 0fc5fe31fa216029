"""The clocked native FMI 3.0 FMUs (``build --native --fmi-version 3 --clocked``): their model
descriptions, the Event-Mode protocol of fmu_src/native/fmi/README.md, Scheduled Execution, and
every output of tick k (or activation k) bit-identical to the native FMI 2.0 FMU's output after
its doStep from t_k."""

from __future__ import annotations

import ctypes
import math
import random
import struct
import xml.etree.ElementTree as ET
import zipfile

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3ScheduledExecution, FMU3Slave, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from native_helpers import FMI_ERROR, FMI_OK, Clocked3, Instance2
from hpdob_fmu import cli
from hpdob_fmu.core.fmu_variables import FMUS
from hpdob_fmu.core.parameters import DEFAULTS
from hpdob_fmu.fmus import flavours

CLOCKED = ("ConventionalDOb", "HPDOb1", "HPDOb2", "PDController")
TS = DEFAULTS["Ts"]
# the interface the clocked master relies on, written out: output -> the inputs it reads within a tick
FEEDTHROUGH = {
    "ConventionalDOb": {"tau_hat": {"q", "qd", "u"}},
    "HPDOb1": {"tau_hat": {"q", "qd", "u"}, "tau_hat_p": {"q", "qd", "u"}, "delta_hat": {"q", "qd", "u"}},
    "HPDOb2": {"tau_hat": {"q", "qd", "u"}, "tau_hat_p": {"q", "qd", "u"}, "delta_hat": {"q", "qd", "u"}},
    "PDController": {"u": {"q", "qd", "tau_hat"}, "q_ref": set(), "qd_ref": set()},
}


@pytest.fixture(scope="module")
def clocked_unpacked(clocked_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("clocked_unpacked")
    return {name: (read_model_description(str(clocked_dir / f"{name}.fmu")),
                   extract(str(clocked_dir / f"{name}.fmu"), unzipdir=str(root / name))) for name in FMUS}


@pytest.fixture
def open_clocked(clocked_unpacked):
    instances = []

    def factory(name):
        instances.append(Clocked3(name, clocked_unpacked))
        return instances[-1]

    yield factory
    for instance in instances:
        instance.free()


def _xml(path):
    with zipfile.ZipFile(path) as fmu:
        return ET.fromstring(fmu.read("modelDescription.xml"))


def _bits(values):
    return [struct.pack("<d", x) for x in values]


@pytest.mark.parametrize("name", CLOCKED)
def test_clocked_description_declares_one_constant_input_clock_and_the_feedthrough(clocked_dir, native_paths, name):
    clocked, plain = _xml(clocked_dir / f"{name}.fmu"), _xml(native_paths[3][name])
    assert clocked.find("CoSimulation").get("hasEventMode") == "true"
    assert plain.find("CoSimulation").get("hasEventMode") == "false"
    assert clocked.get("instantiationToken") != plain.get("instantiationToken")
    variables = list(clocked.find("ModelVariables"))
    clocks = [v for v in variables if v.tag == "Clock"]
    assert len(clocks) == 1
    tick = clocks[0]
    n = len(FMUS[name].variables)
    assert (tick.get("name"), tick.get("valueReference"), tick.get("causality"), tick.get("intervalVariability"),
            float(tick.get("intervalDecimal"))) == ("tick", str(n + 1), "input", "constant", TS)
    # the same names and value references as the unclocked FMI 3.0 FMU, then the clock
    assert [(v.get("name"), v.get("valueReference")) for v in variables[:-1]] == [
        (v.get("name"), v.get("valueReference")) for v in plain.find("ModelVariables")]
    vr = {v.get("name"): v.get("valueReference") for v in variables}
    for v in variables[:-1]:
        if v.get("causality") in ("input", "output"):
            assert (v.get("clocks"), v.get("variability")) == (vr["tick"], "discrete"), v.attrib
        else:
            assert v.get("clocks") is None, v.attrib
    structure = clocked.find("ModelStructure")
    names = {value: key for key, value in vr.items()}
    declared = {names[o.get("valueReference")]: o.get("dependencies").split() for o in structure.iter("Output")}
    assert {out: set(names[d] for d in deps) for out, deps in declared.items()} == {
        out: inputs | {"tick"} for out, inputs in FEEDTHROUGH[name].items()}
    assert structure.find("InitialUnknown") is None


def test_clocked_set_validates_keeps_the_plant_unclocked_and_is_its_own_flavour(clocked_dir, native_paths):
    for name in FMUS:
        assert validate_fmu(str(clocked_dir / f"{name}.fmu")) == [], name
    assert _xml(clocked_dir / "ServoPlant.fmu").get("instantiationToken") == \
        _xml(native_paths[3]["ServoPlant"]).get("instantiationToken")
    assert flavours.detect(clocked_dir) == "native3-clocked"
    assert flavours.parse("native3-clocked,native2") == ["native3-clocked", "native2"]
    assert "native3-clocked" not in flavours.parse("all")  # no unclocked master runs it


def test_clocked_needs_fmi3_and_the_native_flavour_on_the_command_line(tmp_path, capsys):
    for extra, message in ((["--native"], "--clocked needs --fmi-version 3"), ([], "apply to the native flavour")):
        assert cli.main(["build", "--dest", str(tmp_path), "--clocked", *extra, "HPDOb1"]) != 0
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not list(tmp_path.iterdir())


def _random_inputs(name, rng):
    inputs = ("q", "qd", "tau_hat") if name == "PDController" else ("q", "qd", "u")
    return {n: rng.uniform(-2.0, 2.0) for n in inputs}


@pytest.mark.parametrize("name", CLOCKED)
def test_every_tick_equals_the_fmi2_doStep_bit_for_bit(open_clocked, open_native, name):
    """500 samples with random inputs (regulation and, for the controller, tracking after t_track)."""
    clocked, fmi2 = open_clocked(name), open_native(2, name)
    parameters = {"t_track": 0.02} if name == "PDController" else {}
    assert clocked.initialize(stop_time=0.05, **parameters) == FMI_OK, clocked.messages()
    assert fmi2.initialize(stop_time=0.05, **parameters) == FMI_OK
    assert _bits(clocked.outputs()) == _bits(fmi2.outputs())  # the preview before sample 0
    rng = random.Random(name)
    for k in range(500):
        inputs = _random_inputs(name, rng)
        assert fmi2.step(k * TS, TS, **inputs) == FMI_OK
        assert _bits(clocked.tick(k, TS, **inputs)) == _bits(fmi2.outputs()), k
    assert _bits(clocked.outputs()) == _bits(fmi2.outputs())  # in Step Mode: the last tick's values


def test_inputs_set_after_the_activation_are_taken_and_an_inactive_clock_keeps_the_last_tick(open_clocked,
                                                                                               open_native):
    clocked, fmi2 = open_clocked("HPDOb2"), open_native(2, "HPDOb2")
    assert clocked.initialize() == FMI_OK and fmi2.initialize() == FMI_OK
    clocked.tick(0, TS, q=0.1, qd=1.0, u=0.5)
    fmi2.step(0.0, TS, q=0.1, qd=1.0, u=0.5)
    committed = clocked.outputs()
    assert clocked.call("enterEventMode") == FMI_OK
    clocked.set(q=0.2, qd=-1.0, u=0.25)
    assert _bits(clocked.outputs()) == _bits(committed)  # inputs set, clock not active: sample 0's values
    assert clocked.activate(q=0.3) == FMI_OK
    first = clocked.outputs()
    clocked.set(q=0.2)  # after the activation: the sample is taken again with this input
    assert fmi2.step(TS, TS, q=0.2, qd=-1.0, u=0.25) == FMI_OK
    assert _bits(clocked.outputs()) == _bits(fmi2.outputs()) != _bits(first)
    assert clocked.call("updateDiscreteStates") == FMI_OK
    assert _bits(clocked.outputs()) == _bits(fmi2.outputs())


def _refused(instance, method, *args, expected=()):
    status = instance.call(method, *args)
    assert status == FMI_ERROR, (method, status)
    for text in expected:
        assert text in instance.messages(), (text, instance.messages())
    assert instance.call("doStep", 0.0, TS) == FMI_ERROR  # the error state
    assert instance.call("reset") == FMI_OK


def test_off_grid_skipped_and_repeated_ticks_are_refused_with_the_tick_expected(open_clocked):
    fmu = open_clocked("HPDOb1")
    assert fmu.initialize() == FMI_OK
    fmu.tick(0, TS)
    assert fmu.call("enterEventMode") == FMI_OK  # at t_1
    assert fmu.activate() == FMI_OK and fmu.call("updateDiscreteStates") == FMI_OK
    _refused(fmu, "setClock", [fmu.clock], [True],  # a second tick at t_1
             expected=["refused", "the next tick is sample 2 at t = 0.0002 s", "second tick at one instant"])
    assert fmu.initialize() == FMI_OK
    assert fmu.activate() == FMI_OK and fmu.call("updateDiscreteStates") == FMI_OK  # sample 0
    assert fmu.call("enterStepMode") == FMI_OK
    assert fmu.call("doStep", 0.0, TS / 2) == FMI_OK  # a step to half way: allowed, time only
    assert fmu.call("enterEventMode") == FMI_OK
    _refused(fmu, "setClock", [fmu.clock], [True], expected=["at t = 5e-05 s refused", "sample 1 at t = 0.0001 s",
                                                            "off the grid"])
    assert fmu.initialize() == FMI_OK
    fmu.tick(0, TS)
    _refused(fmu, "doStep", TS, TS, expected=["would pass the clock tick due at t = 0.0001 s (sample 1)"])
    assert fmu.initialize(stop_time=TS) == FMI_OK
    fmu.tick(0, TS)  # to the stop time t_1
    assert fmu.call("enterEventMode") == FMI_OK and fmu.activate() == FMI_OK  # an event at the stop time is legal
    assert fmu.call("updateDiscreteStates") == FMI_OK and fmu.call("enterStepMode") == FMI_OK
    _refused(fmu, "doStep", TS, TS, expected=["would pass the stop time 0.0001 s"])


def test_other_Ts_step_mode_inputs_and_uncommitted_ticks_are_refused(open_clocked, open_native):
    fmu = open_clocked("PDController")
    fmu.fmu.enterInitializationMode(startTime=0.0)
    fmu.set(Ts=2e-4)
    _refused(fmu, "exitInitializationMode",
             expected=["PDController '", "Ts = 0.0002 must equal 0.0001 s, the constant interval of the input clock"])
    assert fmu.initialize() == FMI_OK
    assert fmu.activate(q=0.1) == FMI_OK
    _refused(fmu, "enterStepMode", expected=["call fmi3UpdateDiscreteStates first"])
    assert fmu.initialize() == FMI_OK
    fmu.tick(0, TS)
    variable = fmu.variables["q"]
    _refused(fmu, "setFloat64", [variable.valueReference], [0.5],
             expected=["q (input, clocked by tick) cannot be set in Step Mode"])
    # a non-finite input: refused when the sample is taken, with the unclocked FMU's words
    plain = open_native(3, "PDController")
    assert plain.initialize() == FMI_OK
    assert plain.step(0.0, TS, q=math.nan) == FMI_ERROR
    assert fmu.initialize() == FMI_OK and fmu.activate(q=math.nan) == FMI_OK
    _refused(fmu, "updateDiscreteStates", expected=["input q = nan is not finite", "the tick at t = 0.0 s (sample 0)"])
    assert "input q = nan is not finite" in plain.messages()


def test_an_fmu_needs_event_mode_and_reports_its_constant_interval(clocked_unpacked):
    description, directory = clocked_unpacked["HPDOb1"]
    messages = []
    fmu = FMU3Slave(guid=description.guid, unzipDirectory=directory, modelIdentifier="HPDOb1", instanceName="x")
    logger = fmi3LogMessageCallback(lambda env, status, category, message: messages.append(message.decode()))
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(eventModeUsed=False, logMessage=logger)
    assert "eventModeUsed = false, but this clocked FMU" in messages[-1]
    fmu.instantiate(eventModeUsed=True, logMessage=logger)
    fmu.enterInitializationMode(startTime=0.0)
    clock = (ctypes.c_uint32 * 1)(len(FMUS["HPDOb1"].variables) + 1)
    intervals, qualifiers, shifts = (ctypes.c_double * 1)(), (ctypes.c_int * 1)(), (ctypes.c_double * 1)(7.0)
    fmu.getIntervalDecimal(clock, intervals, qualifiers)
    fmu.getShiftDecimal(clock, shifts)
    assert (intervals[0], qualifiers[0], shifts[0]) == (TS, 1, 0.0)  # fmi3IntervalUnchanged = 1
    fmu.freeInstance()


@pytest.mark.parametrize("saved_with_active_tick", (False, True))
def test_fmu_state_and_reset_cover_the_tick(open_clocked, saved_with_active_tick):
    fmu = open_clocked("HPDOb2")
    assert fmu.initialize() == FMI_OK
    rng = random.Random(3)
    for k in range(20):
        fmu.tick(k, TS, **_random_inputs("HPDOb2", rng))
    assert fmu.call("enterEventMode") == FMI_OK
    inputs = _random_inputs("HPDOb2", rng)
    if saved_with_active_tick:
        assert fmu.activate(**inputs) == FMI_OK
    state = fmu.fmu.getFMUState()
    blob = fmu.fmu.serializeFMUState(state)
    if not saved_with_active_tick:
        assert fmu.activate(**inputs) == FMI_OK
    first = fmu.outputs()
    assert fmu.call("updateDiscreteStates") == FMI_OK
    fmu.fmu.setFMUState(fmu.fmu.deserializeFMUState(blob))
    if not saved_with_active_tick:
        assert fmu.activate(**inputs) == FMI_OK
    assert _bits(fmu.outputs()) == _bits(first)  # the same tick again, bit for bit
    assert fmu.call("updateDiscreteStates") == FMI_OK  # the restored tick commits once ...
    _refused(fmu, "setClock", [fmu.clock], [True], expected=["the next tick is sample 21"])  # ... and is not due again
    # after fmi3Reset the same run gives the same outputs
    rng = random.Random(3)
    assert fmu.initialize() == FMI_OK
    for k in range(20):
        fmu.tick(k, TS, **_random_inputs("HPDOb2", rng))
    assert fmu.call("enterEventMode") == FMI_OK and fmu.activate(**_random_inputs("HPDOb2", rng)) == FMI_OK
    assert _bits(fmu.outputs()) == _bits(first)
    fmu.fmu.freeFMUState(state)


class Scheduled:
    """One Scheduled Execution instance of a clocked FMU (fmpy's FMU3ScheduledExecution)."""

    def __init__(self, name, unpacked):
        description, directory = unpacked[name]
        self.messages = []
        self.fmu = FMU3ScheduledExecution(guid=description.guid, unzipDirectory=directory, modelIdentifier=name,
                                          instanceName=f"{name}-scheduled")
        self.fmu.instantiate(logMessage=lambda env, status, category, message: self.messages.append(message.decode()))
        self.vr = {v.name: v.valueReference for v in description.modelVariables}
        self.outputs = [v.valueReference for v in description.modelVariables if v.causality == "output"]

    def activate(self, t, **inputs):
        for name, value in inputs.items():
            self.fmu.setFloat64([self.vr[name]], [value])
        self.fmu.activateModelPartition(self.vr["tick"], t)
        return self.fmu.getFloat64(self.outputs)


@pytest.mark.parametrize("name", CLOCKED)
def test_scheduled_execution_activations_equal_the_fmi2_doStep_bit_for_bit(clocked_unpacked, open_native, name):
    scheduled, fmi2 = Scheduled(name, clocked_unpacked), open_native(2, name)
    scheduled.fmu.enterInitializationMode(startTime=0.5)
    scheduled.fmu.exitInitializationMode()  # Clock Activation Mode
    assert fmi2.initialize(start_time=0.5) == FMI_OK
    rng = random.Random(name)
    for k in range(300):
        inputs = _random_inputs(name, rng)
        assert fmi2.step(0.5 + k * TS, TS, **inputs) == FMI_OK
        assert _bits(scheduled.activate(0.5 + k * TS, **inputs)) == _bits(fmi2.outputs()), k
    for t, expected in ((0.5 + 300 * TS, "sample 301"), (0.5 + 301.5 * TS, "off the grid")):
        if expected == "sample 301":
            scheduled.activate(t)  # sample 300; the same time again is a second activation
        with pytest.raises(Exception, match="fmi3ActivateModelPartition failed"):
            scheduled.activate(t)
        assert "fmi3ActivateModelPartition(tick) at t =" in scheduled.messages[-1]
        assert expected in scheduled.messages[-1] or "second tick at one instant" in scheduled.messages[-1]
        scheduled.fmu.reset()
        scheduled.fmu.enterInitializationMode(startTime=0.5)
        scheduled.fmu.exitInitializationMode()
        for k in range(301):
            scheduled.activate(0.5 + k * TS)
    with pytest.raises(Exception, match="fmi3SetClock failed"):  # no Event Mode in Scheduled Execution
        scheduled.fmu.setClock([scheduled.vr["tick"]], [True])
    assert "not allowed in state Clock Activation Mode" in scheduled.messages[-1]
    scheduled.fmu.freeInstance()


def test_unclocked_fmus_refuse_scheduled_execution(native_unpacked):
    messages = []
    description, directory = native_unpacked[3]["HPDOb1"]
    fmu = FMU3ScheduledExecution(guid=description.guid, unzipDirectory=directory, modelIdentifier="HPDOb1")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    assert "Scheduled Execution is provided by the clocked FMUs" in messages[-1]
