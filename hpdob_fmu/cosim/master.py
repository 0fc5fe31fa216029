"""Fixed-step co-simulation master over FMPy's ``FMU2Slave`` and ``FMU3Slave`` (docs/design.md section 4),
and ``FMU2Model``/``FMU3Model`` for the components it runs as Model Exchange (:mod:`.model_exchange`).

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

Parts of a run
--------------
- :class:`Timeline`: the time grid (start, step, number of macro steps, recording interval),
  checked before any FMU is loaded;
- :class:`~.instances.Instances`: the FMU instances (extracted, instantiated or reset, freed);
- :class:`~.bound_instances.BoundInstance`: per instance, what a macro step calls on it (C entry
  points, value-reference arrays, the buffer indexes of its inputs), bound once; every call's
  status is tested inline and a failure becomes a :class:`~hpdob_fmu.core.errors.CosimError`
  naming the component, the function, the time and the FMU's last log messages;
- the loop: Python (:func:`_python_loop`, one macro-step function per schedule) or, for native
  FMUs under ``gauss-seidel`` and ``jacobi``, C (:mod:`.c_loop`), reading the same records;
- :class:`~.model_exchange.BoundModelExchangeInstance`: a Model Exchange component (``gauss-seidel``
  and ``jacobi``), with the same three calls, integrated by the master between communication points
  (RK4 or CVode) with its time events handled; a system with one runs the Python loop;
- :class:`~.recorder.Recorder`: the outputs as read at each communication point (``time`` first,
  columns ``<component>.<variable>``), a structured NumPy array or blocks handed to a result
  writer as the run goes on; on a failure the rows recorded so far travel with the error or are
  in the file;
- :class:`_Interrupt` (Ctrl-C between macro steps) and :class:`_QuietFmuLogger` (one copy of
  each FMU message).
"""

from __future__ import annotations

import ctypes
import logging
import math
import os
import signal
import sys
import threading
from dataclasses import dataclass
from typing import Callable, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import CosimError, SystemDefinitionError
from ..core.formatting import seconds
from ..core.interfaces import DEFAULT_INTEGRATOR, DEFAULT_RTOL, INTEGRATORS
from ..core.schedules import CLOCK_SCHEDULES, MASTER_SCHEDULES
from . import c_loop
from . import clocks as clock_plan
from .bound_instances import BoundClockedInstance, BoundInstance, BoundScheduledInstance
from .instances import Instance, Instances
from .model_exchange import BoundModelExchangeInstance
from .plan import Plan, make_plan
from .recorder import Recorder, rows_in_steps
from .system import System, Value

__all__ = ["CLOCK_SCHEDULES", "Instances", "Master", "Timeline"]


@dataclass(frozen=True)
class Timeline:
    """The time grid of one run: macro step ``k`` goes from ``t0 + k h`` by ``h`` (or from
    ``points[k]`` by ``steps[k]``), ``k = 0 .. n_steps - 1``; a row is recorded at the start and
    after every ``decimation``-th step."""

    t0: float
    h: float
    stop_time: float
    n_steps: int
    decimation: int
    points: Optional[List[float]] = None
    steps: Optional[List[float]] = None

    @classmethod
    def of(cls, system: System, stop_time: Optional[float], output_interval: Optional[float],
           timing: Optional[Tuple[Sequence[float], Sequence[float]]]) -> "Timeline":
        """The grid of :meth:`Master.run`'s arguments, checked (see there)."""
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
        if not math.isfinite(stop_time):
            raise SystemDefinitionError(f"stop time = {stop_time!r} must be a finite number of seconds")
        if output_interval is not None and not (math.isfinite(output_interval) and output_interval > 0):
            raise SystemDefinitionError(f"output interval = {output_interval!r} must be a positive number of seconds")
        n_steps = len(steps) if steps is not None else _whole(stop_time - t0, h, "stop time - start time", "step")
        decimation = 1 if output_interval is None else _whole(output_interval, h, "output interval", "step")
        if n_steps < 1:
            raise SystemDefinitionError(f"stop time {seconds(stop_time)} must be after the start time {seconds(t0)}")
        return cls(t0, h, stop_time, n_steps, decimation, points, steps)


