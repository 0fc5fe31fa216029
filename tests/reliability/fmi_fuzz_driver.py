"""Fuzz driver of ``test_fuzz_fmi.py``: random FMI 2.0 call sequences on one FMU through fmpy.

Runs in its own process (a crash of the FMU would otherwise take pytest with it)::

    python fmi_fuzz_driver.py NAME FMU_PATH [--seed S] [--seconds T] [--batch N] [--trace FILE]

and prints one JSON report as its last line of stdout; the exit code is 0 when every property held.

Each Hypothesis example instantiates the FMU twice through fmpy's raw C entry points
(``FMU2Slave._functions``, so that a refused call returns its status instead of raising): the
*fuzzed* instance receives a random sequence of FMI 2.0 calls (instantiate, setup, enter/exit
initialization, set/get of every variable with random values including NaN, Inf, huge and
negative ones, unknown value references and wrong types, doStep with good and bad steps and times,
get/set/free/serialize/deserialize of FMU states, reset, terminate, the functions PythonFMU does not
implement, free); the *twin* receives only the calls the FMI 2.0 Co-Simulation state machine
allows, with the same values: it is the clean reference run.  Properties, checked after every call:

1. the process never crashes (the parent test checks the exit code);
2. a call the state machine forbids (:data:`ALLOWED`), or one with an unknown value reference or a
   wrong type, returns a status above ``fmi2Warning``;
3. a call with invalid values (non-finite or out-of-bound parameters, non-finite inputs, a step that
   is not the next one, a step past the stop time, a corrupt FMU state) returns a status above
   ``fmi2Warning``, at the latest when the value is used (``fmi2ExitInitializationMode`` for
   parameters, ``fmi2DoStep`` for inputs), and a refused step is logged with its time and reason;
4. an allowed call returns the same status on both instances, and afterwards both hold bit-identical
   values of every variable (so a refused call changed nothing, and after ``fmi2Reset`` the
   fuzzed instance behaves exactly like a freshly instantiated twin);
5. every output read after an accepted step is finite.

"Error status" here is any status above ``fmi2Warning``: PythonFMU 0.7.0 lets a Python slave
return ``fmi2Discard`` (a refused ``fmi2DoStep``) or raise (``fmi2Fatal``), never ``fmi2Error``;
its C++ layer itself returns ``fmi2Error`` for the functions it does not implement.  After
``fmi2Fatal`` FMI allows only ``fmi2FreeInstance``, so the example ends there.

PythonFMU limitations that the Python slave cannot see are counted in ``limitations`` instead of
failing (see docs/reliability.md): ``fmi2GetRealStatus`` answers in every state (and
reports the start of a refused step as the last successful time), and the functions it does not
implement return ``fmi2Error`` without putting the instance into FMI's error state.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import logging
import math
import shutil
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from fmi_fuzz_model import (ALLOWED, DISCARD, ERROR, FATAL, GETTABLE, GRID_TOLERANCE, INF, INIT, INSTANTIATED,
                            LAST_SUCCESSFUL_TIME, NAN, SETTABLE, SPECIAL_INTEGERS, SPECIAL_REALS, STEP,
                            TERMINATED, TERMINATED_KIND, TIME_RTOL, UNSUPPORTED, WARNING, Instance, Library,
                            Model, Profile, PROFILES, PropertyFailure, as_bits, bad_real, integer_values,
                            parameter_valid, profile_of, real_values, snapshot, vr_array)

# -- the fuzzer ---------------------------------------------------------------------------------------------


class Fuzzer:
    """Draws and performs the calls of one example; collects statistics over all examples."""

    CALLS = ("setup", "enter", "exit", "terminate", "reset", "set_real", "set_integer", "set_boolean",
             "set_string", "get", "do_step", "get_state", "set_state", "free_state", "serialize",
             "deserialize", "unsupported", "debug_logging", "real_status")

    def __init__(self, library: Library, trace: Optional[Path], profile: Profile = PROFILES["pythonfmu"]) -> None:
        self.lib = library
        self.profile = profile
        self.stats: Counter = Counter()
        self.status_counts: Counter = Counter()
        self.limitations: Counter = Counter()
        self.refusal_examples: Dict[str, str] = {}
        self.trace = open(trace, "w", buffering=1) if trace else None
        self.max_length = 0

    # ---- one example -----------------------------------------------------------------------------

    def run(self, data) -> None:
        """One call sequence on a fresh fuzzed instance and its twin; both are freed at the end."""
        self.stats["sequences"] += 1
        if self.lib.script is not None:
            self.lib.script.sequence()
        self.fuzzed = self.lib.instantiate("fuzzed")
        self.twin = self.lib.instantiate("twin")
        self.model = Model(self.lib)
        self.states: List[Tuple[int, int, Model]] = []  # (fuzzed FMU state, twin FMU state, model)
        self.blobs: List[Tuple[bytes, bytes, Model]] = []  # serialized FMU states
        self.ended = False
        self.logging = True  # messages reach the logger: PythonFMU 0.7.0 forwards none with logging off
        self._trace("-- new sequence")
        try:
            if data.draw(st.integers(0, 2), label="standard start") > 0:
                self._standard_start(data)
            n = data.draw(st.integers(min_value=1, max_value=45), label="length")
            done = 0
            while done < n and not self.ended:
                likely = self._legal_calls()
                name = data.draw(st.sampled_from(likely) if data.draw(st.integers(0, 9)) < 9
                                 else st.sampled_from(self.CALLS), label="call")
                getattr(self, "call_" + name)(data)
                self.stats["calls"] += 1
                done += 1
                if not self.ended:
                    self._compare(name)
            self.max_length = max(self.max_length, done)
        finally:
            self._free_states(fuzzed=not self.ended)
            self.fuzzed.free()
            self.twin.free()

    def _standard_start(self, data) -> None:
        """What every importer does first (setup, enter, exit with valid values), to reach stepComplete."""
        start = data.draw(st.sampled_from([0.0, 0.5, -1.0]), label="start")
        stop = data.draw(st.sampled_from([None, None, start + 1.0, start + 5e-4, start + 2e-2]), label="stop")
        args = (0, 0.0, start, int(stop is not None), 0.0 if stop is None else stop)
        self._allowed("fmi2SetupExperiment", lambda i: i.call("fmi2SetupExperiment", *args), why="standard start")
        self.model.start_time, self.model.stop_time = start, stop
        self._allowed("fmi2EnterInitializationMode", lambda i: i.call("fmi2EnterInitializationMode"))
        self.model.state = INIT
        self.call_exit(data)
        self.stats["calls"] += 3

    def _free_states(self, fuzzed: bool = True) -> None:
        """Free every held FMU state (the fuzzed instance's only when calls to it are still allowed)."""
        for state_f, state_t, _ in self.states:
            if fuzzed:
                self.fuzzed.call("fmi2FreeFMUstate", ctypes.byref(ctypes.c_void_p(state_f)))
            self.twin.call("fmi2FreeFMUstate", ctypes.byref(ctypes.c_void_p(state_t)))
        self.states = []

    def _legal_calls(self) -> List[str]:
        """Calls that are likely allowed now (drawn 90 % of the time, to reach deep states)."""
        s = self.model.state
        calls = ["get_state", "set_state", "serialize", "deserialize", "reset", "debug_logging"]
        if s == INSTANTIATED:
            calls += ["setup", "setup", "enter", "enter", "set_real", "set_integer", "set_boolean"]
        elif s == INIT:
            calls += ["exit", "exit", "set_real", "set_real", "set_integer", "set_boolean", "get"]
        elif s == STEP:
            calls += ["do_step"] * 8 + ["set_real"] * 3 + ["get", "terminate", "real_status"]
        elif s == TERMINATED:
            calls += ["get", "reset", "real_status"]
        return calls

    def _trace(self, text: str) -> None:
        if self.trace:
            self.trace.write(text + "\n")

    # ---- expectations ----------------------------------------------------------------------------

    def _record(self, function: str, status: int) -> None:
        self.status_counts[f"{function}:{status}"] += 1

    def _forbidden(self, function: str, call, why: str) -> None:
        """A call the FMU must refuse (``call()`` performs it), sent to the fuzzed instance only."""
        self._trace(f"{function} [forbidden: {why}]")
        self.stats["forbidden_calls"] += 1
        saved = self._save([self.fuzzed])
        before = len(self.fuzzed.messages())
        status = call()
        self._record(function, status)
        if status <= WARNING:
            raise PropertyFailure(f"{function} ({why}) in state {self.model.state} returned {status}, "
                                  f"expected a status above fmi2Warning")
        self._refusal_status(function, why, status)
        message = self.fuzzed.new_message(before)
        if self.logging and not message:
            raise PropertyFailure(f"{function} ({why}) was refused without a log message")
        self.refusal_examples.setdefault(function, message[:300])
        if status == FATAL:
            self._end()
        else:
            self._recover(saved, [self.fuzzed], function)

    def _forbidden_call(self, function: str, *args, why: str) -> None:
        """:meth:`_forbidden` of ``function(c, *args)`` on the fuzzed instance."""
        self._forbidden(function, lambda: self.fuzzed.call(function, *args), why)

    def _allowed(self, function: str, call, must_refuse: bool = False, why: str = "",
                 may_refuse: bool = False) -> int:
        """Perform an allowed call on both instances; their statuses must agree."""
        self._trace(f"{function} {why}")
        saved = self._save([self.fuzzed, self.twin]) if must_refuse or may_refuse else None
        before = len(self.fuzzed.messages())
        status = call(self.fuzzed)
        twin_status = call(self.twin)
        self.message = self.fuzzed.new_message(before)
        self._record(function, status)
        if status != twin_status:
            raise PropertyFailure(f"{function} ({why}) in state {self.model.state}: fuzzed instance returned "
                                  f"{status}, the clean twin {twin_status}")
        if must_refuse and status <= WARNING:
            raise PropertyFailure(f"{function} with invalid values ({why}) returned {status}, expected a refusal")
        if status > WARNING:
            if not (must_refuse or may_refuse):
                raise PropertyFailure(f"allowed {function} ({why}) in state {self.model.state} was refused "
                                      f"({status}): {self.message}")
            self._refusal_status(function, why, status)
            if self.logging and not self.message:
                raise PropertyFailure(f"{function} ({why}) was refused without a log message")
            self.refusal_examples.setdefault(function, self.message[:300])
            if status == FATAL:
                self._end()
            else:
                self._recover(saved, [self.fuzzed, self.twin], function)
        else:
            self._release(saved)
        return status

    # ---- the native profile: exact statuses, FMI's error state and the recovery from it ----------

    def _refusal_status(self, function: str, why: str, status: int) -> None:
        if status not in self.profile.refusals:
            raise PropertyFailure(f"{function} ({why}) was refused with status {status}; the {self.profile.name} "
                                  f"flavour refuses with {sorted(self.profile.refusals)} only (2 Discard, 3 Error, "
                                  f"4 Fatal)")

    def _save(self, instances) -> Optional[dict]:
        """With the error-state profile: an FMU state of each instance, to recover from a refusal."""
        if not self.profile.error_state:
            return None
        saved = {}
        for inst in instances:
            pointer = ctypes.c_void_p()
            status = inst.call("fmi2GetFMUstate", ctypes.byref(pointer))
            if status > WARNING:
                raise PropertyFailure(f"fmi2GetFMUstate refused in state {self.model.state}: {inst.last_message()}")
            saved[inst.name] = pointer.value
        return saved

    def _release(self, saved: Optional[dict]) -> None:
        for inst in (self.fuzzed, self.twin):
            if saved and inst.name in saved:
                inst.call("fmi2FreeFMUstate", ctypes.byref(ctypes.c_void_p(saved[inst.name])))

    def _recover(self, saved: Optional[dict], instances, function: str) -> None:
        """After a refusal with the error-state profile: each instance is in FMI's error state (a
        step is refused), still holds the values of before the call (same as the twin's), and
        ``fmi2SetFMUstate`` of the state saved before the call brings it back."""
        if not self.profile.error_state:
            return
        m = self.model
        t = m.start_time + m.k * m.values["Ts"] if self.lib.fixed_step else m.time
        h = m.values["Ts"] if self.lib.fixed_step else 1e-4
        for inst in instances:
            status = inst.call("fmi2DoStep", t, h, 1)
            if status != ERROR:
                raise PropertyFailure(f"after {function} was refused, fmi2DoStep in FMI's error state returned "
                                      f"{status}, expected fmi2Error")
        if m.state in GETTABLE:  # getters answer in the error state: the values of before the call
            fuzzed, twin = snapshot(self.fuzzed), snapshot(self.twin)
            if fuzzed[0] > WARNING or fuzzed != twin:
                raise PropertyFailure(f"after {function} was refused, the instance in the error state holds "
                                      f"{fuzzed}, the twin {twin}")
            self.stats["comparisons"] += 1
        for inst in instances:
            status = inst.call("fmi2SetFMUstate", ctypes.c_void_p(saved[inst.name]))
            if status > WARNING:
                raise PropertyFailure(f"fmi2SetFMUstate did not recover from the error state after {function}: "
                                      f"{inst.last_message()}")
        self._release(saved)
        self.stats["error_state_recoveries"] += 1

    def _end(self) -> None:
        """After fmi2Fatal only fmi2FreeInstance is allowed (FMI 2.0 section 2.1.3)."""
        self.ended = True
        self.stats["fatal_endings"] += 1

    def _compare(self, after: str) -> None:
        """Property 4: in a state that allows fmi2Get*, both instances hold bit-identical values."""
        if self.model.state not in GETTABLE:
            return
        fuzzed, twin = snapshot(self.fuzzed), snapshot(self.twin)
        self.stats["comparisons"] += 1
        if fuzzed != twin:
            raise PropertyFailure(f"after {after} in state {self.model.state} the fuzzed instance holds "
                                  f"other values than the clean twin: {fuzzed} != {twin}")
        if fuzzed[0] > WARNING:
            raise PropertyFailure(f"fmi2Get* in state {self.model.state} refused: {self.fuzzed.last_message()}")

    def _outputs_finite(self, where: str) -> None:
        """Property 5: no output of the fuzzed instance is NaN or infinite."""
        outputs = [v for v in self.lib.by_type["Real"] if v.causality == "output"]
        values = (ctypes.c_double * len(outputs))()
        status = self.fuzzed.call("fmi2GetReal", vr_array([v.valueReference for v in outputs]), len(outputs), values)
        bad = [(v.name, x) for v, x in zip(outputs, values) if not math.isfinite(x)]
        if status > WARNING or bad:
            raise PropertyFailure(f"after {where}: outputs {bad} are not finite (status {status})")

    # ---- life cycle ------------------------------------------------------------------------------

    def call_setup(self, data) -> None:
        start = data.draw(st.sampled_from([0.0, 0.0, 0.5, -1.0, 1e-3, 2.5, NAN, INF, -INF, 1e300]), label="start")
        stop_defined = data.draw(st.booleans(), label="stop_defined")
        stop = data.draw(st.sampled_from([start + 1.0, start + 5e-4, start + 1e-3, start + 3e-2, start - 1.0, NAN,
                                          INF, start]), label="stop") if stop_defined else 0.0
        tolerance = data.draw(st.sampled_from([0.0, 1e-6, -1.0, NAN]), label="tolerance")
        valid = math.isfinite(start) and (not stop_defined or (math.isfinite(stop) and stop >= start))
        self.stats["bad_values"] += not valid
        args = (1, tolerance, start, int(stop_defined), stop)
        if self.model.state not in ALLOWED["fmi2SetupExperiment"]:
            self._forbidden_call("fmi2SetupExperiment", *args, why="state")
            return
        status = self._allowed("fmi2SetupExperiment", lambda i: i.call("fmi2SetupExperiment", *args),
                               must_refuse=not valid, why=f"start={start!r} stop={stop if stop_defined else None!r}")
        if status <= WARNING:
            self.model.start_time, self.model.stop_time = start, stop if stop_defined else None

    def call_enter(self, data) -> None:
        if self.model.state not in ALLOWED["fmi2EnterInitializationMode"]:
            self._forbidden_call("fmi2EnterInitializationMode", why="state")
            return
        if self._allowed("fmi2EnterInitializationMode", lambda i: i.call("fmi2EnterInitializationMode")) <= WARNING:
            self.model.state = INIT

    def call_exit(self, data) -> None:
        if self.model.state not in ALLOWED["fmi2ExitInitializationMode"]:
            self._forbidden_call("fmi2ExitInitializationMode", why="state")
            return
        params = [v for v in self.lib.declared.values() if v.causality == "parameter"]
        invalid = [v.name for v in params if not parameter_valid(v, self.model.values[v.name])]
        status = self._allowed("fmi2ExitInitializationMode", lambda i: i.call("fmi2ExitInitializationMode"),
                               must_refuse=bool(invalid), may_refuse=True, why=f"invalid parameters {invalid}")
        if status > WARNING:
            message = self.message
            if self.logging and "fmi2ExitInitializationMode" not in message:
                raise PropertyFailure(f"refused fmi2ExitInitializationMode does not say why: {message}")
            if not invalid:
                self.stats["refused_in_bounds_parameters"] += 1
            return
        self.model.state = STEP
        self.model.k, self.model.time, self.model.stepped = 0, self.model.start_time, False
        self._outputs_finite("fmi2ExitInitializationMode")

    def call_terminate(self, data) -> None:
        if self.model.state not in ALLOWED["fmi2Terminate"]:
            self._forbidden_call("fmi2Terminate", why="state")
            return
        if self._allowed("fmi2Terminate", lambda i: i.call("fmi2Terminate")) <= WARNING:
            self.model.state = TERMINATED

    def call_reset(self, data) -> None:
        """fmi2Reset on the fuzzed instance; the twin is replaced by a freshly instantiated one."""
        self._trace("fmi2Reset")
        status = self.fuzzed.call("fmi2Reset")
        self._record("fmi2Reset", status)
        if status > WARNING:
            raise PropertyFailure(f"fmi2Reset in state {self.model.state} refused: {self.fuzzed.last_message()}")
        self._free_states()  # the twin's are gone with it; serialized states (blobs) stay usable
        self.twin.free()
        self.twin = self.lib.instantiate("twin")
        self.model = Model(self.lib)
        self.stats["resets"] += 1

    # ---- set and get -----------------------------------------------------------------------------

    def _draw_targets(self, data, kind: str):
        """``(value references, variables or None for unknown/wrong-type references)``."""
        same = self.lib.by_type[kind]
        others = [v for v in self.lib.variables if v.type != kind]
        n = data.draw(st.integers(min_value=0, max_value=3), label="nvr")
        chosen = []
        for _ in range(n):
            pick = data.draw(st.integers(0, 39), label="target")
            if pick < 38 and same:
                chosen.append(data.draw(st.sampled_from(same), label="variable"))
            elif pick == 38 and others:
                chosen.append(("wrong-type", data.draw(st.sampled_from(others), label="other").valueReference))
            else:
                unknown = [len(self.lib.variables), 999, 2**31 - 1, 2**32 - 1]
                chosen.append(("unknown", data.draw(st.sampled_from(unknown), label="unknown")))
        return chosen

    def _settable(self, v) -> bool:
        if v.causality in ("output", "local"):  # local: the plant's state derivatives (native Model Exchange)
            return False
        if v.causality == "parameter":
            return self.model.state in (INSTANTIATED, INIT)
        return self.model.state in SETTABLE

    def _set(self, data, kind: str, function: str, ctype, draw_value) -> None:
        targets = self._draw_targets(data, kind)
        vrs, values, problems = [], [], []
        for target in targets:
            if isinstance(target, tuple):
                vrs.append(target[1])
                problems.append(target[0])
                values.append(draw_value(data, None))
                self.stats["bad_values"] += 1
            else:
                vrs.append(target.valueReference)
                value = draw_value(data, target)
                values.append(value)
                if not self._settable(target):
                    problems.append(f"{target.name} ({target.causality}) not settable")
        args = lambda: (vr_array(vrs), len(vrs), (ctype * max(len(values), 1))(*values))
        if self.model.state not in ALLOWED[function] or problems:
            self._forbidden(function, lambda: self.fuzzed.call(function, *args()),
                            "; ".join(problems) or "state")
            return
        why = ", ".join(f"{t.name}={x!r}" for t, x in zip(targets, values))
        for t, x in zip(targets, values):
            if kind == "Real" and bad_real(x) or (t.causality == "parameter" and not parameter_valid(
                    self.lib.declared[t.name], x)):
                self.stats["bad_values"] += 1
        if self._allowed(function, lambda i: i.call(function, *args()), why=why) <= WARNING:
            for t, x in zip(targets, values):
                self.model.values[t.name] = bool(x) if kind == "Boolean" else x

    def call_set_real(self, data) -> None:
        declared = self.lib.declared
        self._set(data, "Real", "fmi2SetReal", ctypes.c_double,
                  lambda d, v: d.draw(st.sampled_from(SPECIAL_REALS) if v is None else real_values(declared[v.name]),
                                      label="real"))

    def call_set_integer(self, data) -> None:
        declared = self.lib.declared
        self._set(data, "Integer", "fmi2SetInteger", ctypes.c_int,
                  lambda d, v: d.draw(integer_values(declared[v.name]) if v is not None
                                      else st.sampled_from(SPECIAL_INTEGERS), label="integer"))

    def call_set_boolean(self, data) -> None:
        def value(d, v):
            x = d.draw(st.sampled_from([0, 1, 1, 0, 2, -1]), label="boolean")
            self.stats["bad_values"] += x not in (0, 1)
            return x
        self._set(data, "Boolean", "fmi2SetBoolean", ctypes.c_int, value)

    def call_set_string(self, data) -> None:
        """No FMU here has a String variable: every reference is wrong; empty calls are no-ops."""
        n = data.draw(st.integers(0, 2), label="nvr")
        vrs = [data.draw(st.sampled_from([v.valueReference for v in self.lib.variables] + [999]), label="vr")
               for _ in range(n)]
        texts = [data.draw(st.text(max_size=8), label="text").encode("utf-8") for _ in range(n)]
        args = lambda: (vr_array(vrs), n, (ctypes.c_char_p * max(n, 1))(*texts))
        if self.model.state not in ALLOWED["fmi2SetString"] or n:
            self.stats["bad_values"] += n
            self._forbidden("fmi2SetString", lambda: self.fuzzed.call("fmi2SetString", *args()),
                            "no String variables" if n else "state")
            return
        self._allowed("fmi2SetString", lambda i: i.call("fmi2SetString", *args()), why="nvr=0")

    def call_get(self, data) -> None:
        kind = data.draw(st.sampled_from(["Real", "Real", "Integer", "Boolean", "String"]), label="kind")
        function = f"fmi2Get{kind}"
        targets = self._draw_targets(data, kind) if kind != "String" else [("no String variables", 0)]
        vrs = [t[1] if isinstance(t, tuple) else t.valueReference for t in targets]
        ctype = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
                 "String": ctypes.c_char_p}[kind]
        problems = [t[0] for t in targets if isinstance(t, tuple)]
        self.stats["bad_values"] += len(problems)
        if self.model.state not in ALLOWED[function] or problems:
            self._forbidden(function, lambda: self.fuzzed.call(function, vr_array(vrs), len(vrs),
                                                               (ctype * max(len(vrs), 1))()),
                            "; ".join(problems) or "state")
            return
        results = {}

        def get(inst):
            values = (ctype * max(len(vrs), 1))()
            status = inst.call(function, vr_array(vrs), len(vrs), values)
            results[inst.name] = [as_bits(x) if kind == "Real" else x for x in values[:len(vrs)]]
            return status

        self._allowed(function, get, why=str([t.name for t in targets]))
        if results[self.fuzzed.name] != results[self.twin.name]:
            raise PropertyFailure(f"{function} {vrs}: fuzzed and twin differ")

    # ---- doStep ----------------------------------------------------------------------------------

    def call_do_step(self, data) -> None:
        m = self.model
        Ts = m.values.get("Ts")
        kind = data.draw(st.sampled_from(["next"] * 10 + ["roundoff", "roundoff", "skip", "repeat", "off_grid",
                                          "wrong_h", "zero_h", "negative_h", "nan_t", "nan_h", "inf_t", "inf_h",
                                          "huge_t"]), label="step")
        if self.lib.fixed_step:
            t, h = m.start_time + m.k * Ts, Ts
        else:
            h = data.draw(st.sampled_from([1e-4, 1e-3, 2.5e-4, 0.01, 1e-7]), label="h")
            t = m.time
        t_next, h_next = t, h  # the step a correct master takes now
        good = kind in ("next", "roundoff")
        if kind == "roundoff":  # well inside the FMUs' tolerances (STEP_RTOL, GRID_TOLERANCE)
            t, h = t + 1e-8 * h, h * (1 + 1e-9)
        elif kind == "skip":
            t = t + 2 * h
        elif kind == "repeat":
            t = t - h
        elif kind == "off_grid":
            t = t + 0.3 * h
        elif kind == "wrong_h":
            h = h * data.draw(st.sampled_from([2.0, 0.5, 1 + 1e-5, 10.0]), label="factor")
            good = not self.lib.fixed_step  # a continuous FMU takes any positive step
        elif kind == "zero_h":
            h = 0.0
        elif kind == "negative_h":
            h = -h
        elif kind == "nan_t":
            t = NAN
        elif kind == "nan_h":
            h = NAN
        elif kind == "inf_t":
            t = INF
        elif kind == "inf_h":
            h = INF
        elif kind == "huge_t":
            t = 1e300
        no_prior = data.draw(st.sampled_from([0, 1]), label="noSetFMUStatePriorToCurrentPoint")
        self.stats["bad_values"] += not good
        if m.state not in ALLOWED["fmi2DoStep"]:
            self._forbidden_call("fmi2DoStep", t, h, no_prior, why="state")
            return
        # a time so large that the step is below its resolution must be refused; near that, anything goes
        representable = math.isfinite(t_next) and math.isfinite(h_next) and math.isfinite(t_next + h_next)
        frozen = representable and not t_next + h_next > t_next
        unclear = not representable or (not frozen and math.ulp(t_next) > 1e-3 * h_next)
        good = good and not unclear and not frozen
        self.stats["unclear_steps"] += unclear
        past_stop = good and m.stop_time is not None and self._past_stop(t, h)
        inputs = [v.name for v in self.lib.declared.values() if v.causality == "input"]
        non_finite = [name for name in inputs if not math.isfinite(m.values[name])]
        huge = [name for name in inputs if abs(m.values[name]) > 1e100]
        must_refuse = frozen or not unclear and (not good or past_stop or bool(non_finite))
        status = self._allowed("fmi2DoStep", lambda i: i.call("fmi2DoStep", t, h, no_prior),
                               must_refuse=must_refuse, may_refuse=True,
                               why=f"{kind} t={t!r} h={h!r} past_stop={past_stop} non-finite inputs={non_finite}")
        if status > WARNING:
            message = self.message
            if self.logging:
                if "refused, state unchanged" not in message or f"doStep(t = {t!r} s" not in message:
                    raise PropertyFailure(f"refused doStep logged without its time and reason: {message}")
                if "internal error" in message:  # an unforeseen exception: the message names no variable
                    raise PropertyFailure(f"doStep refused by an unexpected exception: {message}")
                if good and not past_stop and non_finite and f"input {non_finite[0]} = " not in message:
                    raise PropertyFailure(f"refusal does not name the non-finite input {non_finite[0]}: {message}")
            if good and not must_refuse:
                overflow = "would not be finite" in message or "is not finite" in message
                if not (huge or self._extreme_parameters()) or (self.logging and not overflow):
                    raise PropertyFailure(f"a good step (t={t!r}, h={h!r}) was refused: {message}")
                self.stats["refused_overflow_steps"] += 1
            self.stats["refused_steps"] += 1
            return
        self.stats["accepted_steps"] += 1
        if self.lib.fixed_step:
            m.k += 1
        else:
            m.time = t + h
        m.stepped = True
        self._outputs_finite(f"doStep(t={t!r}, h={h!r})")

    def _past_stop(self, t: float, h: float) -> bool:
        m = self.model
        if self.lib.fixed_step:
            Ts = m.values["Ts"]
            return (m.k + 1) > (m.stop_time - m.start_time) / Ts + GRID_TOLERANCE
        return t + h > m.stop_time + GRID_TOLERANCE * h + TIME_RTOL * abs(m.stop_time)

    def _extreme_parameters(self) -> bool:
        """Whether some Real parameter is so large or small that a finite step may overflow."""
        return any(v.causality == "parameter" and v.type == "Real"
                   and (abs(self.model.values[v.name]) > 1e100 or 0 < abs(self.model.values[v.name]) < 1e-100)
                   for v in self.lib.declared.values())

    # ---- FMU state -------------------------------------------------------------------------------

    def call_get_state(self, data) -> None:
        fuzzed, twin = ctypes.c_void_p(), ctypes.c_void_p()
        pointers = {self.fuzzed.name: fuzzed, self.twin.name: twin}
        self._allowed("fmi2GetFMUstate", lambda i: i.call("fmi2GetFMUstate", ctypes.byref(pointers[i.name])))
        self.states.append((fuzzed.value, twin.value, self.model.copy()))
        self.stats["state_calls"] += 1

    def call_set_state(self, data) -> None:
        if not self.states:
            return self.call_get_state(data)
        index = data.draw(st.integers(0, len(self.states) - 1), label="state")
        fuzzed, twin, model = self.states[index]
        pointers = {self.fuzzed.name: fuzzed, self.twin.name: twin}
        self._allowed("fmi2SetFMUstate", lambda i: i.call("fmi2SetFMUstate", ctypes.c_void_p(pointers[i.name])))
        self.model = model.copy()
        self.stats["state_calls"] += 1

    def call_free_state(self, data) -> None:
        if not self.states:
            return self.call_get_state(data)
        index = data.draw(st.integers(0, len(self.states) - 1), label="state")
        fuzzed, twin, _ = self.states.pop(index)
        pointers = {self.fuzzed.name: fuzzed, self.twin.name: twin}
        self._allowed("fmi2FreeFMUstate",
                      lambda i: i.call("fmi2FreeFMUstate", ctypes.byref(ctypes.c_void_p(pointers[i.name]))))
        self.stats["state_calls"] += 1

    def _serialize(self, inst: Instance, state: int) -> Tuple[int, bytes]:
        size = ctypes.c_size_t()
        status = inst.call("fmi2SerializedFMUstateSize", ctypes.c_void_p(state), ctypes.byref(size))
        if status > WARNING:
            return status, b""
        buffer = (ctypes.c_char * size.value)()
        status = inst.call("fmi2SerializeFMUstate", ctypes.c_void_p(state), buffer, size.value)
        return status, bytes(buffer)

    def call_serialize(self, data) -> None:
        if not self.states:
            return self.call_get_state(data)
        index = data.draw(st.integers(0, len(self.states) - 1), label="state")
        fuzzed, twin, model = self.states[index]
        blobs = {}

        def serialize(inst):
            status, blobs[inst.name] = self._serialize(inst, fuzzed if inst is self.fuzzed else twin)
            return status

        self._allowed("fmi2SerializeFMUstate", serialize)
        self.blobs.append((blobs[self.fuzzed.name], blobs[self.twin.name], model.copy()))
        self.stats["state_calls"] += 1

    def call_deserialize(self, data) -> None:
        """Deserialize a serialized state, valid or corrupted, and set it."""
        if not self.blobs:
            return self.call_serialize(data)
        blob_f, blob_t, model = self.blobs[data.draw(st.integers(0, len(self.blobs) - 1), label="blob")]
        corruption = data.draw(st.sampled_from(["none"] * 6 + list(self.profile.corruptions)), label="corruption")
        if corruption != "none":
            corrupt = {"truncate": lambda b: b[: len(b) // 2], "garbage": lambda b: bytes(range(256)) * 2,
                       "not-a-dict": lambda b: b"[1, 2, 3]", "empty": lambda b: b"",
                       "other-fmu": lambda b: b.replace(self.lib.name.encode(), b"OtherFmu"[: len(self.lib.name)]),
                       "printf": lambda b: b.replace(b'"format": 1', b'"format": "%s%s%s%s%n%n"', 1),
                       "header": lambda b: bytes([b[0] ^ 0xFF]) + b[1:] if b else b"\xff",
                       "long": lambda b: b + bytes(8)}[corruption](blob_f)
            if corrupt == blob_f:  # the corruption does not apply to this state: it is a valid one
                corruption = "none"
            else:
                blob_f = corrupt
                self.stats["bad_values"] += 1
        states = {}

        def deserialize(inst, blob):
            states[inst.name] = ctypes.c_void_p()
            buffer = ctypes.create_string_buffer(blob, max(len(blob), 1))
            return inst.call("fmi2DeSerializeFMUstate", buffer, len(blob), ctypes.byref(states[inst.name]))

        if corruption != "none" and not self.profile.lazy_state_check:  # refused when deserialized
            self._forbidden("fmi2DeSerializeFMUstate", lambda: deserialize(self.fuzzed, blob_f),
                            f"corrupt state ({corruption})")
            return
        if corruption != "none":  # PythonFMU decodes lazily: the corrupt state is refused when set
            self._trace(f"fmi2DeSerializeFMUstate [{corruption}]")
            status = deserialize(self.fuzzed, blob_f)
            self._record("fmi2DeSerializeFMUstate", status)
            state = states[self.fuzzed.name]
            if status <= WARNING:
                self._forbidden("fmi2SetFMUstate", lambda: self.fuzzed.call("fmi2SetFMUstate", state),
                                f"corrupt state ({corruption})")
                if not self.ended:
                    self.fuzzed.call("fmi2FreeFMUstate", ctypes.byref(state))
            return
        self._allowed("fmi2DeSerializeFMUstate", lambda i: deserialize(i, blob_f if i is self.fuzzed else blob_t))
        pointers = {name: state.value for name, state in states.items()}
        self._allowed("fmi2SetFMUstate", lambda i: i.call("fmi2SetFMUstate", ctypes.c_void_p(pointers[i.name])),
                      why="deserialized")
        self.states.append((pointers[self.fuzzed.name], pointers[self.twin.name], model.copy()))
        self.model = model.copy()
        self.stats["state_calls"] += 1

    # ---- functions PythonFMU's C++ layer answers by itself ---------------------------------------

    def call_unsupported(self, data) -> None:
        if self.profile.strict_status_queries:
            return self._call_status_query(data)
        function = data.draw(st.sampled_from(UNSUPPORTED), label="function")
        vr = (ctypes.c_uint * 1)(0)
        order, real, out = (ctypes.c_int * 1)(1), (ctypes.c_double * 1)(0.0), (ctypes.c_double * 1)()
        kind = data.draw(st.integers(0, 4), label="status_kind")
        args = {
            "fmi2GetStatus": (kind, ctypes.byref(ctypes.c_int())),
            "fmi2GetIntegerStatus": (kind, ctypes.byref(ctypes.c_int())),
            "fmi2GetBooleanStatus": (kind, ctypes.byref(ctypes.c_int())),
            "fmi2GetStringStatus": (kind, ctypes.byref(ctypes.c_char_p())),
            "fmi2CancelStep": (),
            "fmi2SetRealInputDerivatives": (vr, 1, order, real),
            "fmi2GetRealOutputDerivatives": (vr, 1, order, out),
            "fmi2GetDirectionalDerivative": (vr, 1, vr, 1, real, out),
        }[function]
        status = self.fuzzed.call(function, *args)
        self._record(function, status)
        self.stats["unsupported_calls"] += 1
        if function == "fmi2GetBooleanStatus" and kind == TERMINATED_KIND and status <= WARNING:
            if args[1]._obj.value:  # PythonFMU: a refused step also asks the master to end the simulation
                self.limitations["fmi2Terminated is true after a refused step"] += 1
            if self.model.state not in ALLOWED["fmi2GetRealStatus"]:
                self.limitations["fmi2Get*Status answers in a state where FMI forbids it"] += 1
            return
        if status <= WARNING:
            raise PropertyFailure(f"{function} is not supported but returned {status}")
        self.limitations["fmi2Error of an unimplemented function leaves the instance usable"] += 1

    def _call_status_query(self, data) -> None:
        """The native profile: ``fmi2GetBooleanStatus(fmi2Terminated)`` answers where FMI allows it and
        is true only after ``fmi2Terminate``; every other function of :data:`UNSUPPORTED` (status
        kinds the FMUs do not have, asynchronous steps, derivatives) is refused with fmi2Error."""
        function = data.draw(st.sampled_from(UNSUPPORTED), label="function")
        vr = (ctypes.c_uint * 1)(0)
        order, real, out = (ctypes.c_int * 1)(1), (ctypes.c_double * 1)(0.0), (ctypes.c_double * 1)()
        kind = data.draw(st.integers(0, 4), label="status_kind")
        value = ctypes.c_int()
        args = {
            "fmi2GetStatus": (kind, ctypes.byref(value)), "fmi2GetIntegerStatus": (kind, ctypes.byref(value)),
            "fmi2GetBooleanStatus": (kind, ctypes.byref(value)),
            "fmi2GetStringStatus": (kind, ctypes.byref(ctypes.c_char_p())), "fmi2CancelStep": (),
            "fmi2SetRealInputDerivatives": (vr, 1, order, real), "fmi2GetRealOutputDerivatives": (vr, 1, order, out),
            "fmi2GetDirectionalDerivative": (vr, 1, vr, 1, real, out),
        }[function]
        self.stats["unsupported_calls"] += 1
        answers = function == "fmi2GetBooleanStatus" and kind == TERMINATED_KIND
        query = function.startswith("fmi2Get") and function.endswith("Status")
        if query and self.model.state in ALLOWED["fmi2GetRealStatus"]:
            status = self.fuzzed.call(function, *args)
            self._record(function, status)
            if answers and (status > WARNING or (value.value and self.model.state != TERMINATED)):
                raise PropertyFailure(f"fmi2GetBooleanStatus(fmi2Terminated) in state {self.model.state} returned "
                                      f"status {status}, value {value.value}: true only after fmi2Terminate")
            if not answers and status != DISCARD:  # FMI 2.0: a status the slave cannot give is fmi2Discard
                raise PropertyFailure(f"{function}(kind {kind}) in state {self.model.state} returned {status}, "
                                      "expected fmi2Discard (status information not available)")
            return
        self._forbidden(function, lambda: self.fuzzed.call(function, *args), "state" if query else "not provided")

    def call_debug_logging(self, data) -> None:
        on = data.draw(st.sampled_from([0, 1]), label="on")
        categories = (ctypes.c_char_p * 2)(b"logStatusError", b"logAll")
        n = data.draw(st.integers(0, 2), label="n")
        self._allowed("fmi2SetDebugLogging", lambda i: i.call("fmi2SetDebugLogging", on, n, categories), why=str(on))
        if not self.profile.quiet_category_filter:
            self.logging = bool(on)  # logStatusError, alone or with logAll, keeps every refusal's message
            return
        self.logging = bool(on) and n == 0  # a category filter drops the uncategorised Fatal messages
        if not self.logging:
            self.limitations["no FMI log message at all with debug logging off"] += 1

    def call_real_status(self, data) -> None:
        if self.profile.strict_status_queries:
            return self._call_real_status_strict()
        value = ctypes.c_double()
        status = self.fuzzed.call("fmi2GetRealStatus", LAST_SUCCESSFUL_TIME, ctypes.byref(value))
        self._record("fmi2GetRealStatus", status)
        if self.model.state not in ALLOWED["fmi2GetRealStatus"] and status <= WARNING:
            self.limitations["fmi2Get*Status answers in a state where FMI forbids it"] += 1
        elif status <= WARNING and self.model.stepped:
            expected = self.model.time if not self.lib.fixed_step else \
                self.model.start_time + self.model.k * self.model.values["Ts"]
            if not math.isclose(value.value, expected, rel_tol=1e-9, abs_tol=1e-12):
                self.limitations["fmi2LastSuccessfulTime is the start of a refused step, not the last good time"] += 1


    def _call_real_status_strict(self) -> None:
        """``fmi2GetRealStatus(fmi2LastSuccessfulTime)``: where FMI allows it, the end of the last
        accepted step (the start time before the first); elsewhere refused."""
        value = ctypes.c_double()
        args = (LAST_SUCCESSFUL_TIME, ctypes.byref(value))
        if self.model.state not in ALLOWED["fmi2GetRealStatus"]:
            return self._forbidden("fmi2GetRealStatus", lambda: self.fuzzed.call("fmi2GetRealStatus", *args), "state")
        status = self.fuzzed.call("fmi2GetRealStatus", *args)
        self._record("fmi2GetRealStatus", status)
        m = self.model
        expected = (m.start_time + m.k * m.values["Ts"]) if self.lib.fixed_step else (m.time if m.stepped else
                                                                                      m.start_time)
        h = m.values["Ts"] if self.lib.fixed_step else 1e-7  # the grid time, or the end of the step as passed
        if status > WARNING or not math.isclose(value.value, expected, rel_tol=1e-12, abs_tol=1e-6 * h):
            raise PropertyFailure(f"fmi2GetRealStatus(fmi2LastSuccessfulTime) in state {m.state} returned status "
                                  f"{status}, {value.value!r}; expected {expected!r}")


def run_batch(fuzzer: Fuzzer, batch_seed: int, examples: int) -> None:
    """One Hypothesis run of ``examples`` call sequences with the fixed seed ``batch_seed``."""

    @seed(batch_seed)
    @settings(max_examples=examples, deadline=None, database=None, derandomize=False,
              suppress_health_check=list(HealthCheck), phases=(Phase.generate, Phase.shrink),
              report_multiple_bugs=False)
    @given(st.data())
    def fuzz(data):
        fuzzer.run(data)

    fuzz()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("name")
    parser.add_argument("fmu")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first batch (then seed + 1, ...)")
    parser.add_argument("--batch", type=int, default=50, help="call sequences per Hypothesis run")
    parser.add_argument("--max-batches", type=int, default=1000)
    parser.add_argument("--seconds", type=float, default=20.0, help="no new batch after this wall-clock time")
    parser.add_argument("--trace", type=Path, help="write every call here first (to find a crash)")
    parser.add_argument("--flavour", choices=sorted(PROFILES), help="what the FMU must answer where FMI leaves a "
                        "choice (default: native for FMUs that carry their C sources, else pythonfmu)")
    parser.add_argument("--script", type=Path, help="also write every call as a call script of the C host "
                        "(tests/native/host, fmi_host --script), with the statuses seen here")
    args = parser.parse_args(argv)

    fmu_logger = logging.getLogger("hpdob_fmu.fmu")  # the FMUs' second copy of each message: not on stderr
    fmu_logger.propagate = False
    fmu_logger.addHandler(logging.NullHandler())
    library = Library(args.name, args.fmu)
    if args.script:
        from fmi_call_script import ScriptWriter

        library.script = ScriptWriter(args.script)
    profile = PROFILES[args.flavour] if args.flavour else profile_of(args.fmu)
    fuzzer = Fuzzer(library, args.trace, profile)
    began = time.monotonic()
    failure, batches = None, 0
    while batches < args.max_batches and time.monotonic() - began < args.seconds:
        try:
            run_batch(fuzzer, args.seed + batches, args.batch)
        except Exception as error:  # noqa: BLE001 - reported in the JSON, with Hypothesis' minimal example
            notes = "\n".join(getattr(error, "__notes__", []))
            failure = f"batch seed {args.seed + batches}: {type(error).__name__}: {error}\n{notes}"
            break
        finally:
            batches += 1
    shutil.rmtree(library.directory, ignore_errors=True)  # the extracted FMU (needed until here)
    script = library.script.close() if library.script is not None else None
    report = {
        "fmu": args.name, "flavour": profile.name, "seed": args.seed, "batches": batches, "seconds": round(time.monotonic() - began, 2),
        "failure": failure, "max_length": fuzzer.max_length, **dict(fuzzer.stats),
        "statuses": dict(sorted(fuzzer.status_counts.items())), "limitations": dict(fuzzer.limitations),
        "refusal_examples": fuzzer.refusal_examples, "script": script,
    }
    sys.stdout.flush()
    print(json.dumps(report))
    return 0 if failure is None else 1


if __name__ == "__main__":
    sys.exit(main())
