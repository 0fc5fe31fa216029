"""Fuzz driver of ``test_fuzz_model_exchange.py``: random FMI 2.0 and FMI 3.0 Model Exchange call
sequences on one native FMU through fmpy's raw entry points (``FMU2Model._functions``,
``FMU3Model._functions``, so that a refused call returns its status instead of raising)::

    python fmi_me_fuzz_driver.py NAME FMU_PATH [--seed S] [--seconds T] [--batch N] [--min-batches B]

prints one JSON report as its last line; exit code 0 when every property held.  The FMI version is
the FMU's.  Each Hypothesis example instantiates the FMU for Model Exchange and makes up to 40 calls
drawn from the Model Exchange state machine of its standard (:data:`LEGAL`: Instantiated,
Initialization Mode, Event Mode, Continuous-Time Mode, Terminated, and FMI's error state): the life
cycle (setup, enter/exit initialization, terminate, reset), fmi*SetTime, fmi*EnterEventMode,
fmi2NewDiscreteStates / fmi3UpdateDiscreteStates, fmi*EnterContinuousTimeMode,
fmi*CompletedIntegratorStep, fmi*SetContinuousStates, the four array getters (states, derivatives,
nominals, event indicators) with the right and wrong lengths, set/get of every variable with good,
out-of-bound and non-finite values, fmi*DoStep (never allowed under Model Exchange), and FMU states
(get, set, free, serialize, deserialize).  Properties, after every call:

1. the process never crashes;
2. every status is OK or Error (never Warning, Discard, Fatal);
3. a call the state machine forbids in the state the model holds, or one with a wrong array length,
   an unknown value reference or an invalid parameter (refused at fmi*ExitInitializationMode, with
   the parameter's name in the message), returns Error with a log message; an allowed call with
   valid values returns OK.  Where the two standards' reference implementations differ
   (:data:`EITHER`), either status is accepted;
4. after Error the instance is in the error state: fmi*EnterEventMode, fmi*SetTime and
   fmi*EnterContinuousTimeMode are refused, fmi*Reset brings it back to Instantiated;
5. the time events: after fmi*ExitInitializationMode the first event is at the start time; each
   event iteration answers no new discrete states needed, no termination, and a next event time
   after the current time: for the sampled FMUs exactly t_start + (k + 1) Ts after sample k (a
   second iteration at the same time answers the same), for the plant within one sensor period;
   fmi*EnterEventMode past a due sample of a sampled FMU (more than the grid tolerance), or
   fmi*SetTime past it in Event Mode before the event iteration, is Error (the sample was skipped);
6. every output read after an accepted event iteration with finite inputs is finite.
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
from typing import Dict, List, Optional

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, fmi2EventInfo
from fmpy.fmi3 import FMU3Model, fmi3LogMessageCallback
from hypothesis import strategies as st

from fmi_fuzz_model import GRID_TOLERANCE, INIT, INSTANTIATED, TERMINATED, PropertyFailure, bad_real, run_batches, \
    integer_values, parameter_valid, real_values
from hpdob_fmu.core import fmu_variables
from hpdob_fmu.cosim import fmi_logging

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
EVENT, CONTINUOUS, ERROR_STATE = "eventMode", "continuousTimeMode", "error"
LIVE = (INSTANTIATED, INIT, EVENT, CONTINUOUS, TERMINATED)

LEGAL: Dict[str, frozenset] = {
    # Model Exchange, FMI 2.0 section 3.2.3 and FMI 3.0 section 3.2: the states in which each call is
    # allowed in both standards (the masks of modelica/Reference-FMUs and of QTronic's fmuTemplate agree)
    "setup": frozenset({INSTANTIATED}), "enter_init": frozenset({INSTANTIATED}), "exit_init": frozenset({INIT}),
    "enter_event": frozenset({CONTINUOUS}), "update": frozenset({EVENT}), "enter_ct": frozenset({EVENT}),
    "completed": frozenset({CONTINUOUS}), "set_time": frozenset({EVENT, CONTINUOUS}),
    "set_states": frozenset({CONTINUOUS}),
    "get_states": frozenset({INIT, EVENT, CONTINUOUS, TERMINATED}),
    "get_indicators": frozenset({INIT, EVENT, CONTINUOUS, TERMINATED}),
    "get_derivatives": frozenset({EVENT, CONTINUOUS, TERMINATED}),
    "get_nominals": frozenset({EVENT, CONTINUOUS, TERMINATED}),
    "terminate": frozenset({EVENT, CONTINUOUS}), "get": frozenset({INIT, EVENT, CONTINUOUS, TERMINATED}),
    "do_step": frozenset(),
}
EITHER: Dict[str, frozenset] = {
    # where the references differ: fmi*EnterEventMode in Event Mode, fmi2SetTime in Instantiated,
    # the array getters in Initialization Mode (FMI 3.0) or Instantiated (nominals)
    "enter_event": frozenset({EVENT}), "set_time": frozenset({INSTANTIATED}),
    "get_derivatives": frozenset({INIT}), "get_nominals": frozenset({INSTANTIATED, INIT}),
}
EITHER_FMI3 = {"get": frozenset({INSTANTIATED})}
"""FMI 3.0 only: the getters in Instantiated (the native FMI 3.0 layer answers them, as under Co-Simulation)."""
ERROR_STATE_ANSWERS = frozenset({"get", "get_states", "get_indicators", "get_derivatives", "get_nominals"})
"""Getters FMI allows in the error state (for debugging): either status, never a crash."""

TIME_KINDS = ["due"] * 5 + ["before", "between", "skip", "same", "nan", "inf"]


class Api:
    """The raw Model Exchange calls of one FMI version, by neutral name."""

    def __init__(self, name: str, fmu_path: str) -> None:
        self.md = read_model_description(fmu_path)
        self.version = int(self.md.fmiVersion[0])
        self.directory = extract(fmu_path)
        identifier = self.md.modelExchange.modelIdentifier
        model = FMU2Model if self.version == 2 else FMU3Model
        self.holder = model(guid=self.md.guid, unzipDirectory=self.directory, modelIdentifier=identifier)
        self.f = self.holder._functions
        self.p = f"fmi{self.version}"
        self.messages: List[str] = []
        if self.version == 2:
            self.callbacks, _ = fmi_logging.callbacks(lambda _n, _s, _c, message: self.messages.append(
                message.decode(errors="replace") if message else ""))
            self.resources = Path(self.directory, "resources").as_uri().encode()
        else:
            self.logger = fmi3LogMessageCallback(lambda _e, _s, _c, message: self.messages.append(
                message.decode(errors="replace") if message else ""))
            self.resources = (str(Path(self.directory, "resources")) + "/").encode()

    def instantiate(self):
        if self.version == 2:
            return self.f["fmi2Instantiate"](b"me", 0, self.md.guid.encode(), self.resources,
                                             ctypes.byref(self.callbacks), 0, 1)  # fmi2ModelExchange = 0
        return self.f["fmi3InstantiateModelExchange"](b"me", self.md.guid.encode(), self.resources, False, True,
                                                      None, self.logger)

    def call(self, c, function: str, *args) -> int:
        return self.f[self.p + function](c, *args)

    def update(self, c):
        """(status, need_update, terminate, next_defined, next_time)."""
        if self.version == 2:
            info = fmi2EventInfo()
            status = self.call(c, "NewDiscreteStates", ctypes.byref(info))
            return (status, info.newDiscreteStatesNeeded, info.terminateSimulation, info.nextEventTimeDefined,
                    info.nextEventTime)
        flags = [ctypes.c_bool() for _ in range(5)]
        next_time = ctypes.c_double()
        status = self.call(c, "UpdateDiscreteStates", *(ctypes.byref(x) for x in flags), ctypes.byref(next_time))
        return status, flags[0].value, flags[1].value, flags[4].value, next_time.value

    def array(self, c, kind: str, n: int):
        name = {"get_states": "GetContinuousStates", "get_indicators": "GetEventIndicators",
                "get_nominals": "GetNominalsOfContinuousStates",
                "get_derivatives": "GetDerivatives" if self.version == 2 else "GetContinuousStateDerivatives"}[kind]
        values = (ctypes.c_double * max(n, 1))()
        return self.call(c, name, values, n), list(values)[:n]

    def set_values(self, c, kind: str, vr: int, value) -> int:
        vrs = (ctypes.c_uint * 1)(vr)
        if self.version == 2:
            ctype, function = {"Real": (ctypes.c_double, "SetReal"), "Integer": (ctypes.c_int, "SetInteger"),
                               "Boolean": (ctypes.c_int, "SetBoolean")}[kind]
            return self.call(c, function, vrs, 1, (ctype * 1)(value))
        ctype = {"Float64": ctypes.c_double, "Int32": ctypes.c_int32, "Int64": ctypes.c_int64,
                 "Boolean": ctypes.c_bool}[kind]
        return self.call(c, f"Set{kind}", vrs, 1, (ctype * 1)(value), 1)

    def get_reals(self, c, vrs: List[int]):
        values = (ctypes.c_double * max(len(vrs), 1))()
        refs = (ctypes.c_uint * max(len(vrs), 1))(*vrs)
        if self.version == 2:
            return self.call(c, "GetReal", refs, len(vrs), values), list(values)[:len(vrs)]
        return self.call(c, "GetFloat64", refs, len(vrs), values, len(vrs)), list(values)[:len(vrs)]

    def do_step(self, c, t: float, h: float) -> int:
        """fmi*DoStep, which fmpy's Model Exchange classes do not load: straight from the library."""
        function = getattr(self.holder.dll, f"{self.p}DoStep")
        function.restype = ctypes.c_int
        if self.version == 2:
            function.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
            return function(c, t, h, 1)
        function.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool] + \
            [ctypes.POINTER(ctypes.c_bool)] * 3 + [ctypes.POINTER(ctypes.c_double)]
        flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()]
        return function(c, t, h, True, *(ctypes.byref(x) for x in flags), ctypes.byref(ctypes.c_double()))

    def state_function(self, verb: str) -> str:
        word = "FMUstate" if self.version == 2 else "FMUState"
        return {"get": f"Get{word}", "set": f"Set{word}", "free": f"Free{word}", "size": f"Serialized{word}Size",
                "serialize": f"Serialize{word}",
                "deserialize": "DeSerializeFMUstate" if self.version == 2 else "DeserializeFMUState"}[verb]


