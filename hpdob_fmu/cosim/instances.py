"""The master's FMU instances: one instantiated FMU (:class:`Instance`) and the pool that keeps them.

An :class:`Instance` holds the fmpy slave (under Model Exchange: model) of one component, its
value-reference arrays and the raw C entry points of the three hot-path functions (``set_real``,
``do_step``, ``get_real``: ``fmi2SetReal``/``fmi3SetFloat64``, ``fmi2DoStep``/``fmi3DoStep`` (none
under Model Exchange), ``fmi2GetReal``/``fmi3GetFloat64``),
and turns a failed call into a :class:`~hpdob_fmu.core.errors.CosimError` that names the
component, the function, the time and the FMU's last log messages.  :class:`Instances` extracts
and instantiates them, resets them for another run and frees them.
"""

from __future__ import annotations

import ctypes
import shutil
from collections import deque
from typing import Deque, Dict, List, Optional, Sequence, Tuple

from ..core.errors import CosimError, SystemDefinitionError
from ..core.formatting import seconds
from . import clocks as clock_plan
from . import fmi_logging
from .fmi_calls import calls_for, message_line
from .fmi_logging import STATUS
from .plan import ComponentPlan, Plan

LOG_LINES = 8
"""How many of each instance's last log messages the master keeps (and puts into its errors)."""


def fmi_mode(clock: Optional[clock_plan.InputClock], scheduled: bool, interface: str = "cs") -> str:
    """How an instance runs: ``"step"`` (no clock), ``"event"`` (Event Mode), ``"scheduled"`` or
    ``"me"`` (Model Exchange)."""
    if interface == "me":
        return "me"
    return ("scheduled" if scheduled else "event") if clock is not None else "step"


class Instance:
    """One instantiated FMU with its value-reference arrays and raw C entry points.

    ``set_real``, ``do_step`` and ``get_real`` are the FMU's C functions themselves (fmpy's
    function table), called by the loops without fmpy's wrappers; ``api`` (:mod:`.fmi_calls`)
    holds their names and the arguments FMI 3.0 adds.
    """

    def __init__(self, plan: ComponentPlan, unzip_dir: str, callbacks, messages: Dict[str, Deque[str]],
                 clock: Optional[clock_plan.InputClock] = None, scheduled: bool = False) -> None:
        self.name = plan.component.name
        self.log: Deque[str] = messages.setdefault(self.name, deque(maxlen=LOG_LINES))
        self.log.clear()  # a new instance after a failed one of this name: its messages, not the failed run's
        self.api = calls_for(plan.model)  # FMI 2.0 or 3.0 (see fmi_calls)
        self.clock = clock
        self.mode = fmi_mode(clock, scheduled, plan.interface)
        try:
            self.fmu = self.api.open(plan.model, unzip_dir, self.name, callbacks, messages,
                                     event_mode=self.mode == "event", scheduled=self.mode == "scheduled",
                                     interface=plan.interface)
        except CosimError:
            raise
        except Exception as error:  # fmpy raises a bare Exception when the FMU returns no instance
            log = "; ".join(self.log) or "no log message"
            raise CosimError(f"component {self.name!r}: cannot load or instantiate {plan.component.fmu}: "
                             f"{error}: {log}", component=self.name, time=None) from None
        functions = self.fmu._functions  # fmpy's table of the FMU's C functions
        self.do_step = None if self.mode == "me" else functions[self.api.do_step]  # ME: model_exchange.py
        self.set_real = functions[self.api.set_real]
        self.get_real = functions[self.api.get_real]
        self.c = self.fmu.component
        self.bind(plan)

    def bind(self, plan: ComponentPlan) -> None:
        """Take the value references, parameters and input sources of ``plan`` (same FMU and name)."""
        self.plan = plan
        self.initialized = False
        self.failed = False
        n_in, n_out = len(plan.input_vrs), len(plan.output_vrs)
        self.n_in, self.n_out = n_in, n_out
        self.in_vrs = (ctypes.c_uint * max(n_in, 1))(*plan.input_vrs)
        self.in_values = (ctypes.c_double * max(n_in, 1))()
        self.out_vrs = (ctypes.c_uint * max(n_out, 1))(*plan.output_vrs)
        # what FMI 3.0 adds after FMI 2.0's arguments (nothing for FMI 2.0), bound once
        self.set_tail, self.get_tail = self.api.set_tail(n_in), self.api.set_tail(n_out)
        self.step_tail = self.api.step_tail(self.fmu) if self.do_step is not None else ()

    def check(self, status: int, function: str, time: float) -> None:
        """The choke point of every FMI call: raise on a status above ``fmi2Warning``."""
        if status > 1:
            self.fail(status, function, time)

    def fail(self, status: int, function: str, time: float) -> None:
        """Raise the :class:`CosimError` of a failed call (the loops test ``status > 1`` inline)."""
        self.failed = True
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        log = "; ".join(self.log) or "no log message"
        raise CosimError(
            f"component {self.name!r}: {function} returned {label} at t = {seconds(time)}: {log}",
            component=self.name, time=time,
        )

    def call(self, function: str, time: float, *args) -> None:
        """Call an ``fmi2*``/``fmi3*`` function by name through :meth:`check` (set-up and tear-down only)."""
        self.check(self.fmu._functions[function](self.c, *args), function, time)

    def set_parameters(self) -> None:
        for name, vr, kind, value in self.plan.parameters:
            function, ctype, convert = self.api.setter(kind)
            try:
                converted = convert(value)
            except (TypeError, ValueError):
                raise SystemDefinitionError(f"{self.name}.{name} = {value!r} is not a valid {kind}") from None
            self.call(function, 0.0, (ctypes.c_uint * 1)(vr), 1, (ctype * 1)(converted), *self.api.set_tail(1))

    def initialize(self, t0: float, stop_time: float) -> None:
        """Set the parameters and enter Initialization Mode at ``t0`` (the stop time defined)."""
        self.api.enter_initialization(self.call, self.set_parameters, t0, stop_time)

    def exit_initialization(self, t0: float) -> None:
        self.call(self.api.exit_initialization, t0)
        self.initialized = True

    def terminate(self, time: float) -> None:
        self.call(self.api.terminate, time)
        self.initialized = False


