"""The model half of the FMI fuzz driver (``fmi_fuzz_driver.py``): FMI 2.0 Co-Simulation states and
the calls each allows, the FMU library with raw calls and one logger, snapshots of every variable,
the bookkeeping of what a correct FMU holds, and the value strategies."""

from __future__ import annotations

import ctypes
import math
import struct
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Tuple

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from hypothesis import strategies as st

from hpdob_fmu.core import fmu_variables
from hpdob_fmu.cosim import fmi_logging
from hpdob_fmu.fmu_src.timing import GRID_TOLERANCE, STEP_RTOL, TIME_RTOL  # noqa: F401  (the FMUs' tolerances)

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
INSTANTIATED, INIT, STEP, TERMINATED = "instantiated", "initializationMode", "stepComplete", "terminated"
LIVE = frozenset({INSTANTIATED, INIT, STEP, TERMINATED})
GETTABLE = frozenset({INIT, STEP, TERMINATED})
SETTABLE = frozenset({INSTANTIATED, INIT, STEP})

ALLOWED: Dict[str, frozenset] = {
    # FMI 2.0 Co-Simulation, section 4.2.4: the states in which the master may call each function
    # (the table of the standard; the same masks as modelica/Reference-FMUs' fmi2Functions.c).
    # stepFailed is not listed: a refused doStep of these FMUs leaves them in stepComplete at the
    # end of the last accepted step (the refusal rolls back), see docs/reliability.md.
    "fmi2SetupExperiment": frozenset({INSTANTIATED}),
    "fmi2EnterInitializationMode": frozenset({INSTANTIATED}),
    "fmi2ExitInitializationMode": frozenset({INIT}),
    "fmi2Terminate": frozenset({STEP}),
    "fmi2Reset": LIVE,
    "fmi2GetReal": GETTABLE, "fmi2GetInteger": GETTABLE, "fmi2GetBoolean": GETTABLE, "fmi2GetString": GETTABLE,
    "fmi2SetReal": SETTABLE, "fmi2SetInteger": SETTABLE, "fmi2SetBoolean": SETTABLE, "fmi2SetString": SETTABLE,
    "fmi2GetFMUstate": LIVE, "fmi2SetFMUstate": LIVE, "fmi2FreeFMUstate": LIVE,
    "fmi2SerializedFMUstateSize": LIVE, "fmi2SerializeFMUstate": LIVE, "fmi2DeSerializeFMUstate": LIVE,
    "fmi2DoStep": frozenset({STEP}),
    "fmi2SetDebugLogging": LIVE,
    "fmi2GetRealStatus": frozenset({STEP, TERMINATED}),
}
UNSUPPORTED = ("fmi2GetStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
               "fmi2CancelStep", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
               "fmi2GetDirectionalDerivative")
"""Functions PythonFMU 0.7.0 answers without the slave (capability flags false, no asynchronous
steps): a status above ``fmi2Warning``, except ``fmi2GetBooleanStatus(fmi2Terminated)``."""

LAST_SUCCESSFUL_TIME, TERMINATED_KIND = 2, 3  # fmi2StatusKind fmi2LastSuccessfulTime, fmi2Terminated

NAN, INF = math.nan, math.inf
SPECIAL_REALS = (NAN, INF, -INF, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324, 0.0, -0.0,
                 1e-300, -1e300, 1e20, -1e20, -1.0, 1e-9)
SPECIAL_INTEGERS = (0, 1, 2, 3, -1, 7, 2**31 - 1, -(2**31), 1000, 4096)
WORK_PARAMETERS = {"n_substeps": 64}
"""Integer parameters whose value is work per step: fuzzed only up to this value (the declared
maximum of n_substeps, 10000 sub-steps, is ~13 ms per step: too slow for thousands of fuzzed calls)."""


class Profile(NamedTuple):
    """What a flavour's FMUs must answer where FMI 2.0 leaves the FMU a choice, or where PythonFMU
    0.7.0's C++ layer answers before the slave's code runs (``python fmi_fuzz_driver.py --flavour``).

    ``pythonfmu`` keeps the documented limits of that layer (README, reliability section);
    ``native`` is what the C FMUs promise: exactly ``fmi2Error`` for every refusal (never
    ``fmi2Discard`` or ``fmi2Fatal``), FMI's error state after it (the driver checks a step is then
    refused, that the values are still the last good ones, and recovers with ``fmi2SetFMUstate``
    of a state saved before the call), ``fmi2Terminated`` never true before ``fmi2Terminate``,
    ``fmi2LastSuccessfulTime`` exact, corrupt FMU states refused, messages with logging off too.
    """

    name: str
    refusals: frozenset  # the statuses a refusal may have
    error_state: bool  # a refusal puts the instance into FMI's error state
    strict_status_queries: bool  # fmi2Get*Status as the standard says (no PythonFMU limitations)
    corruptions: Tuple[str, ...]  # of serialized FMU states (see the driver's call_deserialize)
    lazy_state_check: bool  # a corrupt serialized state may be accepted until it is set
    quiet_category_filter: bool  # with a log-category filter, some refusals are not logged