class _Bound(NamedTuple):
    """A run's bound instances: the clocked ones (ticked or activated) in tick order, then the others."""

    clocked: Tuple[BoundInstance, ...]
    others: Tuple[BoundInstance, ...]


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
    interfaces : mapping, optional
        ``{component: "cs" | "me"}``: run these components as Co-Simulation or Model Exchange
        (default: what the system file says, else Co-Simulation; :mod:`.model_exchange`).
    integrator : {"rk4", "cvode"}
        How Model Exchange components are integrated (:mod:`.model_exchange`).
    rtol : float
        CVode's relative tolerance.
    """

    def __init__(self, system: System, schedule: str = "gauss-seidel", order: Optional[Sequence[str]] = None,
                 start_values: Optional[Mapping[str, Value]] = None, interfaces: Optional[Mapping[str, str]] = None,
                 integrator: str = DEFAULT_INTEGRATOR, rtol: float = DEFAULT_RTOL) -> None:
        if schedule not in MASTER_SCHEDULES:
            raise SystemDefinitionError(f"schedule = {schedule!r} must be one of {', '.join(MASTER_SCHEDULES)}")
        if integrator not in INTEGRATORS:
            raise SystemDefinitionError(f"integrator = {integrator!r} must be one of {', '.join(INTEGRATORS)}")
        self.schedule = schedule
        self.integrator, self.rtol = integrator, rtol
        ticked = schedule in CLOCK_SCHEDULES
        if ticked and order is not None:
            raise SystemDefinitionError(
                f"order = {list(order)!r}: the {schedule} schedule takes its order from the model descriptions' "
                "dependencies; give no order")
        listed = [c.name for c in system.components] if ticked else order  # no Gauss-Seidel order
        self.plan: Plan = make_plan(system, order=listed, start_values=start_values, interfaces=interfaces)
        exchanged = self.model_exchange_components
        if ticked and exchanged:
            raise SystemDefinitionError(
                f"schedule = {schedule!r}: component(s) {', '.join(map(repr, exchanged))} run as Model Exchange, which "
                "the clocked schedules do not drive: use gauss-seidel or jacobi, or run them as Co-Simulation")
        self.clocks: Mapping[str, clock_plan.InputClock] = {}
        if ticked:
            ticks = clock_plan.tick_plan(self.plan, scheduled=schedule == "scheduled")
            self.clocks = ticks.clocks
            self.plan = make_plan(system, order=ticks.order, start_values=start_values, interfaces=interfaces)
        else:
            clocked = [f"{cp.component.name!r} ({os.path.basename(str(cp.component.fmu))})" for cp in self.plan.components
                       if clock_plan.input_clocks(cp.model)]
            if clocked:
                raise SystemDefinitionError(
                    f"schedule = {schedule!r}: component(s) {', '.join(clocked)} have an input clock and sample "
                    f"only when it ticks in Event Mode: run them with the schedule 'clocked' or 'scheduled' "
                    f"(or use the unclocked FMUs)")

    @property
    def model_exchange_components(self) -> List[str]:
        """The names of the components that run as Model Exchange (the loop is then the Python one)."""
        return [cp.component.name for cp in self.plan.components if cp.interface == "me"]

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
            ``stop_when(values, rows)`` is called every :data:`~.c_loop.CHUNK` macro steps with
            the recorded values (one row per recorded point, columns as recorded) and the number
            of rows recorded; when it returns true the run ends there and returns those rows.
            Not with ``sink``.
        sink : ResultWriter, optional
            Hand the rows to ``sink.append(times, values)`` in blocks as the run goes on
            (:mod:`.recorder`) instead of keeping them: memory stays flat.  The returned array
            (and ``error.result``) then has no rows; every row recorded went to the sink, on a
            failure or an interruption too.

        Raises
        ------
        CosimError
            An FMU failed; ``error.result`` holds the rows recorded before.
        """
        timeline = Timeline.of(self.plan.system, stop_time, output_interval, timing)
        if sink is not None and stop_when is not None:
            raise SystemDefinitionError("stop_when needs the rows in memory: give it or a sink, not both")
        if sink is None:  # every row stays in memory (with a sink, a few blocks of them)
            n_columns = self.plan.n_outputs if record is None else len(record)
            check_fits_memory(timeline.n_steps // timeline.decimation + 1, n_columns + 1, timeline.stop_time,
                              output_interval)
        buffer = (ctypes.c_double * max(self.plan.n_outputs, 1))()  # every output of the system, see plan
        recorder = Recorder(self.plan.output_names, np.ctypeslib.as_array(buffer)[: self.plan.n_outputs], record,
                            timeline.n_steps, timeline.decimation, sink)
        own = instances is None  # a run of its own: extract, instantiate and free here
        pool = Instances() if own else instances
        opened: List[Instance] = []
        quiet = _QuietFmuLogger()  # their messages arrive through the FMI logger of the pool
        interrupt = _Interrupt()
        try:
            opened = pool.open(self.plan, timeline.t0, self.clocks, self.schedule == "scheduled")
            self._simulate(opened, buffer, timeline, recorder, interrupt.requested, progress, stop_when)
        except CosimError as error:
            error.result = recorder.result_after_failure()
            if interrupt.requested:  # a second Ctrl-C reached an FMU, which refused its call
                interrupted = KeyboardInterrupt()
                interrupted.result = error.result  # type: ignore[attr-defined]
                raise interrupted from error
            raise
        except BaseException as error:  # KeyboardInterrupt and friends: keep what was recorded
            error.result = recorder.result_after_failure()  # type: ignore[attr-defined]
            raise
        finally:
            interrupt.restore()
            quiet.restore()
            pool.finish(opened)
            if own:
                pool.close()
        return recorder.result()

    def _simulate(self, instances: Sequence[Instance], buffer, timeline: Timeline, recorder: Recorder,
                  requested: List[bool], progress: Optional[bool], stop_when) -> None:
        """Initialise the instances, record the first row, run every macro step, terminate."""
        for inst in instances:
            inst.initialize(timeline.t0, timeline.stop_time)
        for inst in instances:
            inst.exit_initialization(timeline.t0)
        bound = _bind(self.schedule, instances, buffer, self.integrator, self.rtol)
        for b in bound.clocked + bound.others:  # the instances' order
            b.get_outputs(timeline.t0)
        recorder.sample(timeline.t0)
        bar = _progress_bar(progress, timeline.n_steps)
        try:
            loop = _c_loop_for(self.schedule, instances, bound, buffer)
            if loop is not None:  # native FMUs: the same calls from C (see c_loop.py)
                _run_c_loop(loop, timeline, recorder, requested, bar, stop_when)
            else:
                _python_loop(MACRO_STEPS[self.schedule], bound, buffer, timeline, recorder, requested, bar,
                             stop_when)
        finally:
            if bar is not None:
                bar.close()
        for inst in instances:
            inst.terminate(timeline.stop_time)
        recorder.flush()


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


