"""Declared = actual: what an FMU's ``modelDescription.xml`` says against what its binary does.

A host that applies the declared start values (most tools do), or checks values against the declared
``min``/``max`` before it sets them, runs the FMU it reads about only if the two agree.  For one FMU
(any flavour, FMI 2.0 or 3.0, clocked or not), through fmpy:

* **Start values.** One instance in Initialization Mode, no value set: every parameter and input
  with a declared start reads back exactly that value.
* **Bounds.** For each declared ``min``/``max`` of a parameter, two probes, each on a fresh instance
  (the PythonFMU flavour answers a refusal with ``fmi2Fatal``): the value **at** the bound, set in
  Initialization Mode, must not be refused *by its bound* at ExitInitializationMode, and the value
  **just beyond** it (the next double outward; an Integer one step) must be refused.  FMI bounds are
  inclusive.  A refusal is the bound's when a logged message says ``<name> = <value> must ...`` (the
  one wording of :func:`hpdob_fmu.core.parameters.violation`, which every flavour logs); a value at
  its bound that the FMU refuses for another reason (``Jn = 5e-324`` makes the discretisation
  overflow with the default ``bn``) passes its bound all the same, and the probe accepts that.

:func:`check_declarations` gives one line per mismatch, naming the variable, e.g.
``g_o: declared start 0.2, the FMU reads back 0.15``; ``hpdob-fmu check`` prints them.
"""

from __future__ import annotations

import logging
import math
import re
import shutil
import tempfile
from pathlib import Path
from typing import Callable, List, NamedTuple

FMI_OK = 0


class Probe(NamedTuple):
    """One bound probe: ``value`` of ``variable`` set in Initialization Mode; ``status`` of
    ExitInitializationMode (or of the set) and the messages logged meanwhile."""

    variable: str
    value: object
    status: int
    messages: List[str]

    def refused_by_bound(self) -> bool:
        """Whether the FMU refused the value because of its bound (``<name> = <value> must ...``)."""
        pattern = re.compile(rf"(?<![\w.]){re.escape(self.variable)} = \S+ must ")
        return self.status != FMI_OK and any(pattern.search(m) for m in self.messages)


def _beyond(value, type_: str, outward: float):
    if type_ in ("Integer", "Int32"):
        return int(value) + (1 if outward > 0 else -1)
    return math.nextafter(float(value), outward)


def _typed(value: str, type_: str):
    if type_ == "Boolean":
        return value in (True, "true", "1", 1)
    return int(value) if type_ in ("Integer", "Int32") else float(value)


class _Session:
    """The FMU's binary loaded once through fmpy; :meth:`instance` opens a fresh instance."""

    def __init__(self, fmu: Path, unzip: str):
        from fmpy import read_model_description

        from ..cosim.clocks import input_clocks
        from ..cosim.fmi_calls import fmi_major, load_binary

        self.md = read_model_description(str(fmu))
        self.fmi3 = fmi_major(self.md) == 3
        self.event_mode = bool(input_clocks(self.md))
        if self.fmi3:
            from fmpy.fmi3 import FMU3Slave as Slave
        else:
            from fmpy.fmi2 import FMU2Slave as Slave
        self.slave = load_binary(Slave, guid=self.md.guid, unzipDirectory=unzip,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.md.modelName)

    def instance(self, messages: List[str]):
        """Instantiate, enter Initialization Mode at t = 0; log messages go to ``messages``."""
        if self.fmi3:
            def log(environment, status, category, message):
                messages.append(message.decode(errors="replace") if isinstance(message, bytes) else str(message))

            self.slave.instantiate(loggingOn=True, eventModeUsed=self.event_mode, logMessage=log)
            self.slave.enterInitializationMode(startTime=0.0)
            return self.slave
        from ..cosim import fmi_logging

        def sink(instance_name, status, category, message):
            messages.append((message or b"").decode(errors="replace"))

        self._callbacks, self._key = fmi_logging.callbacks(sink)  # kept alive while the instance lives
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        return self.slave

    def free(self) -> None:
        from ..cosim import fmi_logging

        try:  # not fmpy's freeInstance(), which also unloads the binary
            getattr(self.slave, "fmi3FreeInstance" if self.fmi3 else "fmi2FreeInstance")(self.slave.component)
        finally:
            if not self.fmi3:
                fmi_logging.release(self._key)

    def accessor(self, verb: str, type_: str) -> Callable:
        name = {"Real": "Real", "Float64": "Float64", "Integer": "Integer", "Int32": "Int32",
                "Boolean": "Boolean"}[type_]
        return getattr(self.slave, f"{verb}{name}")