PROFILES: Dict[str, Profile] = {
    "pythonfmu": Profile("pythonfmu", frozenset({DISCARD, ERROR, FATAL}), False, False,
                         ("truncate", "garbage", "not-a-dict", "other-fmu", "empty", "printf"), True, True),
    "native": Profile("native", frozenset({ERROR}), True, True,
                      ("truncate", "garbage", "other-fmu", "empty", "header", "long"), False, False),
}


def profile_of(fmu_path: str) -> Profile:
    """The profile of an FMU's flavour: ``native`` for FMUs that carry their C sources."""
    import zipfile

    with zipfile.ZipFile(fmu_path) as archive:
        native = any(n.startswith("sources/") for n in archive.namelist())
    return PROFILES["native" if native else "pythonfmu"]


class PropertyFailure(AssertionError):
    """A violated property: the message says which call, in which state, and what was expected."""


# -- the FMU library, its callbacks and instances -----------------------------------------------------


class Library:
    """The FMU's shared library (loaded once), its raw C functions and one logger for all instances.

    Parameters
    ----------
    name : str
        Model identifier of the FMU.
    fmu_path : str
        The ``.fmu`` file; it is extracted once.
    """

    def __init__(self, name: str, fmu_path: str) -> None:
        self.name = name
        self.md = read_model_description(fmu_path)
        self.directory = extract(fmu_path)
        self.resources = Path(self.directory, "resources").as_uri().encode()
        self.holder = FMU2Slave(guid=self.md.guid, unzipDirectory=self.directory, modelIdentifier=name)
        self.f = self.holder._functions
        self.logs: Dict[str, List[Tuple[int, str]]] = {}
        self.callbacks, _ = fmi_logging.callbacks(self._log)  # the process's one FMI logger
        self.variables = list(self.md.modelVariables)
        self.by_type = {kind: [v for v in self.variables if v.type == kind] for kind in ("Real", "Integer", "Boolean")}
        self.declared = {v.name: v for v in fmu_variables.native_variables(fmu_variables.FMUS[name])}
        self.fixed_step = fmu_variables.FMUS[name].fixed_step
        self.counter = 0
        self.script = None  # a fmi_call_script.ScriptWriter that also writes every call, or None

    def _log(self, instance_name, status, category, message) -> None:
        key = instance_name.decode(errors="replace") if instance_name else ""
        self.logs.setdefault(key, []).append((status, message.decode(errors="replace") if message else ""))

    def instantiate(self, role: str, guid: Optional[bytes] = None, kind: int = 1) -> "Instance":
        """A new instance named ``<role>%s%n#<n>`` (unique; the ``%`` test that no message reaches the
        printf-style FMI logger unescaped); raises if fmi2Instantiate returned NULL."""
        self.counter += 1
        name = f"{role}%s%n#{self.counter}"
        component = self.f["fmi2Instantiate"](name.encode(), kind, guid or self.md.guid.encode(), self.resources,
                                              ctypes.byref(self.callbacks), 0, 1)
        if self.script is not None and guid is None and kind == 1:
            self.script.instantiated(name, 1, bool(component))
        if not component:
            raise PropertyFailure(f"fmi2Instantiate({name!r}) returned NULL for a valid call")
        return Instance(self, name, component)


class Instance:
    """One live FMU instance: raw calls that return the FMI status, and its log messages."""

    def __init__(self, library: Library, name: str, component) -> None:
        self.lib, self.name, self.c = library, name, component
        self.alive = True

    def call(self, function: str, *args) -> int:
        """Call ``function(c, *args)`` and return its status (and write it to the library's script)."""
        script = self.lib.script
        if script is None:
            return self.lib.f[function](self.c, *args)
        freed = args[0]._obj.value if function == "fmi2FreeFMUstate" else None  # the call clears it
        status = self.lib.f[function](self.c, *args)
        script.call(self.name, function, args, status, freed)
        return status

    def messages(self) -> List[Tuple[int, str]]:
        return self.lib.logs.setdefault(self.name, [])

    def last_message(self) -> str:
        messages = self.messages()
        return messages[-1][1] if messages else ""

    def new_message(self, before: int) -> str:
        """The last message logged since there were ``before`` messages, or ``""``."""
        messages = self.messages()
        return messages[-1][1] if len(messages) > before else ""

    def free(self) -> None:
        if self.alive:
            self.lib.f["fmi2FreeInstance"](self.c)
            if self.lib.script is not None:
                self.lib.script.freed(self.name)
            self.alive = False
            self.lib.logs.pop(self.name, None)


