"""Fixed-step co-simulation master over FMPy's ``FMU2Slave`` and ``FMU3Slave`` (docs/design.md section 4).

FMI 2.0 and FMI 3.0 Co-Simulation FMUs run in the same loop; what differs between the versions
(function names, the arguments FMI 3.0 adds, initialisation, logging) is the small call table of
:mod:`.fmi_calls`, bound once per instance.

Schedules
---------
``gauss-seidel``
    At ``t_k`` the components step one after the other in the plan's order (by default the
    discrete ones in dependency order, then the continuous plant: observer -> controller ->
    plant); each reads the outputs its sources have at that moment, so a discrete component
    sees the values its upstream discrete components computed in the same macro step.
``jacobi``
    Every component's inputs are set from the outputs at ``t_k``, then all step.
``clocked``
    FMI 3.0 clocks (docs/clocks.md): the clocked FMUs, instantiated with Event Mode used, tick
    at every ``t_k`` in the dependency order of :mod:`.clocks`.  Each in turn enters Event Mode
    (it is already there at ``t_0``, after initialisation), gets its inputs, has its input clock
    activated and gives its clocked outputs of the same instant; then each updates its discrete
    states, returns to Step Mode and steps to ``t_k+1`` (which only advances its time); then
    the components without a clock step as in ``gauss-seidel``.  The output buffer is then the
    one of the Gauss-Seidel schedule, and so are the recorded rows: row ``k + 1`` holds the
    clocked outputs of tick ``k``.
``scheduled``
    The same clocks through FMI 3.0 Scheduled Execution: the clocked FMUs are Scheduled Execution
    instances, in Clock Activation Mode after initialisation; at every ``t_k``, in the same
    order, each gets its inputs, ``fmi3ActivateModelPartition(tick, t_k)`` and gives its outputs
    (no doStep); then the components without a clock step.  Same rows, same bits.

FMI 2.0 forbids ``fmi2Get*`` after ``fmi2Set*`` without an ``fmi2DoStep`` between them (FMI 3.0 alike): the loop
sets a component's inputs, steps it and only then reads its outputs.  Time is ``t0 + k * h``.

The loop calls the FMUs' C functions directly with value-reference arrays built once; every call
goes through :meth:`_Instance.check`, which turns a status above ``fmi2Warning`` into a
:class:`~hpdob_fmu.core.errors.CosimError` naming the component, the time and the FMU's last log
messages.  Result rows are the outputs as read at each communication point (``time`` first,
columns ``<component>.<variable>``), kept in a structured NumPy array or streamed to a result
file (:mod:`.recording`); on a failure the rows recorded so far travel with the error or are in
the file.
"""

from __future__ import annotations

import ctypes
import math
import os
import shutil
import signal
import sys
import threading
from collections import deque
from typing import Callable, Deque, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import CosimError, SystemDefinitionError
from ..core.formatting import seconds
from ..core.schedules import CLOCK_SCHEDULES, MASTER_SCHEDULES
from . import clocks as clock_plan
from . import fmi_logging
from . import kernel
from .fmi_calls import calls_for
from .fmi_logging import STATUS
from .plan import ComponentPlan, Plan, make_plan
from .recording import Recording, rows_in_steps
from .system import System, Value

LOG_LINES = 8