RECORD_MEMORY_FRACTION = 0.5
"""The recorded rows may take at most this share of the machine's physical memory."""


def check_fits_memory(rows: int, columns: int, stop_time: float, output_interval: Optional[float]) -> None:
    """Refuse, before allocating, ``rows`` x ``columns`` recorded values that would not fit the memory
    (e.g. ``stop_time = 1e12``)."""
    needed = rows * columns * 8
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # not POSIX: a fixed 16 GiB
        physical = 16 << 30
    if needed > RECORD_MEMORY_FRACTION * physical:
        raise SystemDefinitionError(
            f"stop time = {stop_time!r} s with an output interval of {output_interval or 'one step'} records "
            f"{rows:,} rows of {columns} values ({needed / 2**30:,.1f} GiB), more than half of this machine's "
            f"memory ({physical / 2**30:.1f} GiB): shorten the run or record less often (--output-interval)")


def _whole(span: float, h: float, what: str, unit: str) -> int:
    n = round(span / h)
    if not math.isclose(n * h, span, rel_tol=1e-9, abs_tol=1e-12 * h):
        raise SystemDefinitionError(f"{what} = {span!r} s is not a whole number of {unit}s of {h!r} s")
    return int(n)


def _bind(schedule: str, instances: Sequence[Instance], buffer, integrator: str = DEFAULT_INTEGRATOR,
          rtol: float = DEFAULT_RTOL) -> _Bound:
    """Each instance's calls, bound once for the run (:mod:`.bound_instances`, :mod:`.model_exchange`)."""
    if schedule not in CLOCK_SCHEDULES:
        return _Bound((), tuple(BoundModelExchangeInstance(inst, buffer, integrator, rtol) if inst.mode == "me"
                                else BoundInstance(inst, buffer) for inst in instances))
    clocked = BoundClockedInstance if schedule == "clocked" else BoundScheduledInstance
    return _Bound(tuple(clocked(inst, buffer) for inst in instances if inst.clock),
                  tuple(BoundInstance(inst, buffer) for inst in instances if not inst.clock))


# -- the Python loop: one macro step per schedule, over the bound instances ----------------------


def _gauss_seidel(bound: _Bound, buffer, t: float, h: float) -> None:
    """One macro step, components in order: set inputs from the latest outputs, step, read outputs."""
    t_end = t + h
    for b in bound.others:
        b.set_inputs(buffer, t)
        b.step(t, h)
        b.get_outputs(t_end)


