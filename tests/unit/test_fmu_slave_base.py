"""The slave base (``fmu_src/plumbing.py``) in this process, without building an FMU: the slaves are
imported from the same private bundle their FMUs run (:func:`hpdob_fmu.fmus.pythonfmu.staged_slave`) and
driven through the methods PythonFMU calls.  Commit or refuse: a refused step changes nothing, and
the run goes on as if it had never been offered; the FMI state table decides every guarded call."""

import math

import pytest

from hpdob_fmu.fmus.pythonfmu import staged_slave
from hpdob_fmu.fmu_src import fmi_states

TS = 1e-4


@pytest.fixture(scope="module")
def slave_class(tmp_path_factory):
    classes = {}
    stack = []

    def get(name):
        if name not in classes:
            context = staged_slave(name, tmp_path_factory.mktemp(name))
            classes[name] = context.__enter__()
            stack.append(context)
        return classes[name]

    yield get
    for context in reversed(stack):
        context.__exit__(None, None, None)


def _started(cls, **values):
    slave = cls(instance_name="test")
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.values.update(values)
    slave.exit_initialization_mode()
    return slave


def _snapshot(slave):
    """Everything an FMU state holds: every variable, the time bookkeeping and the internal state
    (for the plant, its noise generator's state)."""
    return slave._capture()


@pytest.mark.parametrize("name, values, bad_step, bad_input", [
    ("HPDOb2", {}, (0.0, TS), {}),  # sample 0 again: a repeated sample
    ("HPDOb2", {}, (TS, 2 * TS), {}),  # not Ts
    ("ServoPlant", {"velocity_noise": 1e-3}, (TS, -TS), {}),
    ("ServoPlant", {"velocity_noise": 1e-3}, (2 * TS, TS), {}),  # a gap
    ("HPDOb1", {}, (TS, TS), {"q": 1e308}),  # the estimate overflows
], ids=["repeated_sample", "wrong_step", "negative_step", "gap", "overflow"])
def test_a_refused_step_changes_nothing_and_the_run_goes_on_as_never_refused(slave_class, name, values, bad_step,
                                                                              bad_input):
    cls = slave_class(name)
    offered, twin = _started(cls, **values), _started(cls, **values)
    assert offered.do_step(0.0, TS) and twin.do_step(0.0, TS)
    before = _snapshot(offered)
    offered.values.update(bad_input)
    assert offered.do_step(*bad_step) is False
    offered.values.update({name: before["values"][name] for name in bad_input})
    assert _snapshot(offered) == before
    assert "refused, state unchanged" in offered.log_queue[-1].msg
    for k in range(1, 4):
        assert offered.do_step(k * TS, TS) and twin.do_step(k * TS, TS)
    assert _snapshot(offered) == _snapshot(twin)


def test_a_step_refused_after_drawing_noise_rolls_the_generator_back(slave_class):
    start = dict(velocity_noise=1e-3, encoder_counts=2**20, q0=1e303, qd0=1e307)
    slave = _started(slave_class("ServoPlant"), **start)
    before = _snapshot(slave)
    assert slave.do_step(0.0, TS) is False  # the velocity noise is drawn, then the measured q overflows
    assert "output q = inf would not be finite" in slave.log_queue[-1].msg
    assert _snapshot(slave) == before  # the generator's state included


def test_a_non_finite_input_is_refused_and_the_state_kept(slave_class):
    slave = _started(slave_class("HPDOb1"))
    assert slave.do_step(0.0, TS)
    before = _snapshot(slave)
    slave.values["qd"] = math.nan
    assert slave.do_step(TS, TS) is False
    slave.values["qd"] = before["values"]["qd"]
    assert _snapshot(slave) == before and "input qd = nan is not finite" in slave.log_queue[-1].msg


def _in_state(cls, state):
    slave = cls(instance_name="test")
    if state == fmi_states.INSTANTIATED:
        return slave
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    if state == fmi_states.INITIALIZATION_MODE:
        return slave
    slave.exit_initialization_mode()
    if state == fmi_states.STEP_COMPLETE:
        return slave
    slave.terminate()
    return slave


def _call(slave, function):
    """Call ``function`` as PythonFMU would; ``True`` if the slave accepted the call."""
    real = {v.name: vr for vr, v in slave.vars.items()}
    calls = {
        "fmi2SetupExperiment": lambda: slave.setup_experiment(0.0, None, None),
        "fmi2EnterInitializationMode": slave.enter_initialization_mode,
        "fmi2ExitInitializationMode": slave.exit_initialization_mode,
        "fmi2DoStep": lambda: slave.do_step(0.0, TS),
        "fmi2Terminate": slave.terminate,
        "fmi2GetReal": lambda: slave.get_real([real["tau_hat"]]),
        "fmi2GetInteger": lambda: slave.get_integer([]),
        "fmi2GetBoolean": lambda: slave.get_boolean([]),
        "fmi2GetString": lambda: slave.get_string([]),
        "fmi2SetReal": lambda: slave.set_real([real["q"]], [0.0]),
        "fmi2SetInteger": lambda: slave.set_integer([], []),
        "fmi2SetBoolean": lambda: slave.set_boolean([], []),
        "fmi2SetString": lambda: slave.set_string([], []),
    }
    try:
        result = calls[function]()
    except Exception as error:  # noqa: BLE001 - a refusal raises (fmi2Fatal); anything else is a failure
        assert f"{function} is not allowed in state {slave.fmi_state}" in str(error), error
        return False
    if function == "fmi2DoStep" and result is False:
        assert f"fmi2DoStep is not allowed in state {slave.fmi_state}" in slave.log_queue[-1].msg
        return False
    return True


@pytest.mark.parametrize("state", fmi_states.STATES)
@pytest.mark.parametrize("function", sorted(fmi_states.ALLOWED))
def test_the_state_table_decides_every_guarded_call(slave_class, function, state):
    slave = _in_state(slave_class("HPDOb1"), state)
    assert _call(slave, function) == fmi_states.is_allowed(function, state)