class Fuzzer:
    """Draws and performs the calls of one example; the model of what a correct FMU holds."""

    OVERFLOWING = ("NewDiscreteStates", "UpdateDiscreteStates", "GetReal", "get_derivatives")
    CALLS = ["setup", "enter_init", "exit_init", "enter_event", "update", "enter_ct", "completed", "set_time",
             "set_states", "get_states", "get_indicators", "get_derivatives", "get_nominals", "terminate", "reset",
             "set", "get", "do_step", "state", "serialize"]

    def __init__(self, name: str, fmu_path: str) -> None:
        self.api = Api(name, fmu_path)
        self.version = self.api.version
        self.declared = {v.name: v for v in fmu_variables.native_variables(fmu_variables.FMUS[name])}
        self.variables = [v for v in self.api.md.modelVariables if v.name in self.declared]
        self.outputs = [v.valueReference for v in self.variables if v.causality == "output"
                        and v.type in ("Real", "Float64")]
        self.nx = len(self.api.md.derivatives)
        self.nz = self.api.md.numberOfEventIndicators or 0
        self.sampled = fmu_variables.FMUS[name].fixed_step  # time events at t_start + k Ts
        self.period_name = "Ts" if self.sampled else "sensor_period"
        self.stats: Counter = Counter()
        self.statuses: Counter = Counter()

    # -- one sequence ----------------------------------------------------------------------------------

    def run(self, data) -> None:
        self.stats["sequences"] += 1
        self.c = self.api.instantiate()
        if not self.c:
            raise PropertyFailure(f"{self.api.p} Model Exchange instantiation returned NULL for a valid call: "
                                  f"{self.api.messages[-1:]}")
        self.fmu_states: List[tuple] = []
        self._fresh()
        try:
            if data.draw(st.integers(0, 2), label="standard start") > 0:
                self._standard_start(data)
            for _ in range(data.draw(st.integers(1, 40), label="length")):
                call = data.draw(st.sampled_from(self._likely()) if data.draw(st.integers(0, 9)) < 9 else
                                 st.sampled_from(self.CALLS), label="call")
                getattr(self, "call_" + call)(data)
                self.stats["calls"] += 1
        finally:
            for pointer, _ in self.fmu_states:
                self.api.call(self.c, self.api.state_function("free"), ctypes.byref(ctypes.c_void_p(pointer)))
            self.api.call(self.c, "FreeInstance")

    def _standard_start(self, data) -> None:
        """What an importer does first: initialization at t = 0, the initial event iteration, then
        Continuous-Time Mode (each call checked as any other)."""
        if self.version == 2:
            self._expect("SetupExperiment", self._call("SetupExperiment", 0, 0.0, 0.0, 0, 0.0), True)
            self._expect("EnterInitializationMode", self._call("EnterInitializationMode"), True)
        else:
            self._expect("EnterInitializationMode", self._call("EnterInitializationMode", False, 0.0, 0.0, False,
                                                               0.0), True)
        self.state = INIT
        for call in (self.call_exit_init, self.call_update, self.call_enter_ct):
            call(data)
        self.stats["calls"] += 5 - self.version

    def _fresh(self) -> None:
        self.state = INSTANTIATED
        self.values = {v.name: v.start for v in self.declared.values() if v.causality != "output"}
        self.start, self.time, self.k, self.next_event = 0.0, 0.0, 0, None
        self.poisoned = False  # a non-finite input or state was accepted: later results may be refused
        self.iterated = False  # an event iteration was accepted in this Event Mode
        self.uncertain = False  # the time changed in Event Mode: the schedule is not checked until a reset

    def _model(self) -> dict:
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.__dict__.items()
                if k in ("state", "values", "start", "time", "k", "next_event", "poisoned", "uncertain", "iterated")}

    def _likely(self) -> List[str]:
        # each state's likely calls, with one or two it forbids (to reach the refusals of every call)
        return {INSTANTIATED: ["setup", "enter_init", "enter_init", "set", "set", "enter_event"],
                INIT: ["exit_init", "exit_init", "set", "set", "get", "get_states", "completed", "enter_ct", "update"],
                EVENT: ["update", "update", "update", "enter_ct", "enter_ct", "set", "get", "state", "completed",
                        "set_states"],
                CONTINUOUS: ["set_time", "set_time", "enter_event", "enter_event", "set_states", "set_states",
                             "get_derivatives",
                             "completed", "set", "get", "state", "state", "serialize", "terminate", "do_step", "update",
                             "enter_ct"],
                TERMINATED: ["get", "reset"], ERROR_STATE: ["reset", "reset", "get"]}[self.state]

    @property
    def period(self) -> float:
        return self.values[self.period_name]

    def _call(self, function: str, *args) -> int:
        before = len(self.api.messages)
        status = self.api.call(self.c, function, *args)
        return self._seen(function, status, before)

    def _seen(self, function: str, status: int, before: int) -> int:
        self.statuses[f"{function}:{status}"] += 1
        self.new_message = self.api.messages[-1] if len(self.api.messages) > before else ""
        if status not in (OK, ERROR):
            raise PropertyFailure(f"{function} in state {self.state} returned {status} (only OK or Error are "
                                  f"expected): {self.new_message}")
        return status

    def _legal(self, call: str) -> Optional[bool]:
        """True: allowed; False: forbidden; None: either (the references differ, or the error state's getters)."""
        if self.state == ERROR_STATE:
            return None if call in ERROR_STATE_ANSWERS else False
        if self.state in EITHER.get(call, ()) or (self.version == 3 and self.state in EITHER_FMI3.get(call, ())):
            return None
        return self.state in LEGAL[call]

    def _expect(self, function: str, status: int, legal: Optional[bool], why: str = "") -> None:
        """Property 3 (and 4 on a refusal)."""
        if legal and status == ERROR and "finite" in self.new_message and function in self.OVERFLOWING:
            legal = None  # extreme (in-bounds) values: a result overflows, refused as under Co-Simulation
            self.stats["refused_overflows"] += 1
        if legal is None:
            self.stats["either"] += 1
        elif legal and status != OK:
            raise PropertyFailure(f"{function} ({why}) in state {self.state} was refused: {self.new_message}")
        elif not legal and (status != ERROR or not self.new_message):
            raise PropertyFailure(f"{function} ({why}) in state {self.state} returned {status} with message "
                                  f"{self.new_message!r}, expected Error and a message")
        if status == ERROR:
            self._error_state(function)

    def _error_state(self, function: str) -> None:
        self.stats["refusals"] += 1
        self.state = ERROR_STATE
        for probe, args in (("EnterEventMode", ()), ("SetTime", (self.time,)), ("EnterContinuousTimeMode", ())):
            status = self._call(probe, *args)
            if status != ERROR:
                raise PropertyFailure(f"after {function} was refused, {self.api.p}{probe} in the error state "
                                      f"returned {status}, expected Error")

    # -- life cycle ------------------------------------------------------------------------------------

    def call_setup(self, data) -> None:
        if self.version == 3:
            return self.call_enter_init(data)
        start = data.draw(st.sampled_from([0.0, 0.0, 0.5, -1.0]), label="start")
        status = self._call("SetupExperiment", 0, 0.0, start, 0, 0.0)
        self._expect("SetupExperiment", status, self._legal("setup"), f"start={start!r}")
        if status == OK:
            self.start = self.time = start

    def call_enter_init(self, data) -> None:
        if self.version == 2:
            status = self._call("EnterInitializationMode")
            valid = True
        else:
            start = data.draw(st.sampled_from([0.0, 0.0, 0.5, -1.0, math.nan]), label="start")
            valid = math.isfinite(start)
            status = self._call("EnterInitializationMode", False, 0.0, start, False, 0.0)
        legal = self._legal("enter_init")
        self._expect("EnterInitializationMode", status, legal and valid if legal is not None else None)
        if status == OK:
            if self.version == 3:
                self.start = self.time = start
            self.state = INIT

    def call_exit_init(self, data) -> None:
        invalid = [v.name for v in self.declared.values()
                   if v.causality == "parameter" and not parameter_valid(v, self.values[v.name])]
        status = self._call("ExitInitializationMode")
        legal = self._legal("exit_init")
        if legal and invalid:
            if status != ERROR or not any(name in self.new_message for name in invalid):
                raise PropertyFailure(f"ExitInitializationMode with invalid {invalid} returned {status}, message "
                                      f"{self.new_message!r}: expected Error naming the parameter")
            self.stats["refused_parameters"] += 1
            return self._error_state("ExitInitializationMode")
        if legal and status == ERROR:  # parameters in bounds whose results overflow (as under Co-Simulation)
            self.stats["refused_in_bounds_parameters"] += 1
            return self._error_state("ExitInitializationMode")
        self._expect("ExitInitializationMode", status, legal)
        if status == OK:
            self.state, self.k, self.time, self.next_event = EVENT, 0, self.start, self.start
            self.uncertain = self.iterated = False

    def call_terminate(self, data) -> None:
        status = self._call("Terminate")
        self._expect("Terminate", status, self._legal("terminate"))
        if status == OK:
            self.state = TERMINATED

    def call_reset(self, data) -> None:
        status = self._call("Reset")
        self._expect("Reset", status, True, f"from {self.state}")
        self._fresh()
        self.stats["resets"] += 1

    def call_do_step(self, data) -> None:
        before = len(self.api.messages)
        status = self._seen("DoStep", self.api.do_step(self.c, self.time, 1e-4), before)
        self._expect("DoStep", status, False, "a Model Exchange instance")

    # -- time and events -------------------------------------------------------------------------------

    def _due(self) -> float:
        """The time of the next event the model expects."""
        return self.next_event if self.next_event is not None else self.start

    def call_set_time(self, data) -> None:
        due, h = self._due(), self.period if math.isfinite(self.period) and self.period > 0 else 1e-4
        kind = data.draw(st.sampled_from(TIME_KINDS), label="time")
        t = {"due": due, "before": due - 0.5 * h, "between": due + 0.5 * h, "skip": due + 2 * h, "same": self.time,
             "nan": math.nan, "inf": math.inf}[kind]
        status = self._call("SetTime", t)
        legal = self._legal("set_time")
        if not math.isfinite(t) and legal:
            legal = None  # the protocol accepts any finite time; a non-finite one may be refused
        past = math.isfinite(t) and t > self._due() + GRID_TOLERANCE * self.period
        if legal and self.state == EVENT and not self.iterated and past and self.sampled and not self.uncertain:
            legal = False  # the events of an Event Mode are those of its time: the due sample skipped
            self.stats["set_time_past_due_in_event_mode"] += 1
        if self.state == EVENT and status == OK and t != self.time:
            self.uncertain = True  # a new time in Event Mode: what the FMU makes of it is not modelled
        self._expect("SetTime", status, legal, f"{kind} t={t!r}")
        if status == OK:
            self.time = t
            self.stats["set_times"] += 1

    def _past_due(self) -> bool:
        """Whether the current time is past the due sample by more than the grid tolerance."""
        return self.time > self._due() + GRID_TOLERANCE * self.period

    def call_enter_event(self, data) -> None:
        status = self._call("EnterEventMode")
        legal = self._legal("enter_event")
        why = f"t={self.time!r}, event due at {self._due()!r}"
        if legal and (self.uncertain or self.poisoned or not math.isfinite(self.time)):
            legal = None
        elif legal and self._past_due():
            legal = False if self.sampled else None  # a skipped sample: Error (the plant: not specified)
            why += " (skipped)"
        self._expect("EnterEventMode", status, legal, why)
        if status == OK:  # from Event Mode too: a new event instant, to be iterated
            self.stats["events"] += self.state == CONTINUOUS
            self.state, self.iterated = EVENT, False

    def call_update(self, data) -> None:
        before = len(self.api.messages)
        status, need, terminate, defined, next_time = self.api.update(self.c)
        function = "NewDiscreteStates" if self.version == 2 else "UpdateDiscreteStates"
        self._seen(function, status, before)
        legal = self._legal("update")
        if legal and (self.poisoned or self.uncertain or self._past_due()):
            legal = None
        self._expect(function, status, legal, f"t={self.time!r}")
        if status != OK or self.state != EVENT:
            return
        if need or terminate or not defined:
            raise PropertyFailure(f"{function} at t={self.time!r} answered need={need} terminate={terminate} "
                                  f"nextEventTimeDefined={defined}: expected false, false, true")
        tolerance = GRID_TOLERANCE * self.period
        due_now = abs(self.time - self._due()) <= tolerance
        if self.sampled and not self.uncertain:
            k = self.k + 1 if due_now else self.k
            expected = self.start + k * self.period
            if not math.isclose(next_time, expected, rel_tol=1e-12, abs_tol=1e-9 * self.period):
                raise PropertyFailure(f"{function} at t={self.time!r} after sample {k - 1} answered nextEventTime "
                                      f"{next_time!r}, expected t_start + {k} Ts = {expected!r}")
            self.k = k
        elif not self.uncertain and not (self.time < next_time <= self.time + self.period + tolerance):
            raise PropertyFailure(f"{function} at t={self.time!r} answered nextEventTime {next_time!r}: expected "
                                  f"after the current time, within one sensor period {self.period!r}")
        self.next_event, self.iterated = next_time, True
        self.stats["event_iterations"] += 1
        if not self.poisoned:
            self._outputs_finite(function)

    def call_enter_ct(self, data) -> None:
        status = self._call("EnterContinuousTimeMode")
        legal = self._legal("enter_ct")
        if legal and not self.iterated:
            legal = None  # FMI: the event iteration comes first; the FMU may refuse (or drop or take the sample)
        self._expect("EnterContinuousTimeMode", status, legal)
        if status == OK:
            self.uncertain = self.uncertain or not self.iterated
            self.state = CONTINUOUS

    def call_completed(self, data) -> None:
        event, terminate = ctypes.c_int(), ctypes.c_int()
        if self.version == 3:
            event, terminate = ctypes.c_bool(), ctypes.c_bool()
        status = self._call("CompletedIntegratorStep", 1 if self.version == 2 else True, ctypes.byref(event),
                            ctypes.byref(terminate))
        self._expect("CompletedIntegratorStep", status, self._legal("completed"))
        if status == OK and (event.value or terminate.value):
            raise PropertyFailure(f"CompletedIntegratorStep answered enterEventMode={event.value} "
                                  f"terminateSimulation={terminate.value}: the FMUs have no step events")

    # -- continuous states ------------------------------------------------------------------------------

    def _length(self, data, n: int) -> int:
        return data.draw(st.sampled_from([n] * 5 + [n + 1, max(n - 1, 0) if n else 1, 7]), label="n")

    def call_set_states(self, data) -> None:
        n = self._length(data, self.nx)
        finite = st.floats(-10, 10)
        values = data.draw(st.lists(st.one_of(finite, finite, finite, st.sampled_from([0.0, math.nan, math.inf, 1e300])),
                                    min_size=n, max_size=n), label="x")
        status = self._call("SetContinuousStates", (ctypes.c_double * max(n, 1))(*values), n)
        legal = self._legal("set_states")
        finite = all(math.isfinite(x) for x in values)
        if legal and n == self.nx and not finite:
            legal = None  # the protocol leaves non-finite states to the FMU (refused now, or when used)
        self._expect("SetContinuousStates", status, legal and n == self.nx if legal is not None else None,
                     f"n={n} of {self.nx}")
        if status == OK and not finite:
            self.poisoned = True

    def _array(self, data, kind: str, n_declared: int) -> None:
        n = self._length(data, n_declared)
        before = len(self.api.messages)
        status, values = self.api.array(self.c, kind, n)
        self._seen(kind, status, before)
        legal = self._legal(kind)
        if legal and kind == "get_derivatives" and self.poisoned:
            legal = None
        self._expect(kind, status, legal and n == n_declared if legal is not None else None, f"n={n} of {n_declared}")
        if status == OK and kind == "get_nominals" and not all(x == 1.0 for x in values):
            raise PropertyFailure(f"the nominals of the continuous states are {values}, declared 1.0")
        self.stats[f"{kind}_calls"] += 1

    def call_get_states(self, data) -> None:
        self._array(data, "get_states", self.nx)

    def call_get_derivatives(self, data) -> None:
        self._array(data, "get_derivatives", self.nx)

    def call_get_nominals(self, data) -> None:
        self._array(data, "get_nominals", self.nx)

    def call_get_indicators(self, data) -> None:
        self._array(data, "get_indicators", self.nz)

    # -- values -------------------------------------------------------------------------------------------

    def call_set(self, data) -> None:
        reals = "Real" if self.version == 2 else "Float64"
        settable = [v for v in self.variables if v.causality in ("parameter", "input")]
        target = data.draw(st.sampled_from(settable), label="target")
        declared = self.declared[target.name]
        if target.type == reals:
            if target.name == self.period_name:
                value = data.draw(st.sampled_from([declared.start, 2 * declared.start, 0.5 * declared.start,
                                                   -declared.start, 0.0, math.nan]), label="value")
            else:
                value = data.draw(real_values(declared), label="value")
        elif target.type == "Boolean":
            value = data.draw(st.booleans(), label="value")
        else:
            value = data.draw(integer_values(declared), label="value")
        status = self._call_set(target.type, target.valueReference, value)
        if declared.causality == "parameter":
            allowed = self.state in (INSTANTIATED, INIT)
            bad = not parameter_valid(declared, value)
        else:
            allowed = self.state in (INSTANTIATED, INIT, EVENT, CONTINUOUS)
            bad = bad_real(value)  # non-finite, or so large that results overflow
        legal = None if (allowed and bad) else allowed  # a bad value: refused now or when used
        self._expect(f"Set {target.name}", status, legal, f"{target.name}={value!r}")
        if status == OK:
            self.values[target.name] = value
            if declared.causality == "input" and bad:
                self.poisoned = True

    def _call_set(self, kind: str, vr: int, value) -> int:
        before = len(self.api.messages)
        return self._seen(f"Set{kind}", self.api.set_values(self.c, kind, vr, value), before)

    def call_get(self, data) -> None:
        before = len(self.api.messages)
        status, _ = self.api.get_reals(self.c, self.outputs)
        self._seen("GetReal", status, before)
        legal = self._legal("get")
        if legal and self.state == EVENT and (self.poisoned or self.uncertain):
            legal = None  # a get in Event Mode takes the due sample from the inputs
        self._expect("GetReal", status, legal, "outputs")

    def _outputs_finite(self, where: str) -> None:
        before = len(self.api.messages)
        status, values = self.api.get_reals(self.c, self.outputs)
        self._seen("GetReal", status, before)
        if status != OK or not all(math.isfinite(x) for x in values):
            raise PropertyFailure(f"after {where}: outputs {values} (status {status}): {self.new_message}")

    # -- FMU states ------------------------------------------------------------------------------------------

    def call_state(self, data) -> None:
        """Get an FMU state, or set (then free) a saved one: the model goes back to its saved copy."""
        if self.fmu_states and data.draw(st.integers(0, 2), label="restore") > 0:
            pointer, model = self.fmu_states.pop(data.draw(st.integers(0, len(self.fmu_states) - 1), label="which"))
            status = self._call(self.api.state_function("set"), ctypes.c_void_p(pointer))
            self._expect("SetFMUState", status, None if self.state == ERROR_STATE else True)
            if status == OK:
                self.__dict__.update({k: (dict(v) if isinstance(v, dict) else v) for k, v in model.items()})
                self.stats["restores"] += 1
            self._call(self.api.state_function("free"), ctypes.byref(ctypes.c_void_p(pointer)))
            return
        pointer = ctypes.c_void_p()
        status = self._call(self.api.state_function("get"), ctypes.byref(pointer))
        self._expect("GetFMUState", status, None if self.state == ERROR_STATE else True)
        if status == OK:
            self.fmu_states.append((pointer.value, self._model()))
            self.stats["state_calls"] += 1

    def call_serialize(self, data) -> None:
        if not self.fmu_states:
            return self.call_state(data)
        pointer, model = self.fmu_states[-1]
        size = ctypes.c_size_t()
        status = self._call(self.api.state_function("size"), ctypes.c_void_p(pointer), ctypes.byref(size))
        self._expect("SerializedFMUStateSize", status, True)
        if status != OK:
            return
        blob = ((ctypes.c_char if self.version == 2 else ctypes.c_uint8) * max(size.value, 1))()
        self._expect("SerializeFMUState", self._call(self.api.state_function("serialize"), ctypes.c_void_p(pointer),
                                                     blob, size.value), True)
        cut = data.draw(st.sampled_from([size.value, size.value, size.value // 2]), label="length")
        restored = ctypes.c_void_p()
        status = self._call(self.api.state_function("deserialize"), blob, cut, ctypes.byref(restored))
        self._expect("DeserializeFMUState", status, cut == size.value, f"{cut} of {size.value} bytes")
        if status == OK:
            self.fmu_states.append((restored.value, model))
            self.stats["state_calls"] += 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("name")
    parser.add_argument("fmu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--min-batches", type=int, default=1, help="batches to run even past --seconds")
    args = parser.parse_args(argv)
    fuzzer = Fuzzer(args.name, args.fmu)
    began = time.monotonic()
    batches, failure = run_batches(fuzzer.run, args.seed, args.batch, args.seconds, args.min_batches)
    shutil.rmtree(fuzzer.api.directory, ignore_errors=True)
    print(json.dumps({"fmu": args.name, "fmi": fuzzer.version, "interface": "ModelExchange", "batches": batches,
                      "seconds": round(time.monotonic() - began, 2), "failure": failure, **dict(fuzzer.stats),
                      "statuses": dict(sorted(fuzzer.statuses.items()))}))
    return 0 if failure is None else 1


if __name__ == "__main__":
    sys.exit(main())