def _jacobi(bound: _Bound, buffer, t: float, h: float) -> None:
    """One macro step: every component's inputs from the outputs at ``t``, then all step, then read."""
    t_end = t + h
    for b in bound.others:
        b.set_inputs(buffer, t)
    for b in bound.others:
        b.step(t, h)
    for b in bound.others:
        b.get_outputs(t_end)


def _clocked(bound: _Bound, buffer, t: float, h: float) -> None:
    """One macro step of the ``clocked`` schedule (module docstring): the tick at ``t`` of each clocked
    instance in dependency order, each back to Step Mode and stepped to ``t + h``, then the
    components without a clock as in :func:`_gauss_seidel`."""
    for b in bound.clocked:
        b.tick(buffer, t)
    for b in bound.clocked:
        b.advance(t, h)
    _gauss_seidel(bound, buffer, t, h)


def _scheduled(bound: _Bound, buffer, t: float, h: float) -> None:
    """One macro step of the ``scheduled`` schedule (module docstring): each clocked instance's
    activation at ``t`` in dependency order, then the components without a clock as in
    :func:`_gauss_seidel`."""
    for b in bound.clocked:
        b.activate(buffer, t)
    _gauss_seidel(bound, buffer, t, h)


MACRO_STEPS: Mapping[str, Callable[[_Bound, object, float, float], None]] = {
    "gauss-seidel": _gauss_seidel, "jacobi": _jacobi, "clocked": _clocked, "scheduled": _scheduled}
"""One macro step of each schedule, in Python."""


def _python_loop(macro_step, bound: _Bound, buffer, timeline: Timeline, recorder: Recorder,
                 requested: List[bool], bar, stop_when) -> None:
    """Every macro step of ``timeline`` in Python; Ctrl-C, the progress bar and ``stop_when``
    between them."""
    t0, h, points, steps = timeline.t0, timeline.h, timeline.points, timeline.steps
    decimation = recorder.decimation
    for k in range(timeline.n_steps):
        if points is None:
            macro_step(bound, buffer, t0 + k * h, h)
        else:
            macro_step(bound, buffer, points[k], steps[k])
        if (k + 1) % decimation == 0:
            recorder.sample(t0 + (k + 1) * h if points is None else points[k + 1])
        if requested:  # Ctrl-C, deferred to the end of a macro step (see _Interrupt)
            raise KeyboardInterrupt
        if bar is not None and (k + 1) % 1000 == 0:
            bar.update(1000)
        if stop_when is not None and (k + 1) % c_loop.CHUNK == 0 and stop_when(recorder.values, recorder.rows):
            break


# -- the C loop --------------------------------------------------------------------------------------


def _c_loop_for(schedule: str, instances: Sequence[Instance], bound: _Bound, buffer) -> Optional[c_loop.Loop]:
    """The C loop over ``bound``, or None: it has no clocks, runs only FMUs that run no Python, and only
    Co-Simulation instances (a Model Exchange one is integrated by :mod:`.model_exchange`, in Python)."""
    if (schedule in CLOCK_SCHEDULES or not c_loop.eligible(instances)
            or any(inst.mode == "me" for inst in instances)):
        return None
    library = c_loop.library()
    return None if library is None else c_loop.Loop(library, bound.others, buffer, schedule == "jacobi")


def _run_c_loop(loop: c_loop.Loop, timeline: Timeline, recorder: Recorder, requested: List[bool], bar,
                stop_when) -> None:
    """Every macro step of ``timeline`` in C, :data:`~.c_loop.CHUNK` at a time; Ctrl-C, the progress
    bar and ``stop_when`` between the chunks."""
    points = steps = None
    if timeline.points is not None:
        points, steps = np.array(timeline.points), np.array(timeline.steps)
    for k in range(0, timeline.n_steps, c_loop.CHUNK):
        k1 = min(k + c_loop.CHUNK, timeline.n_steps)
        recorder.room(rows_in_steps(k, k1, recorder.decimation))
        loop.run(k, k1, timeline.t0, timeline.h, points, steps, recorder)
        if requested:
            raise KeyboardInterrupt
        if bar is not None:
            bar.update(k1 - k)
        if stop_when is not None and stop_when(recorder.values, recorder.rows):
            break


def _progress_bar(progress: Optional[bool], n_steps: int):
    if progress is None:
        progress = sys.stderr.isatty() and n_steps >= 50_000
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=n_steps, unit="step", unit_scale=True, desc="co-simulation", file=sys.stderr)