def vr_array(values: List[int]):
    """A ``fmi2ValueReference[]`` of ``values`` (never of length 0: FMI passes ``nvr`` apart)."""
    return (ctypes.c_uint * max(len(values), 1))(*values)


def as_bits(value: float) -> bytes:
    """The IEEE 754 bits of ``value``: ``NaN`` equals ``NaN``, ``0.0`` differs from ``-0.0``."""
    return struct.pack("<d", value)


def snapshot(inst: Instance) -> Tuple[int, tuple]:
    """Status and values of every variable, Reals as bit patterns (``NaN == NaN``, ``0.0 != -0.0``)."""
    out = []
    for kind, ctype, function in (("Real", ctypes.c_double, "fmi2GetReal"),
                                  ("Integer", ctypes.c_int, "fmi2GetInteger"),
                                  ("Boolean", ctypes.c_int, "fmi2GetBoolean")):
        variables = inst.lib.by_type[kind]
        if not variables:
            continue
        values = (ctype * len(variables))()
        status = inst.call(function, vr_array([v.valueReference for v in variables]), len(variables), values)
        if status > WARNING:
            return status, ()
        out += [as_bits(x) if kind == "Real" else int(x) for x in values]
    return OK, tuple(out)


# -- the model of one fuzzed instance ---------------------------------------------------------------------


class Model:
    """What a correct FMU holds after the calls it accepted: FMI state, values, time bookkeeping.

    Restored with FMU states (:meth:`copy`); reset to a fresh instance by ``fmi2Reset``.
    """

    def __init__(self, library: Library) -> None:
        self.state = INSTANTIATED
        self.values = {v.name: v.start for v in library.declared.values() if v.causality not in ("output", "local")}
        self.start_time = 0.0
        self.stop_time: Optional[float] = None
        self.k = 0  # fixed-step: next sample
        self.time = 0.0  # continuous: end of the last accepted step
        self.stepped = False

    def copy(self) -> "Model":
        other = Model.__new__(Model)
        other.__dict__ = {**self.__dict__, "values": dict(self.values)}
        return other


def parameter_valid(v: fmu_variables.Variable, value) -> bool:
    """Whether ``value`` satisfies the declaration of parameter ``v`` (finite, integral, bounds)."""
    if v.type == "Real" and not math.isfinite(value):
        return False
    if v.low is not None and (value <= v.low if v.low_open else value < v.low):
        return False
    if v.high is not None and (value >= v.high if v.high_open else value > v.high):
        return False
    return True


# -- Hypothesis strategies --------------------------------------------------------------------------------


def real_values(v) -> st.SearchStrategy:
    """Values for Real variable ``v``: its start, nearby and bound-straddling ones, specials, anything."""
    start = float(v.start) if v.start is not None else 0.0
    near = [start, start, start, start * 0.5, start * 1.1, -start, start + 0.1]
    if v.low is not None:
        near += [v.low, v.low - 0.5, v.low + 1e-3]
    if v.high is not None:
        near += [v.high, v.high + 0.5, v.high - 1e-3]
    typical = st.sampled_from(near)
    return st.one_of(typical, typical, typical, st.sampled_from(SPECIAL_REALS),
                     st.floats(allow_nan=True, allow_infinity=True), st.floats(min_value=-10.0, max_value=10.0))


def integer_values(v) -> st.SearchStrategy:
    cap = WORK_PARAMETERS.get(v.name)
    specials = [x for x in SPECIAL_INTEGERS if cap is None or x <= cap]
    start = int(v.start) if v.start is not None else 0
    return st.one_of(st.sampled_from([start, start + 1, max(start - 1, 0)]), st.sampled_from(specials),
                     st.integers(min_value=-(2**31), max_value=2**31 - 1 if cap is None else cap))


def bad_real(value: float) -> bool:
    return not math.isfinite(value) or abs(value) > 1e100
