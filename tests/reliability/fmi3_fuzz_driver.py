"""Fuzz driver of ``test_fuzz_native.py`` for FMI 3.0: random FMI 3.0 Co-Simulation call sequences
on one native FMU through fmpy's raw entry points (``FMU3Slave._functions``)::

    python fmi3_fuzz_driver.py NAME FMU_PATH [--seed S] [--seconds T] [--batch N] [--min-batches B]

prints one JSON report as its last line; exit code 0 when every property held.  Smaller than the
FMI 2.0 driver (no clean twin): each Hypothesis example instantiates the FMU, then makes up to 40
calls drawn from the FMI 3.0 life cycle (enter/exit initialization mode with valid and invalid
times, terminate, reset), fmi3SetFloat64/Int32/Boolean of every variable with good, out-of-bound
and non-finite values and unknown or mistyped value references, fmi3GetFloat64, fmi3DoStep with
the next step and with skipped, repeated, off-grid, zero, negative and non-finite ones, and FMU
states (get, set, free, serialize, deserialize, truncated); with the state machine of FMI 3.0
Co-Simulation without event mode (:data:`ALLOWED`).  Properties, after every call:

1. the process never crashes;
2. a call the state machine forbids, or one with an unknown reference, a wrong type or invalid
   values, returns exactly ``fmi3Error`` with a log message (never ``fmi3Discard``/``fmi3Fatal``);
3. a call the state machine allows with valid values returns ``fmi3OK``;
4. after ``fmi3Error`` the instance is in FMI's error state: ``fmi3DoStep`` is refused with
   ``fmi3Error``, and ``fmi3Reset`` brings it back to Instantiated, where the life cycle works;
5. every output read after an accepted step is finite; an FMU state saved before a step and set
   after it gives the same outputs on the same step again, bit for bit.

A clocked FMU (``hasEventMode="true"``, ``build --clocked``) gets :class:`ClockedFuzzer`: the same
properties over FMI 3.0 Co-Simulation with Event Mode and the input clock ``tick``
(:data:`CLOCKED_ALLOWED`): fmi3ExitInitializationMode enters Event Mode; fmi3SetClock(tick) is
accepted only at the next sample due (refused off the grid, after a skipped sample, twice at one
instant, past the stop time, or for a reference that is not the clock); fmi3GetFloat64 of the
outputs with an active tick takes the sample (refused for non-finite inputs);
fmi3UpdateDiscreteStates commits it; fmi3EnterStepMode is refused while a tick is not committed;
fmi3DoStep advances time by any contiguous step up to the next tick and is refused past it; clocked
inputs cannot be set in Step Mode; another Ts is refused at fmi3ExitInitializationMode; a tick
repeated from an FMU state (saved before or after the activation) gives the same outputs bit for bit.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import shutil
import sys
import time
from collections import Counter
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from fmi_fuzz_model import (INIT, INSTANTIATED, STEP, TERMINATED, PropertyFailure, as_bits, integer_values,
                            parameter_valid, real_values)
from hpdob_fmu.core import fmu_variables

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
ERROR_STATE = "error"
EVENT = "eventMode"
ALLOWED = {  # FMI 3.0 Co-Simulation (no event mode): states in which each call is allowed
    "fmi3EnterInitializationMode": {INSTANTIATED}, "fmi3ExitInitializationMode": {INIT},
    "fmi3Terminate": {STEP}, "fmi3DoStep": {STEP}, "fmi3GetFloat64": {INIT, STEP, TERMINATED},
}
STEP_KINDS = ["next"] * 8 + ["skip", "repeat", "off_grid", "wrong_h", "zero_h", "negative_h", "nan_t", "inf_h"]
CLOCKED_ALLOWED = {  # FMI 3.0 Co-Simulation with Event Mode (the clocked FMUs)
    "fmi3EnterInitializationMode": {INSTANTIATED}, "fmi3ExitInitializationMode": {INIT},
    "fmi3Terminate": {STEP, EVENT}, "fmi3DoStep": {STEP}, "fmi3GetFloat64": {INIT, EVENT, STEP, TERMINATED},
    "fmi3EnterEventMode": {STEP}, "fmi3EnterStepMode": {EVENT}, "fmi3SetClock": {EVENT},
    "fmi3UpdateDiscreteStates": {EVENT},
}
CLOCKED_STEP_KINDS = ["to_tick"] * 6 + ["half"] * 2 + ["past_tick", "repeat", "zero_h", "negative_h", "nan_t", "inf_h"]


class Fuzzer:
    event_mode_used = False

    def __init__(self, name: str, fmu_path: str) -> None:
        self.md = read_model_description(fmu_path)
        self.directory = extract(fmu_path)
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=self.directory, modelIdentifier=name)
        self.f = self.slave._functions
        self.declared = {v.name: v for v in fmu_variables.native_variables(fmu_variables.FMUS[name])}
        self.variables = list(self.md.modelVariables)
        self.fixed_step = fmu_variables.FMUS[name].fixed_step
        self.messages = []
        self.logger = fmi3LogMessageCallback(lambda env, status, category, message: self.messages.append(message))
        self.resources = (str(Path(self.directory, "resources")) + "/").encode()
        self.stats: Counter = Counter()
        self.statuses: Counter = Counter()

    # -- one sequence ----------------------------------------------------------------------------------

    def run(self, data) -> None:
        self.stats["sequences"] += 1
        self.c = self.f["fmi3InstantiateCoSimulation"](b"fuzzed", self.md.guid.encode(), self.resources, False, True,
                                                        self.event_mode_used, False, None, 0, None, self.logger,
                                                        fmi3IntermediateUpdateCallback())
        if not self.c:
            raise PropertyFailure("fmi3InstantiateCoSimulation returned NULL for a valid call")
        self._fresh()
        try:
            for _ in range(data.draw(st.integers(1, 40), label="length")):
                call = data.draw(st.sampled_from(self._likely()) if data.draw(st.integers(0, 9)) < 9 else
                                 st.sampled_from(self.CALLS), label="call")
                getattr(self, "call_" + call)(data)
                self.stats["calls"] += 1
        finally:
            for pointer in self.fmu_states:
                self.f["fmi3FreeFMUState"](self.c, ctypes.byref(ctypes.c_void_p(pointer)))
            self.f["fmi3FreeInstance"](self.c)

    CALLS = ["enter", "exit", "terminate", "reset", "set", "get", "step", "state", "serialize"]

    def _fresh(self) -> None:
        self.state = INSTANTIATED
        self.values = {v.name: v.start for v in self.declared.values() if v.causality not in ("output", "local")}
        self.start, self.k, self.time, self.fmu_states = 0.0, 0, 0.0, []
        self.stop = None

    def _likely(self):
        return {INSTANTIATED: ["enter", "set", "set", "state"], INIT: ["exit", "exit", "set", "get"],
                STEP: ["step"] * 6 + ["set", "get", "state", "serialize", "terminate"],
                TERMINATED: ["get", "reset"], ERROR_STATE: ["reset"]}[self.state] + ["reset"]

    def _call(self, function: str, *args) -> int:
        before = len(self.messages)
        status = self.f[function](self.c, *args)
        self.statuses[f"{function}:{status}"] += 1
        self.new_message = self.messages[-1].decode(errors="replace") if len(self.messages) > before else ""
        return status

    def _expect(self, function: str, status: int, refuse: bool, why: str) -> None:
        """Properties 2-4 for one call; a refusal moves the model to the error state and checks it."""
        if refuse:
            if status != ERROR or not self.new_message:
                raise PropertyFailure(f"{function} ({why}) in state {self.state} returned {status} "
                                      f"with message {self.new_message!r}, expected fmi3Error and a message")
            self.stats["refusals"] += 1
            self.state = ERROR_STATE
            probe = self._call("fmi3DoStep", self.start, 1e-4, True, *self._flags())
            if probe != ERROR:
                raise PropertyFailure(f"after {function} was refused, fmi3DoStep in the error state returned {probe}")
        elif status != OK:
            raise PropertyFailure(f"{function} ({why}) in state {self.state} returned {status}: {self.new_message}")

    def _flags(self):
        return tuple(ctypes.byref(x) for x in (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()))

    # -- life cycle ------------------------------------------------------------------------------------

    def call_enter(self, data) -> None:
        start = data.draw(st.sampled_from([0.0, 0.0, 0.5, -1.0, math.nan, math.inf]), label="start")
        stop_defined = data.draw(st.booleans(), label="stop_defined")
        stop = data.draw(st.sampled_from([start + 1.0, start + 3e-4, start - 1.0, math.nan]), label="stop")
        valid = math.isfinite(start) and (not stop_defined or (math.isfinite(stop) and stop >= start))
        status = self._call("fmi3EnterInitializationMode", False, 0.0, start, stop_defined, stop)
        refuse = self.state not in self.allowed["fmi3EnterInitializationMode"] or not valid
        self._expect("fmi3EnterInitializationMode", status, refuse, f"start={start!r} stop={stop!r}")
        if not refuse:
            self.state, self.start, self.stop = INIT, start, stop if stop_defined else None

    allowed = ALLOWED  # the state machine
    after_exit = STEP  # the state fmi3ExitInitializationMode enters

    def _exit_refusal(self):
        """With every parameter in bounds: a fragment of the message with which fmi3ExitInitializationMode
        must refuse, or None."""
        return None

    def call_exit(self, data) -> None:
        invalid = [v.name for v in self.declared.values()
                   if v.causality == "parameter" and not parameter_valid(v, self.values[v.name])]
        expected = None if invalid or self.state != INIT else self._exit_refusal()
        status = self._call("fmi3ExitInitializationMode")
        if expected is not None and expected not in self.new_message:
            raise PropertyFailure(f"fmi3ExitInitializationMode refused without {expected!r}: {self.new_message!r}")
        overflow = self.state == INIT and not invalid and expected is None and status == ERROR  # a result overflows
        self.stats["refused_in_bounds_parameters"] += overflow
        self._expect("fmi3ExitInitializationMode", status,
                     self.state != INIT or bool(invalid) or expected is not None or overflow, str(invalid))
        if status == OK:
            self.state, self.k, self.time = self.after_exit, 0, self.start
            self._outputs_finite("fmi3ExitInitializationMode")

    def _transition(self, function: str, target: str, refuse: bool = False, why: str = "") -> int:
        """A state change without arguments: refused where the state machine forbids it (or if ``refuse``)."""
        status = self._call(function)
        self._expect(function, status, self.state not in self.allowed[function] or refuse, why)
        if status == OK:
            self.state = target
        return status

    def call_terminate(self, data) -> None:
        self._transition("fmi3Terminate", TERMINATED)

    def call_reset(self, data) -> None:
        status = self._call("fmi3Reset")
        self._expect("fmi3Reset", status, False, f"from {self.state}")
        self._fresh_keep()  # the FMU states outlive a reset (freed with the instance)
        self.stats["resets"] += 1

    # -- values ------------------------------------------------------------------------------------------

    def call_set(self, data) -> None:
        by_type = {"Float64": [v for v in self.variables if v.type == "Float64" and v.causality not in ("output", "local")],
                   "Int32": [v for v in self.variables if v.type == "Int32"],
                   "Boolean": [v for v in self.variables if v.type == "Boolean"]}
        kind = data.draw(st.sampled_from([k for k in ("Float64", "Float64", "Int32", "Boolean") if by_type[k]]),
                         label="kind")
        target = data.draw(st.sampled_from(by_type[kind]), label="target") if data.draw(st.integers(0, 9)) else None
        if target is None:
            vr, name, problem = data.draw(st.sampled_from([999, 2**32 - 1] + [v.valueReference for v in self.variables
                                                                              if v.type != kind]), label="vr"), None, "vr"
        else:
            vr, name, problem = target.valueReference, target.name, None
        declared = self.declared.get(name)
        if kind == "Float64":
            value = data.draw(real_values(declared) if declared else st.floats(), label="value")
            ctype = ctypes.c_double
        elif kind == "Int32":
            value = data.draw(integer_values(declared) if declared else st.integers(-5, 5), label="value")
            ctype = ctypes.c_int32
        else:
            value = data.draw(st.booleans(), label="value")
            ctype = ctypes.c_bool
        settable = declared is not None and self._settable(declared)
        bad_value = declared is not None and (not parameter_valid(declared, value) if declared.causality == "parameter"
                                               else not math.isfinite(value))
        status = self._call(f"fmi3Set{kind}", (ctypes.c_uint * 1)(vr), 1, (ctype * 1)(value), 1)
        if status == ERROR and bad_value and settable:  # refused when set, or later when used
            self._expect(f"fmi3Set{kind}", status, True, f"{name}={value!r}")
            return
        self._expect(f"fmi3Set{kind}", status, problem is not None or not settable, f"{name or vr}={value!r}")
        if status == OK:
            self.values[name] = value

    input_states = (INSTANTIATED, INIT, STEP)  # where inputs may be set

    def _settable(self, declared) -> bool:
        if declared.causality == "local":  # the plant's state derivatives (Model Exchange): never
            return False
        return self.state in ((INSTANTIATED, INIT) if declared.causality == "parameter" else self.input_states)

    def _get_outputs(self):
        outputs = [v.valueReference for v in self.variables if v.causality == "output"]
        values = (ctypes.c_double * len(outputs))()
        status = self._call("fmi3GetFloat64", (ctypes.c_uint * len(outputs))(*outputs), len(outputs), values,
                            len(outputs))
        return status, list(values)

    def call_get(self, data) -> None:
        status, _ = self._get_outputs()
        if self.state in self.allowed["fmi3GetFloat64"]:
            self._expect("fmi3GetFloat64", status, False, "outputs")

    def _outputs(self):
        outputs = [v.valueReference for v in self.variables if v.causality == "output"]
        values = (ctypes.c_double * len(outputs))()
        status = self.f["fmi3GetFloat64"](self.c, (ctypes.c_uint * len(outputs))(*outputs), len(outputs), values,
                                          len(outputs))
        return status, list(values)

    def _outputs_finite(self, where: str) -> None:
        status, values = self._outputs()
        if status != OK or not all(math.isfinite(x) for x in values):
            raise PropertyFailure(f"after {where}: outputs {values} (status {status})")

    # -- doStep ------------------------------------------------------------------------------------------

    def _next(self):
        Ts = self.values.get("Ts")
        return (self.start + self.k * Ts, Ts) if self.fixed_step else (self.time, 1e-4)

    def call_step(self, data) -> None:
        t, h = self._next()
        # a time so large that the step is below its resolution must be refused; near that, anything goes
        representable = math.isfinite(t) and math.isfinite(h) and math.isfinite(t + h)
        frozen = representable and not t + h > t
        unclear = not representable or (not frozen and math.ulp(t) > 1e-3 * h)
        kind = data.draw(st.sampled_from(STEP_KINDS), label="step")
        good = kind == "next" and not frozen
        t, h = {"next": (t, h), "skip": (t + 2 * h, h), "repeat": (t - h, h), "off_grid": (t + 0.3 * h, h),
                "wrong_h": (t, 2 * h), "zero_h": (t, 0.0), "negative_h": (t, -h), "nan_t": (math.nan, h),
                "inf_h": (t, math.inf)}[kind]
        if kind in ("wrong_h",) and not self.fixed_step:
            good = True
        if self.stop is None or not good:
            past_stop = False
        elif self.fixed_step:  # the FMUs count samples (fmu_src/plumbing.py): a grid tolerance of 1e-3 samples
            past_stop = self.k + 1 > (self.stop - self.start) / self.values["Ts"] + 1e-3
        else:
            past_stop = t + h > self.stop + 1e-3 * h + 1e-12 * abs(self.stop)
        bad_inputs = any(not math.isfinite(self.values[v.name]) for v in self.declared.values()
                         if v.causality == "input")
        status = self._call("fmi3DoStep", t, h, True, *self._flags())
        allowed = self.state in self.allowed["fmi3DoStep"]
        if allowed and unclear and not frozen and status in (OK, ERROR):
            self.stats["unclear_steps"] += 1
            if status == ERROR:
                return self._expect("fmi3DoStep", status, True, "a step near the resolution of t")
            self.k, self.time = self.k + 1, t + h
            return
        if allowed and good and not past_stop and not bad_inputs and status == ERROR and "finite" in self.new_message:
            self.stats["refused_overflow_steps"] += 1  # extreme parameters: a finite step may overflow
            self._expect("fmi3DoStep", status, True, "overflow")
            return
        self._expect("fmi3DoStep", status, not (allowed and good and not past_stop and not bad_inputs),
                     f"{kind} t={t!r} h={h!r} past_stop={past_stop} bad_inputs={bad_inputs}")
        if status == OK:
            self.stats["accepted_steps"] += 1
            self.k, self.time = self.k + 1, t + h
            self._outputs_finite(f"fmi3DoStep(t={t!r}, h={h!r})")

    # -- FMU states ----------------------------------------------------------------------------------------

    def call_state(self, data) -> None:
        """Save, step, restore, step again: the same outputs (and get/set/free in any state)."""
        pointer = self._save_state()
        if pointer is None or self.state != STEP:
            return
        t, h = self._next()
        if self.stop is not None and t + h > self.stop - 1e-3 * h:
            return
        first = self._call("fmi3DoStep", t, h, False, *self._flags())
        if first != OK:
            self._expect("fmi3DoStep", first, True, "a step from a saved state (non-finite or overflowing)")
            self._call("fmi3Reset")
            self._fresh_keep()
            return
        after_first = self._outputs()
        self._expect("fmi3SetFMUState", self._call("fmi3SetFMUState", ctypes.c_void_p(pointer.value)), False, "")
        second = self._call("fmi3DoStep", t, h, False, *self._flags())
        after_second = self._outputs()
        if second != OK or [as_bits(x) for x in after_first[1]] != [as_bits(x) for x in after_second[1]]:
            raise PropertyFailure(f"a step repeated from a saved FMU state gave {after_second}, first {after_first}")
        self.k, self.time = self.k + 1, t + h
        self.stats["state_repeats"] += 1

    def _save_state(self):
        """fmi3GetFMUState (refused only in the error state); the state's pointer, or None."""
        pointer = ctypes.c_void_p()
        status = self._call("fmi3GetFMUState", ctypes.byref(pointer))
        self._expect("fmi3GetFMUState", status, self.state == ERROR_STATE, "")
        if status != OK:
            return None
        self.fmu_states.append(pointer.value)
        self.stats["state_calls"] += 1
        return pointer

    def _fresh_keep(self) -> None:
        states = self.fmu_states
        self._fresh()
        self.fmu_states = states

    def call_serialize(self, data) -> None:
        if not self.fmu_states:
            return self.call_state(data)
        state = ctypes.c_void_p(self.fmu_states[-1])
        size = ctypes.c_size_t()
        self._expect("fmi3SerializedFMUStateSize", self._call("fmi3SerializedFMUStateSize", state, ctypes.byref(size)),
                     False, "")
        blob = (ctypes.c_uint8 * size.value)()
        self._expect("fmi3SerializeFMUState", self._call("fmi3SerializeFMUState", state, blob, size.value), False, "")
        cut = data.draw(st.sampled_from([size.value, size.value, size.value // 2, 0]), label="length")
        restored = ctypes.c_void_p()
        status = self._call("fmi3DeserializeFMUState", blob, cut, ctypes.byref(restored))
        self.stats["state_calls"] += 1
        if cut != size.value:
            self._expect("fmi3DeserializeFMUState", status, True, f"truncated to {cut} of {size.value} bytes")
            return
        self._expect("fmi3DeserializeFMUState", status, False, "")
        self.fmu_states.append(restored.value)


class ClockedFuzzer(Fuzzer):
    """The clocked FMUs: Event Mode and the input clock ``tick`` (module docstring)."""

    event_mode_used = True
    CALLS = Fuzzer.CALLS + ["event", "stepmode", "tick", "untick", "bad_clock", "update"]

    def __init__(self, name: str, fmu_path: str) -> None:
        super().__init__(name, fmu_path)
        self.tick = next(v.valueReference for v in self.variables if v.type == "Clock")
        self.variables = [v for v in self.variables if v.type != "Clock"]
        self.default_ts = self.declared["Ts"].start

    def _fresh(self) -> None:
        super()._fresh()
        self.tick_active = False

    def _likely(self):
        return {INSTANTIATED: ["enter", "set", "set", "state"], INIT: ["exit", "exit", "set", "get"],
                EVENT: (["get", "update", "update", "update", "set", "state"] if self.tick_active else
                        ["tick", "tick", "tick", "set", "get", "state", "stepmode", "terminate"] if self._tick_due()
                        else ["stepmode"] * 4 + ["tick", "set", "get", "update", "untick", "terminate"]),
                STEP: (["step"] * 4 + ["event", "set", "get", "serialize"] if self._time_to_tick()
                       else ["event"] * 4 + ["step", "set", "get"]),
                TERMINATED: ["get", "reset"], ERROR_STATE: ["reset"]}[self.state]  # reset: also 1 call in 10

    def _expect(self, function: str, status: int, refuse: bool, why: str) -> None:
        super()._expect(function, status, refuse, why)
        if refuse:
            self.tick_active = False

    def _bad_inputs(self) -> bool:
        return any(not math.isfinite(self.values[v.name]) for v in self.declared.values() if v.causality == "input")

    def _time_to_tick(self) -> bool:
        """In Step Mode: whether time can still advance before the next tick is due."""
        return self.state == STEP and self.time < self._next_tick()

    def _next_tick(self) -> float:
        return self.start + self.k * self.values["Ts"]

    def _tick_due(self) -> bool:
        """Whether the FMU's time is the next sample's (a grid tolerance of 1e-3 samples) and not past the stop."""
        Ts = self.values["Ts"]
        if self.state != EVENT:  # before a successful fmi3ExitInitializationMode, Ts may be anything
            return False
        samples = (self.time - self.start) / Ts
        on_grid = math.isfinite(samples) and round(samples) == self.k and abs(self.time - self._next_tick()) <= 1e-3 * Ts
        return on_grid and (self.stop is None or self.k <= (self.stop - self.start) / Ts + 1e-3)

    def _sample(self, function: str, status: int, why: str) -> bool:
        """A call that takes the active tick's sample: refused for non-finite inputs, or (extreme parameters)
        a non-finite result; True if it was taken."""
        if status == ERROR and not self._bad_inputs() and "finite" in self.new_message:
            self.stats["refused_overflow_ticks"] += 1
            self._expect(function, status, True, "overflow")
            return False
        self._expect(function, status, self._bad_inputs(), why)
        return status == OK

    # -- life cycle ------------------------------------------------------------------------------------

    allowed = CLOCKED_ALLOWED
    after_exit = EVENT

    def _exit_refusal(self):
        if self.values["Ts"] == self.default_ts:
            return None
        self.stats["refused_other_ts"] += 1
        return "constant interval of the input clock"

    def call_event(self, data) -> None:
        self._transition("fmi3EnterEventMode", EVENT)

    def call_stepmode(self, data) -> None:  # refused while a tick is not committed
        self._transition("fmi3EnterStepMode", STEP, self.tick_active, f"tick_active={self.tick_active}")

    # -- clock -----------------------------------------------------------------------------------------

    def _set_clock(self, active: bool, vr=None) -> int:
        return self._call("fmi3SetClock", (ctypes.c_uint * 1)(self.tick if vr is None else vr), 1,
                          (ctypes.c_bool * 1)(active))

    def call_tick(self, data) -> None:
        status = self._set_clock(True)
        refuse = self.state not in self.allowed["fmi3SetClock"] or not (self.tick_active or self._tick_due())
        self._expect("fmi3SetClock", status, refuse, f"t={self.time!r} k={self.k} tick_active={self.tick_active}")
        if status == OK:
            self.tick_active = True
            self.stats["ticks"] += 1
        else:
            self.stats["refused_ticks"] += self.state == ERROR_STATE

    def call_untick(self, data) -> None:
        status = self._set_clock(False)
        self._expect("fmi3SetClock", status, self.state not in self.allowed["fmi3SetClock"], "tick = false")
        if status == OK:
            self.tick_active = False

    def call_bad_clock(self, data) -> None:
        """fmi3SetClock of a reference that is no clock, or fmi3GetClock of the input clock: refused."""
        if data.draw(st.booleans(), label="get"):
            status = self._call("fmi3GetClock", (ctypes.c_uint * 1)(self.tick), 1, (ctypes.c_bool * 1)())
            return self._expect("fmi3GetClock", status, True, "an input clock")
        vr = data.draw(st.sampled_from([v.valueReference for v in self.variables] + [999]), label="vr")
        self._expect("fmi3SetClock", self._set_clock(True, vr), True, f"vr {vr} is not the clock")

    def call_update(self, data) -> None:
        flags = [ctypes.c_bool() for _ in range(5)] + [ctypes.c_double()]
        status = self._call("fmi3UpdateDiscreteStates", *[ctypes.byref(x) for x in flags])
        if self.state not in self.allowed["fmi3UpdateDiscreteStates"]:
            return self._expect("fmi3UpdateDiscreteStates", status, True, "state")
        if not self.tick_active:
            return self._expect("fmi3UpdateDiscreteStates", status, False, "no tick")
        if self._sample("fmi3UpdateDiscreteStates", status, f"k={self.k}"):
            if any(x.value for x in flags[:5]):
                raise PropertyFailure(f"fmi3UpdateDiscreteStates returned flags {[x.value for x in flags]}")
            self.k, self.tick_active = self.k + 1, False
            self.stats["committed_ticks"] += 1
            self._outputs_finite("fmi3UpdateDiscreteStates")

    # -- values ----------------------------------------------------------------------------------------

    input_states = (INSTANTIATED, INIT, EVENT)  # clocked inputs: in Event Mode, not in Step Mode

    def call_get(self, data) -> None:
        status, values = self._get_outputs()
        if self.state == EVENT and self.tick_active:
            if self._sample("fmi3GetFloat64", status, f"outputs of the tick k={self.k}"):
                self.stats["taken_ticks"] += 1
                if not all(math.isfinite(x) for x in values):
                    raise PropertyFailure(f"outputs of the tick k={self.k}: {values}")
        elif self.state in self.allowed["fmi3GetFloat64"]:
            self._expect("fmi3GetFloat64", status, False, "outputs")

    # -- doStep: time only -------------------------------------------------------------------------------

    def call_step(self, data) -> None:
        kind = data.draw(st.sampled_from(CLOCKED_STEP_KINDS), label="step")
        t, Ts, gap = self.time, self.values["Ts"], self._next_tick() - self.time
        t, h = {"to_tick": (t, gap), "half": (t, gap / 2), "past_tick": (t, gap + Ts), "repeat": (t - Ts, Ts),
                "zero_h": (t, 0.0), "negative_h": (t, -Ts), "nan_t": (math.nan, Ts), "inf_h": (t, math.inf)}[kind]
        good = kind in ("to_tick", "half") and math.isfinite(h) and h > 0 and t + h > t
        if good and self.stop is not None:
            good = not t + h > self.stop + 1e-3 * h + 1e-12 * abs(self.stop)
        status = self._call("fmi3DoStep", t, h, True, *self._flags())
        if self.state in self.allowed["fmi3DoStep"] and good and status == ERROR and math.ulp(t) > 1e-6 * h:
            self.stats["unclear_steps"] += 1  # a half step near the resolution of t
            return self._expect("fmi3DoStep", status, True, "a step near the resolution of t")
        self._expect("fmi3DoStep", status, not (self.state in self.allowed["fmi3DoStep"] and good),
                     f"{kind} t={t!r} h={h!r} next tick {self._next_tick()!r}")
        if status == OK:
            self.stats["accepted_steps"] += 1
            self.time = t + h

    # -- FMU states ----------------------------------------------------------------------------------------

    def call_state(self, data) -> None:
        """Save, tick (take and commit the sample), restore, tick again: the same outputs, bit for bit; the
        state is saved before the activation or with the tick active."""
        if self.state == EVENT and not self.tick_active and self._tick_due() and not self._bad_inputs() \
                and data.draw(st.booleans(), label="active_when_saved"):
            self._expect("fmi3SetClock", self._set_clock(True), False, "a tick due")
            self.tick_active = True
        pointer = self._save_state()
        if pointer is None or self.state != EVENT or not (self.tick_active or self._tick_due()) or self._bad_inputs():
            return
        active = self.tick_active
        outputs = []
        for attempt in range(2):
            if not active and self._set_clock(True) != OK:
                raise PropertyFailure(f"a tick due at t={self.time!r} refused: {self.new_message}")
            status, values = self._outputs()
            if status != OK:  # extreme parameters: a non-finite result
                self._expect("fmi3GetFloat64", status, True, "a tick from a saved state (overflow)")
                return
            outputs.append([as_bits(x) for x in values])
            if attempt == 0:
                self._expect("fmi3SetFMUState", self._call("fmi3SetFMUState", ctypes.c_void_p(pointer.value)), False,
                             "")
        if outputs[0] != outputs[1]:
            raise PropertyFailure(f"a tick repeated from a saved FMU state gave {outputs[1]}, first {outputs[0]}")
        self.tick_active = True
        self.stats["state_repeats"] += 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("name")
    parser.add_argument("fmu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--min-batches", type=int, default=1, help="batches to run even past --seconds")
    args = parser.parse_args(argv)
    clocked = read_model_description(args.fmu).coSimulation.hasEventMode
    fuzzer = (ClockedFuzzer if clocked else Fuzzer)(args.name, args.fmu)
    began, batches, failure = time.monotonic(), 0, None
    while time.monotonic() - began < args.seconds or batches < args.min_batches:
        @seed(args.seed + batches)
        @settings(max_examples=args.batch, deadline=None, database=None, suppress_health_check=list(HealthCheck),
                  phases=(Phase.generate, Phase.shrink), report_multiple_bugs=False)
        @given(st.data())
        def fuzz(data):
            fuzzer.run(data)

        try:
            fuzz()
        except Exception as error:  # noqa: BLE001 - reported in the JSON with Hypothesis' minimal example
            failure = f"batch seed {args.seed + batches}: {type(error).__name__}: {error}\n" + \
                "\n".join(getattr(error, "__notes__", []))
            break
        finally:
            batches += 1
    shutil.rmtree(fuzzer.directory, ignore_errors=True)
    print(json.dumps({"fmu": args.name, "fmi": 3, "clocked": bool(clocked), "batches": batches, "failure": failure, **dict(fuzzer.stats),
                      "statuses": dict(sorted(fuzzer.statuses.items()))}))
    return 0 if failure is None else 1


if __name__ == "__main__":
    sys.exit(main())