class _Instance:
    """One instantiated FMU with its value-reference arrays and raw C entry points."""

    def __init__(self, plan: ComponentPlan, unzip_dir: str, callbacks, messages: Dict[str, Deque[str]],
                 clock: Optional[clock_plan.InputClock] = None, scheduled: bool = False) -> None:
        self.name = plan.component.name
        self.log: Deque[str] = messages.setdefault(self.name, deque(maxlen=LOG_LINES))
        self.log.clear()  # a new instance after a failed one of this name: its messages, not the failed run's
        self.api = calls_for(plan.model)  # FMI 2.0 or 3.0 (see fmi_calls)
        self.clock = clock
        self.mode = _fmi_mode(clock, scheduled)
        try:
            self.fmu = self.api.open(plan.model, unzip_dir, self.name, callbacks, messages,
                                     event_mode=self.mode == "event", scheduled=self.mode == "scheduled")
        except CosimError:
            raise
        except Exception as error:  # fmpy raises a bare Exception when the FMU returns no instance
            log = "; ".join(self.log) or "no log message"
            raise CosimError(f"component {self.name!r}: cannot load or instantiate {plan.component.fmu}: "
                             f"{error}: {log}", component=self.name, time=None) from None
        functions = self.fmu._functions  # fmpy's table of the FMU's C functions
        self._do_step = functions[self.api.do_step]
        self._set_real = functions[self.api.set_real]
        self._get_real = functions[self.api.get_real]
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
        self.step_tail = self.api.step_tail(self.fmu)

    def check(self, status: int, function: str, time: float) -> None:
        """The choke point of every FMI call: raise on a status above ``fmi2Warning``."""
        if status > 1:
            self.fail(status, function, time)

    def fail(self, status: int, function: str, time: float) -> None:
        """Raise the :class:`CosimError` of a failed call (the loop tests ``status > 1`` inline)."""
        self.failed = True
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        log = "; ".join(self.log) or "no log message"
        raise CosimError(
            f"component {self.name!r}: {function} returned {label} at t = {seconds(time)}: {log}",
            component=self.name, time=time,
        )

    def outputs_in(self, buffer):
        """A pointer to this instance's outputs in the system's output buffer."""
        return ctypes.cast(ctypes.addressof(buffer) + 8 * self.plan.output_offset, ctypes.POINTER(ctypes.c_double))

    def kernel(self, buffer) -> tuple:
        """Everything one macro step needs from this instance, bound once (see :func:`_gauss_seidel`)."""
        pairs = tuple(enumerate(self.plan.input_sources))
        return (self._set_real, self._do_step, self._get_real, self.c, self.in_vrs, self.n_in, self.in_values,
                pairs, self.out_vrs, self.n_out, self.outputs_in(buffer), self.set_tail, self.step_tail, self.get_tail,
                self)

    def tick_kernel(self, buffer) -> tuple:
        """What one tick of this clocked instance needs, bound once (see :func:`_clocked`)."""
        functions = self.fmu._functions
        flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(),
                 ctypes.c_double())  # fmi3UpdateDiscreteStates' six outputs
        return (self._set_real, self._get_real, self.c, self.in_vrs, self.n_in, self.in_values,
                tuple(enumerate(self.plan.input_sources)), self.out_vrs, self.n_out, self.outputs_in(buffer),
                self.set_tail, self.get_tail, functions["fmi3EnterEventMode"], functions["fmi3SetClock"],
                (ctypes.c_uint * 1)(self.clock.value_reference), (ctypes.c_bool * 1)(True),
                functions["fmi3UpdateDiscreteStates"], flags, tuple(ctypes.byref(f) for f in flags),
                functions["fmi3EnterStepMode"], self._do_step, self.step_tail, self)

    def activation_kernel(self, buffer) -> tuple:
        """What one activation of this Scheduled Execution instance needs, bound once (see :func:`_scheduled`)."""
        return (self._set_real, self._get_real, self.c, self.in_vrs, self.n_in, self.in_values,
                tuple(enumerate(self.plan.input_sources)), self.out_vrs, self.n_out, self.outputs_in(buffer),
                self.set_tail, self.get_tail, self.fmu._functions["fmi3ActivateModelPartition"],
                self.clock.value_reference, self)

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

    def terminate(self, time: float) -> None:
        self.call(self.api.terminate, time)


def _fmi_mode(clock: Optional["clock_plan.InputClock"], scheduled: bool) -> str:
    """How an instance runs: ``"step"`` (no clock), ``"event"`` (Event Mode) or ``"scheduled"``."""
    return ("scheduled" if scheduled else "event") if clock is not None else "step"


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
        self.kept: Dict[Tuple[str, str, str], _Instance] = {}

    def open(self, plan: Plan, t0: float, clocks: Optional[Dict[str, "clock_plan.InputClock"]] = None,
             scheduled: bool = False) -> List[_Instance]:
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
            key = (cp.component.name, fmu, _fmi_mode(clock, scheduled))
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
                inst = _Instance(cp, self.unzip_dirs[fmu], self.callbacks, self.messages, clock, scheduled)
                self.kept[key] = inst
            inst.clock = clock
            instances.append(inst)
        return instances

    def finish(self, instances: Sequence[_Instance]) -> None:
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

    def _free(self, inst: _Instance) -> None:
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