class Instances:
    """FMU instances for one or many runs: each FMU extracted once, each component instantiated once.

    A run given no ``Instances`` makes its own and closes it at its end (extract, instantiate, run,
    free: what a single run needs).  A caller that runs the same system many times (a sweep
    worker) keeps one: a later run resets each instance (``fmi2Reset`` / ``fmi3Reset``, which the
    FMUs of this package turn into a freshly instantiated FMU, docs/design.md section 3.3) instead
    of extracting and loading it again.  An instance whose run failed is freed and instantiated
    anew by the next run.  Instance names are the component names, so a run with another
    system that has a component of the same name and FMU reuses that instance too.
    """

    def __init__(self) -> None:
        self.messages: Dict[str, Deque[str]] = {}
        self.callbacks, self.log_key = _callbacks(self.messages)
        self.unzip_dirs: Dict[str, str] = {}
        self.kept: Dict[Tuple[str, str, str], Instance] = {}

    def open(self, plan: Plan, t0: float, clocks: Optional[Dict[str, "clock_plan.InputClock"]] = None,
             scheduled: bool = False) -> List[Instance]:
        """The instances of ``plan``'s components, each fresh (new or reset) and bound to the plan.

        ``clocks`` maps the clocked components to their input clock and ``scheduled`` chooses
        Scheduled Execution for them (else Event Mode); an instance is reused only in the mode it
        was instantiated in.
        """
        from fmpy import extract

        clocks = clocks or {}
        instances = []
        for cp in plan.components:
            fmu = str(cp.component.fmu)
            clock = clocks.get(cp.component.name)
            key = (cp.component.name, fmu, fmi_mode(clock, scheduled, cp.interface))
            inst = self.kept.get(key)
            if inst is not None:
                inst.log.clear()
                try:
                    inst.call(inst.api.reset, t0)
                    inst.bind(cp)
                except CosimError:  # an FMU that cannot reset is loaded anew
                    self._free(inst)
                    inst = None
            if inst is None:
                if fmu not in self.unzip_dirs:
                    self.unzip_dirs[fmu] = extract(fmu)
                inst = Instance(cp, self.unzip_dirs[fmu], self.callbacks, self.messages, clock, scheduled)
                self.kept[key] = inst
            inst.clock = clock
            instances.append(inst)
        return instances

    def finish(self, instances: Sequence[Instance]) -> None:
        """After a run: terminate what is still initialised; free the instances that failed."""
        for inst in instances:
            try:
                if inst.initialized and not inst.failed:
                    getattr(inst.fmu, inst.api.terminate)(inst.c)  # fmpy's fmi2Terminate / fmi3Terminate
                    inst.initialized = False
                if inst.failed:
                    self._free(inst)
            except Exception:  # freeing must not hide the original error
                self._free(inst)

    def _free(self, inst: Instance) -> None:
        self.kept.pop((inst.name, str(inst.plan.component.fmu), inst.mode), None)
        try:
            inst.fmu.freeInstance()
        except Exception:  # noqa: BLE001 - as above
            pass

    def close(self) -> None:
        """Free every instance and delete the extracted FMUs."""
        for inst in list(self.kept.values()):
            self._free(inst)
        fmi_logging.release(self.log_key)
        for directory in self.unzip_dirs.values():
            shutil.rmtree(directory, ignore_errors=True)
        self.unzip_dirs.clear()

    def __enter__(self) -> "Instances":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _callbacks(messages: Dict[str, Deque[str]]):
    """``(callbacks, key)`` of a pool: the last :data:`LOG_LINES` messages of each instance go to
    ``messages`` (the process's one FMI logger, :mod:`.fmi_logging`, until the pool releases ``key``)."""

    def keep(instance_name, status, category, message) -> None:
        name = instance_name.decode(errors="replace") if instance_name else "?"
        messages.setdefault(name, deque(maxlen=LOG_LINES)).append(message_line(status, message))

    return fmi_logging.callbacks(keep)