def _status(call: Callable, *args) -> int:
    from fmpy.fmi1 import FMICallException

    try:
        call(*args)
    except FMICallException as error:
        return int(error.status)
    return FMI_OK


def start_mismatches(session: _Session) -> List[str]:
    """One line per parameter or input whose read-back value differs from its declared start."""
    declared = [v for v in session.md.modelVariables
                if v.causality in ("parameter", "input") and v.start is not None and v.type != "Clock"]
    messages: List[str] = []
    session.instance(messages)
    lines = []
    try:
        for v in declared:
            got = session.accessor("get", v.type)([v.valueReference])[0]
            expected = _typed(v.start, v.type)
            if got != expected or (isinstance(got, float) and math.copysign(1, got) != math.copysign(1, expected)):
                lines.append(f"{v.name}: declared start {expected!r}, the FMU reads back {got!r}")
    finally:
        session.free()
    return lines


def probe(session: _Session, variable, value) -> Probe:
    """Set ``value`` on a fresh instance in Initialization Mode and exit it (:class:`Probe`)."""
    messages: List[str] = []
    session.instance(messages)
    try:
        status = _status(session.accessor("set", variable.type), [variable.valueReference], [value])
        if status == FMI_OK:
            status = _status(session.slave.exitInitializationMode)
    finally:
        session.free()
    return Probe(variable.name, value, status, messages)


def bound_mismatches(session: _Session) -> List[str]:
    """One line per declared ``min``/``max`` of a parameter that is not the edge of the accepted set."""
    lines = []
    for v in session.md.modelVariables:
        if v.causality != "parameter":
            continue
        for attribute, declared, outward in (("min", v.min, -math.inf), ("max", v.max, math.inf)):
            if declared is None:
                continue
            at = _typed(declared, v.type)
            on = probe(session, v, at)
            if on.refused_by_bound():
                lines.append(f"{v.name}: declared {attribute} {at!r}, but the FMU refuses {v.name} = {at!r} "
                             f"({_last(on.messages)})")
            beyond = _beyond(at, v.type, outward)
            past = probe(session, v, beyond)
            if past.status == FMI_OK:
                lines.append(f"{v.name}: declared {attribute} {at!r}, but the FMU accepts {v.name} = {beyond!r} "
                             f"beyond it")
    return lines


def _last(messages: List[str]) -> str:
    return " ".join(messages[-1].split()) if messages else "no message"


class DeclarationCheck(NamedTuple):
    """The outcome for one FMU: the mismatch lines, and how many starts and bounds were compared."""

    mismatches: List[str]
    starts: int
    bounds: int

    def summary(self) -> str:
        compared = f"{self.starts} start values read back, {self.bounds} bounds probed at and beyond"
        if self.mismatches:
            return f"{len(self.mismatches)} mismatch(es) ({compared})"
        return f"declared = actual ({compared})"


def check_declarations(fmu: Path) -> DeclarationCheck:
    """Compare ``fmu``'s declared start values and bounds with its binary (module docstring)."""
    from fmpy import extract

    quiet = logging.getLogger("hpdob_fmu.fmu")  # the PythonFMU flavour also logs each refusal there
    handler, propagate = logging.NullHandler(), quiet.propagate
    quiet.addHandler(handler)
    quiet.propagate = False
    folder = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix="hpdob_fmu_declared_"))
    try:
        session = _Session(Path(fmu), folder)
        try:
            starts = start_mismatches(session)
            bounds = bound_mismatches(session)
        finally:
            session.slave.freeLibrary()
        n_starts = sum(1 for v in session.md.modelVariables
                       if v.causality in ("parameter", "input") and v.start is not None and v.type != "Clock")
        n_bounds = sum((v.min is not None) + (v.max is not None)
                       for v in session.md.modelVariables if v.causality == "parameter")
        return DeclarationCheck(starts + bounds, n_starts, n_bounds)
    finally:
        quiet.removeHandler(handler)
        quiet.propagate = propagate
        shutil.rmtree(folder, ignore_errors=True)