class Master:
    """Co-simulate a :class:`~.system.System` with a fixed step.

    Parameters
    ----------
    system : System
    schedule : {"gauss-seidel", "jacobi", "clocked", "scheduled"}
    order : sequence of str, optional
        Gauss-Seidel order; by default derived from the connections (see :mod:`.plan`).  The
        ``clocked`` and ``scheduled`` schedules derive their order from the model descriptions
        (:mod:`.clocks`) and take none.
    start_values : mapping, optional
        ``{"<component>.<variable>": value}`` overriding the system's parameter values.
    """

    def __init__(self, system: System, schedule: str = "gauss-seidel", order: Optional[Sequence[str]] = None,
                 start_values: Optional[Mapping[str, Value]] = None) -> None:
        if schedule not in MASTER_SCHEDULES:
            raise SystemDefinitionError(f"schedule = {schedule!r} must be one of {', '.join(MASTER_SCHEDULES)}")
        self.schedule = schedule
        ticked = schedule in CLOCK_SCHEDULES
        if ticked and order is not None:
            raise SystemDefinitionError(
                f"order = {list(order)!r}: the {schedule} schedule takes its order from the model descriptions' "
                "dependencies; give no order")
        listed = [c.name for c in system.components] if ticked else order  # no Gauss-Seidel order
        self.plan: Plan = make_plan(system, order=listed, start_values=start_values)
        self.clocks: Mapping[str, clock_plan.InputClock] = {}
        if ticked:
            ticks = clock_plan.tick_plan(self.plan, scheduled=schedule == "scheduled")
            self.clocks = ticks.clocks
            self.plan = make_plan(system, order=ticks.order, start_values=start_values)
        else:
            clocked = [f"{cp.component.name!r} ({os.path.basename(str(cp.component.fmu))})" for cp in self.plan.components
                       if clock_plan.input_clocks(cp.model)]
            if clocked:
                raise SystemDefinitionError(
                    f"schedule = {schedule!r}: component(s) {', '.join(clocked)} have an input clock and sample "
                    f"only when it ticks in Event Mode: run them with the schedule 'clocked' or 'scheduled' "
                    f"(or use the unclocked FMUs)")

    def run(
        self,
        stop_time: Optional[float] = None,
        output_interval: Optional[float] = None,
        record: Optional[Sequence[str]] = None,
        progress: Optional[bool] = None,
        timing: Optional[Tuple[Sequence[float], Sequence[float]]] = None,
        instances: Optional[Instances] = None,
        stop_when: Optional[Callable[[np.ndarray, int], bool]] = None,
        sink=None,
    ) -> np.ndarray:
        """Run from the system's start time to ``stop_time`` and return the recorded rows.

        Parameters
        ----------
        stop_time : float, optional
            Defaults to the system's ``DefaultExperiment`` stop time.
        output_interval : float, optional
            Recording interval, a whole multiple of the step (default: every step).
        record : sequence of str, optional
            ``"<component>.<variable>"`` outputs to record (default: all outputs).
        progress : bool, optional
            Show a progress bar (default: when stderr is a terminal and the run is long).
        timing : (points, steps), optional
            Communication points ``t_0 .. t_n`` and step sizes ``h_0 .. h_(n-1)`` to use instead
            of ``t0 + k h`` and ``h``: another importer's own time arithmetic (libcosim forms
            ``h`` as a difference of integer-nanosecond times, ecos adds up ``h``), so that a
            verification compares the same doSteps.  ``stop_time`` is then ``t_n``.
        instances : Instances, optional
            FMU instances to reuse (reset) instead of extracting and instantiating the FMUs for
            this run alone; the caller closes them.
        stop_when : callable, optional
            ``stop_when(values, rows)`` is called every :data:`~.kernel.CHUNK` macro steps with
            the recorded values (one row per recorded point, columns as recorded) and the number
            of rows recorded; when it returns true the run ends there and returns those rows.
            Not with ``sink``.
        sink : ResultWriter, optional
            Hand the rows to ``sink.append(times, values)`` in blocks as the run goes on
            (:mod:`.recording`) instead of keeping them: memory stays flat.  The returned array
            (and ``error.result``) then has no rows; every row recorded went to the sink, on a
            failure or an interruption too.

        Raises
        ------
        CosimError
            An FMU failed; ``error.result`` holds the rows recorded before.
        """
        plan, system = self.plan, self.plan.system
        h, t0 = system.step_size, system.start_time
        points = steps = None
        if timing is not None:
            points, steps = (list(map(float, timing[0])), list(map(float, timing[1])))
            if len(points) != len(steps) + 1 or not steps:
                raise SystemDefinitionError(f"timing: {len(points)} points need {len(points) - 1} steps, got {len(steps)}")
            t0, stop_time = points[0], points[-1]
        stop_time = system.stop_time if stop_time is None else float(stop_time)
        if stop_time is None:
            raise SystemDefinitionError(f"system {system.name!r} has no stop time: give one")
        n_steps = len(steps) if steps is not None else _whole(stop_time - t0, h, "stop time - start time", "step")
        decimation = 1 if output_interval is None else _whole(output_interval, h, "output interval", "step")
        if n_steps < 1:
            raise SystemDefinitionError(f"stop time {seconds(stop_time)} must be after the start time {seconds(t0)}")
        columns = list(plan.output_names) if record is None else list(record)
        unknown = [c for c in columns if c not in plan.output_names]
        if unknown:
            raise SystemDefinitionError(f"cannot record {unknown}: not outputs of the system ({list(plan.output_names)})")
        record_index = np.array([plan.output_names.index(c) for c in columns], dtype=np.intp)
        if sink is not None and stop_when is not None:
            raise SystemDefinitionError("stop_when needs the rows in memory: give it or a sink, not both")
        recording = Recording(n_steps // decimation + 1, columns, sink)
        values, times, capacity = recording.values, recording.times, recording.capacity
        rows_done = 0

        def result() -> np.ndarray:  # after a failure: the rows not yet handed to the sink go to it
            try:
                return recording.result(recording.flush(rows_done))
            except OSError:  # the sink cannot write them: it reports that itself when closed
                return recording.result(rows_done)

        own = instances is None  # a run of its own: extract, instantiate and free here
        pool = Instances() if own else instances
        instances = []
        quiet = _QuietFmuLogger()  # their messages arrive through the FMI logger of the pool
        buffer = (ctypes.c_double * max(plan.n_outputs, 1))()
        outputs = np.ctypeslib.as_array(buffer)[: plan.n_outputs]
        interrupt = _Interrupt()
        requested = interrupt.requested
        try:
            instances = pool.open(plan, t0, self.clocks, self.schedule == "scheduled")
            for inst in instances:
                inst.api.enter_initialization(inst.call, inst.set_parameters, t0, stop_time)
            for inst in instances:
                inst.call(inst.api.exit_initialization, t0)
                inst.initialized = True
            if self.schedule == "clocked":
                kernels = ([inst.tick_kernel(buffer) for inst in instances if inst.clock],
                           [inst.kernel(buffer) for inst in instances if not inst.clock], [False])
            elif self.schedule == "scheduled":
                kernels = ([inst.activation_kernel(buffer) for inst in instances if inst.clock],
                           [inst.kernel(buffer) for inst in instances if not inst.clock])
            else:
                kernels = [inst.kernel(buffer) for inst in instances]
            for inst in instances:
                if inst.n_out:
                    inst.check(inst._get_real(inst.c, inst.out_vrs, inst.n_out, inst.outputs_in(buffer), *inst.get_tail),
                               inst.api.get_real, t0)
            times[0] = t0
            np.take(outputs, record_index, out=values[0])
            rows_done = 1
            step_all = {"gauss-seidel": _gauss_seidel, "jacobi": _jacobi, "clocked": _clocked,
                        "scheduled": _scheduled}[self.schedule]
            bar = _progress_bar(progress, n_steps)
            eligible = self.schedule not in CLOCK_SCHEDULES and kernel.eligible(instances)  # the C loop has no clocks
            c_loop = kernel.library() if eligible else None
            try:
                if c_loop is not None:  # native FMUs: the same calls from C (see kernel.py)
                    loop = kernel.Loop(c_loop, instances, buffer, self.schedule == "jacobi")
                    arrays = (None, None) if points is None else (np.array(points), np.array(steps))
                    for k in range(0, n_steps, kernel.CHUNK):
                        k1 = min(k + kernel.CHUNK, n_steps)
                        rows_done = recording.room(rows_done, rows_in_steps(k, k1, decimation))
                        try:
                            loop.run(k, k1, t0, h, *arrays, record_index, decimation, values, times, rows_done)
                        finally:
                            rows_done = loop.rows_done
                        if requested:
                            raise KeyboardInterrupt
                        if bar is not None:
                            bar.update(k1 - k)
                        if stop_when is not None and stop_when(values, rows_done):
                            break
                for k in range(n_steps if c_loop is None else 0):
                    if points is None:
                        step_all(kernels, buffer, t0 + k * h, h)
                    else:
                        step_all(kernels, buffer, points[k], steps[k])
                    if (k + 1) % decimation == 0:
                        if rows_done == capacity:  # only with a sink: the block is full
                            rows_done = recording.flush(rows_done)
                        times[rows_done] = t0 + (k + 1) * h if points is None else points[k + 1]
                        np.take(outputs, record_index, out=values[rows_done])
                        rows_done += 1
                    if requested:  # Ctrl-C, deferred to the end of a macro step (see _Interrupt)
                        raise KeyboardInterrupt
                    if bar is not None and (k + 1) % 1000 == 0:
                        bar.update(1000)
                    if stop_when is not None and (k + 1) % kernel.CHUNK == 0 and stop_when(values, rows_done):
                        break
            finally:
                if bar is not None:
                    bar.close()
            for inst in instances:
                inst.terminate(stop_time)
                inst.initialized = False
            rows_done = recording.flush(rows_done)
        except CosimError as error:
            error.result = result()
            if requested:  # a second Ctrl-C reached an FMU, which refused its call
                interrupted = KeyboardInterrupt()
                interrupted.result = error.result  # type: ignore[attr-defined]
                raise interrupted from error
            raise
        except BaseException as error:  # KeyboardInterrupt and friends: keep what was recorded
            error.result = result()  # type: ignore[attr-defined]
            raise
        finally:
            interrupt.restore()
            quiet.restore()
            pool.finish(instances)
            if own:
                pool.close()
        return recording.result(rows_done)


class _Interrupt:
    """Ctrl-C during a run, delivered by the master between macro steps.

    PythonFMU FMUs run their Python code in this process's interpreter and thread, and a run spends
    most of its time there: a ``KeyboardInterrupt`` raised inside an FMU reaches PythonFMU, which
    turns it into ``fmi2Fatal`` (the run then ended with a misleading FMU error, exit code 1).  So
    while the master runs, the first SIGINT only appends to :attr:`requested`, which the loop tests
    after every macro step; a second Ctrl-C interrupts at once, for an FMU that hangs.  Only the
    default handler is replaced, and only in the main thread.
    """

    def __init__(self) -> None:
        self.requested: List[bool] = []
        self.installed = (threading.current_thread() is threading.main_thread()
                          and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
        if self.installed:
            signal.signal(signal.SIGINT, self._handler)

    def _handler(self, signum, frame) -> None:
        self.requested.append(True)
        signal.signal(signal.SIGINT, signal.default_int_handler)

    def restore(self) -> None:
        if self.installed:
            signal.signal(signal.SIGINT, signal.default_int_handler)


class _QuietFmuLogger:
    """Mute the standard-library logger ``hpdob_fmu.fmu`` of our FMUs while the master runs.

    The FMUs log every refusal both through the FMI logger callback (which the master keeps and
    puts into its errors) and through :mod:`logging` for importers without debug logging; in the
    master the second copy would only repeat the first on stderr.  Runs may overlap (masters in
    threads): the first one to start mutes, the last one to end restores.
    """

    _lock = threading.Lock()
    _active = 0
    _saved: tuple = ()

    def __init__(self) -> None:
        import logging

        self.logger = logging.getLogger("hpdob_fmu.fmu")
        with _QuietFmuLogger._lock:
            if _QuietFmuLogger._active == 0:
                _QuietFmuLogger._saved = (self.logger.propagate, list(self.logger.handlers))
                self.logger.propagate = False
                self.logger.handlers = [logging.NullHandler()]
            _QuietFmuLogger._active += 1

    def restore(self) -> None:
        with _QuietFmuLogger._lock:
            _QuietFmuLogger._active -= 1
            if _QuietFmuLogger._active == 0:
                self.logger.propagate, self.logger.handlers = _QuietFmuLogger._saved


def _whole(span: float, h: float, what: str, unit: str) -> int:
    n = round(span / h)
    if not math.isclose(n * h, span, rel_tol=1e-9, abs_tol=1e-12 * h):
        raise SystemDefinitionError(f"{what} = {span!r} s is not a whole number of {unit}s of {h!r} s")
    return int(n)


def _gauss_seidel(kernels: Sequence[tuple], buffer, t: float, h: float) -> None:
    """One macro step, components in order: set inputs from the latest outputs, step, read outputs.

    The hot path of the master: every value reference, array and C entry point is bound in the
    kernel tuples (:meth:`_Instance.kernel`); inputs are gathered from the output buffer by index
    (faster than a NumPy call for a handful of values) and the status is tested inline.
    """
    t_end = t + h
    for (set_real, do_step, get_real, c, in_vrs, n_in, in_values, pairs, out_vrs, n_out, out_ptr,
         set_tail, step_tail, get_tail, inst) in kernels:
        if n_in:
            for i, source in pairs:
                in_values[i] = buffer[source]
            status = set_real(c, in_vrs, n_in, in_values, *set_tail)
            if status > 1:
                inst.fail(status, inst.api.set_real, t)
        status = do_step(c, t, h, 1, *step_tail)
        if status > 1:
            inst.fail(status, inst.api.do_step, t)
        if n_out:
            status = get_real(c, out_vrs, n_out, out_ptr, *get_tail)
            if status > 1:
                inst.fail(status, inst.api.get_real, t_end)


def _jacobi(kernels: Sequence[tuple], buffer, t: float, h: float) -> None:
    """One macro step: every component's inputs from the outputs at ``t``, then all step, then read."""
    t_end = t + h
    for set_real, _, _, c, in_vrs, n_in, in_values, pairs, _, _, _, set_tail, _, _, inst in kernels:
        if n_in:
            for i, source in pairs:
                in_values[i] = buffer[source]
            status = set_real(c, in_vrs, n_in, in_values, *set_tail)
            if status > 1:
                inst.fail(status, inst.api.set_real, t)
    for _, do_step, _, c, *_, step_tail, _, inst in kernels:
        status = do_step(c, t, h, 1, *step_tail)
        if status > 1:
            inst.fail(status, inst.api.do_step, t)
    for _, _, get_real, c, _, _, _, _, out_vrs, n_out, out_ptr, _, _, get_tail, inst in kernels:
        if n_out:
            status = get_real(c, out_vrs, n_out, out_ptr, *get_tail)
            if status > 1:
                inst.fail(status, inst.api.get_real, t_end)


def _clocked(kernels: tuple, buffer, t: float, h: float) -> None:
    """One macro step of the ``clocked`` schedule (module docstring): the tick at ``t``, then the
    components without a clock as in :func:`_gauss_seidel`.

    ``kernels`` is ``(ticks, others, entered)``: the clocked instances' tick kernels
    (:meth:`_Instance.tick_kernel`) in dependency order, the others' step kernels, and a flag
    that is false until the first tick (after initialisation the clocked FMUs are in Event Mode
    already).  Event iteration (``discreteStatesNeedUpdate``) is refused: the FMUs of this
    package settle in one ``fmi3UpdateDiscreteStates``.
    """
    ticks, others, entered = kernels
    for (set_real, get_real, c, in_vrs, n_in, in_values, pairs, out_vrs, n_out, out_ptr, set_tail, get_tail,
         enter_event, set_clock, clock_vr, clock_on, *_, inst) in ticks:
        if entered[0]:
            status = enter_event(c)
            if status > 1:
                inst.fail(status, "fmi3EnterEventMode", t)
        if n_in:
            for i, source in pairs:
                in_values[i] = buffer[source]
            status = set_real(c, in_vrs, n_in, in_values, *set_tail)
            if status > 1:
                inst.fail(status, inst.api.set_real, t)
        status = set_clock(c, clock_vr, 1, clock_on)
        if status > 1:
            inst.fail(status, "fmi3SetClock", t)
        if n_out:
            status = get_real(c, out_vrs, n_out, out_ptr, *get_tail)
            if status > 1:
                inst.fail(status, inst.api.get_real, t)
    entered[0] = True
    for *_, update, flags, flag_refs, enter_step, do_step, step_tail, inst in ticks:
        status = update(inst.c, *flag_refs)
        if status > 1:
            inst.fail(status, "fmi3UpdateDiscreteStates", t)
        if flags[0].value or flags[1].value:
            inst.failed = True
            asked = "another event iteration (discreteStatesNeedUpdate)" if flags[0].value else "to terminate"
            raise CosimError(f"component {inst.name!r}: fmi3UpdateDiscreteStates asked for {asked} at t = {seconds(t)}, "
                             "which the clocked master does not implement", component=inst.name, time=t)
        status = enter_step(inst.c)
        if status > 1:
            inst.fail(status, "fmi3EnterStepMode", t)
        status = do_step(inst.c, t, h, 1, *step_tail)
        if status > 1:
            inst.fail(status, inst.api.do_step, t)
    _gauss_seidel(others, buffer, t, h)


def _scheduled(kernels: tuple, buffer, t: float, h: float) -> None:
    """One macro step of the ``scheduled`` schedule (module docstring): each clocked instance's
    activation at ``t`` in dependency order, then the components without a clock as in
    :func:`_gauss_seidel`.  ``kernels`` is ``(activations, others)`` (:meth:`_Instance.activation_kernel`)."""
    activations, others = kernels
    for (set_real, get_real, c, in_vrs, n_in, in_values, pairs, out_vrs, n_out, out_ptr, set_tail, get_tail,
         activate, clock_vr, inst) in activations:
        if n_in:
            for i, source in pairs:
                in_values[i] = buffer[source]
            status = set_real(c, in_vrs, n_in, in_values, *set_tail)
            if status > 1:
                inst.fail(status, inst.api.set_real, t)
        status = activate(c, clock_vr, ctypes.c_double(t))
        if status > 1:
            inst.fail(status, "fmi3ActivateModelPartition", t)
        if n_out:
            status = get_real(c, out_vrs, n_out, out_ptr, *get_tail)
            if status > 1:
                inst.fail(status, inst.api.get_real, t)
    _gauss_seidel(others, buffer, t, h)


def _callbacks(messages: Dict[str, Deque[str]]):
    """``(callbacks, key)`` of a run: the last :data:`LOG_LINES` messages of each instance go to
    ``messages`` (the process's one FMI logger, :mod:`.fmi_logging`, until the run releases ``key``)."""

    def keep(instance_name, status, category, message) -> None:
        name = instance_name.decode(errors="replace") if instance_name else "?"
        text = " ".join((message.decode(errors="replace") if message else "").split())  # one line
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        messages.setdefault(name, deque(maxlen=LOG_LINES)).append(f"[{label}] {text}")

    return fmi_logging.callbacks(keep)


def _progress_bar(progress: Optional[bool], n_steps: int):
    if progress is None:
        progress = sys.stderr.isatty() and n_steps >= 50_000
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=n_steps, unit="step", unit_scale=True, desc="co-simulation", file=sys.stderr)
