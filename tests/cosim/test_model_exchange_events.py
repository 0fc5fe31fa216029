"""The master's Model Exchange stepping (hpdob_fmu/cosim/model_exchange.py) on scripted FMUs: no binary.

A scripted FMU is a table of Python functions in place of the C entry points (the bound instance calls
whatever its table holds): ``x' = -x`` with time events at announced times.  The master must integrate
up to each event, take it at that time with the states set, go on from there, and refuse an FMU that
asks to terminate, asks for event iterations without end, announces an event that does not advance,
or returns an error; the integrated states must be the RK4 of the documented formula, segment by
segment (written here with numpy, from docs/design.md section 4).
"""

from __future__ import annotations

import ctypes
from types import SimpleNamespace

import numpy as np
import pytest

from hpdob_fmu.core.errors import CosimError
from hpdob_fmu.cosim.fmi_calls import Fmi2Calls
from hpdob_fmu.cosim.model_exchange import BoundModelExchangeInstance

NAMES = Fmi2Calls.me


class Scripted:
    """An FMU of ``x' = -x`` (``nx`` states) whose event updates follow ``events``: a list of
    ``(again, terminate, next_event_time)``, the last repeated."""

    def __init__(self, nx: int, events, derivative_status: int = 0) -> None:
        self.nx, self.events, self.derivative_status = nx, list(events), derivative_status
        self.x = [1.0] * nx
        self.t = 0.0
        self.log = []  # (function, time) of the mode changes
        self._functions = {NAMES.enter_event_mode: self.enter_event_mode,
                           NAMES.enter_continuous_time_mode: self.enter_continuous_time_mode,
                           NAMES.set_time: self.set_time, NAMES.set_states: self.set_states,
                           NAMES.get_states: self.get_states, NAMES.get_derivatives: self.get_derivatives,
                           "fmi2SetReal": lambda *args: 0, "fmi2GetReal": lambda *args: 0}

    def enter_event_mode(self, c):
        self.log.append(("event", self.t))
        return 0

    def enter_continuous_time_mode(self, c):
        return 0

    def set_time(self, c, t):
        self.t = t
        return 0

    def set_states(self, c, x, nx):
        self.x = list(x[:nx])
        return 0

    def get_states(self, c, x, nx):
        x[:nx] = self.x
        return 0

    def get_derivatives(self, c, dx, nx):
        dx[:nx] = [-value for value in self.x]
        return self.derivative_status

    def update(self):
        again, terminate, next_time = self.events[0] if len(self.events) == 1 else self.events.pop(0)
        self.log.append(("update", self.t))
        return 0, again, terminate, next_time is not None, next_time if next_time is not None else 0.0


def bound(fmu: Scripted, n_substeps: int = 2) -> BoundModelExchangeInstance:
    """A bound Model Exchange instance over ``fmu`` (no inputs, no outputs)."""

    def fail(status, function, time):
        raise CosimError(f"component 'fake': {function} returned {status} at t = {time}", component="fake", time=time)

    model = SimpleNamespace(numberOfContinuousStates=fmu.nx, modelVariables=[])
    plan = SimpleNamespace(input_sources=(), output_offset=0, model=model, parameters=(("n_substeps", 0, "", n_substeps),))
    api = SimpleNamespace(version=2, me=NAMES, set_real="fmi2SetReal", get_real="fmi2GetReal",
                          event_update=lambda f: f.update)
    instance = SimpleNamespace(name="fake", api=api, fmu=fmu, c=None, plan=plan, failed=False, fail=fail,
                               set_real=fmu._functions["fmi2SetReal"], get_real=fmu._functions["fmi2GetReal"],
                               do_step=None, in_vrs=None, n_in=0, in_values=None, out_vrs=None, n_out=0,
                               set_tail=(), step_tail=(), get_tail=())
    return BoundModelExchangeInstance(instance, (ctypes.c_double * 1)(), "rk4")


def rk4(x: np.ndarray, ts: float, length: float, n: int) -> np.ndarray:
    """docs/design.md section 4's RK4 of ``x' = -x`` over ``[ts, ts + length]`` in ``n`` sub-steps."""
    dt = length / n
    half, sixth = 0.5 * dt, dt / 6.0
    for _ in range(n):
        k1 = -x
        k2 = -(x + half * k1)
        k3 = -(x + half * k2)
        k4 = -(x + dt * k3)
        x = x + sixth * (k1 + 2.0 * (k2 + k3) + k4)
    return x


H = 1e-3


def test_the_states_are_integrated_from_event_to_event_and_each_event_is_taken_at_its_time():
    inside = 0.3e-3  # an event inside the first step, then one at each step's end
    fmu = Scripted(2, [(False, False, inside), (False, False, H), (False, False, 2 * H), (False, False, 3 * H)])
    b = bound(fmu, n_substeps=3)
    b.step(0.0, H)
    b.step(H, H)
    expected = rk4(rk4(rk4(np.ones(2), 0.0, inside, 3), inside, H - inside, 3), H, H, 3)
    np.testing.assert_array_equal(fmu.x, expected)
    events = [t for what, t in fmu.log if what == "event"]
    assert events == [inside, H, 2 * H]  # Event Mode entered at the announced times, the states set there


def test_a_sampled_fmu_takes_its_event_at_the_step_start_with_the_inputs_set_then():
    fmu = Scripted(0, [(False, False, H), (False, False, 2 * H), (False, False, 3 * H)])
    b = bound(fmu)
    for k in range(3):
        b.set_inputs(None, k * H)
        b.step(k * H, H)
    # the initial Event Mode completes at t0; later events are entered at the start of their step
    assert fmu.log == [("update", 0.0), ("event", H), ("update", H), ("event", 2 * H), ("update", 2 * H)]


@pytest.mark.parametrize("events, message", [
    ([(False, True, H)], "asked to terminate at t = 0"),
    ([(True, False, H)], "asked for another event iteration 100 times"),
    ([(False, False, 0.5 * H), (False, False, 0.5 * H)], "the next one is announced at t = 0.0005 s, not later"),
], ids=["terminate", "endless-iteration", "event-not-advancing"])
def test_an_fmu_that_the_master_cannot_follow_is_refused_naming_it(events, message):
    b = bound(Scripted(2, events))
    with pytest.raises(CosimError, match=message) as caught:
        b.step(0.0, H)
    assert "component 'fake'" in str(caught.value) and b.instance.failed


def test_an_error_status_during_the_integration_fails_the_run_with_the_function_and_time():
    b = bound(Scripted(2, [(False, False, None)], derivative_status=3))
    with pytest.raises(CosimError, match=r"fmi2GetDerivatives returned 3 at t = 0.0"):
        b.step(0.0, H)
