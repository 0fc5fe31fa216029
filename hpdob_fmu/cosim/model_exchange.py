"""Model Exchange components in the master: the master integrates them and handles their time events.

A :class:`BoundModelExchangeInstance` has the three calls of a Co-Simulation
:class:`~.bound_instances.BoundInstance` (set the inputs at ``t``, step from ``t`` by ``h``, get the
outputs at ``t + h``), so both macro steps of the master (Gauss-Seidel and Jacobi) run it unchanged;
what a step does depends on whether the FMU has continuous states:

- **sampled** (no continuous states: the observers, the controller): its time event at ``t``
  (sample ``k``) is taken in Event Mode with the inputs set at ``t``; the outputs then hold until
  the next event.  Events strictly inside ``(t, t + h)`` are taken with the same inputs.
- **continuous** (the plant): the inputs are held over ``[t, t + h]``; the states are integrated
  from event to event (the times the FMU reports as ``nextEventTime``), each event handled where it
  falls, and an event at ``t + h`` is handled before the outputs of ``t + h`` are read.

A time event within :data:`~hpdob_fmu.core.interfaces.EVENT_TOLERANCE` ``max(1, |t|)`` of a
segment's end counts as at that end.  An event is: ``SetTime``, the states, ``EnterEventMode``, the
event update until no other iteration is asked for (at most :data:`EVENT_ITERATIONS`; an FMU that
asks to terminate is an error, as in the clocked master), the states read back,
``EnterContinuousTimeMode``.  After initialisation the FMU is in Event Mode at ``t0``; the first step
completes that event.

Integrators (:data:`~hpdob_fmu.core.interfaces.INTEGRATORS`):

- ``rk4``: classical Runge-Kutta with a fixed number of sub-steps per segment (the component's
  :data:`SUBSTEPS` parameter, else 1), written as the Co-Simulation plant's sub-steps are: time is
  ``ts + i dt``, never accumulated, and a segment without an event inside is one of length ``h``.
  On the native ServoPlant it gives the Co-Simulation plant's bits.
- ``cvode``: SUNDIALS CVode (BDF, dense Newton) through FMPy's ``CVodeSolver``, with a relative
  tolerance and absolute tolerances of that times each state's nominal value; restarted at each
  segment (the inputs and the discrete states change there).

Every FMI call's status is tested; a failure goes to :meth:`~.instances.Instance.fail` and becomes
the run's :class:`~hpdob_fmu.core.errors.CosimError` with the rows recorded so far, as for
Co-Simulation.  The C loop (:mod:`.c_loop`) runs Co-Simulation instances only: a system with a Model
Exchange component runs the master's Python loop.
"""

from __future__ import annotations

import ctypes
import math
from typing import Callable, Optional

from ..core.errors import CosimError, SystemDefinitionError
from ..core.formatting import seconds
from ..core.interfaces import DEFAULT_INTEGRATOR, DEFAULT_RTOL, EVENT_TOLERANCE, INTEGRATORS
from .bound_instances import BoundInstance

SUBSTEPS = "n_substeps"
"""The parameter whose value is the number of RK4 sub-steps per segment (the ServoPlant's own)."""
EVENT_ITERATIONS = 100
"""Event updates at one time before the master gives up on an FMU that keeps asking for another."""


def tolerance(t: float) -> float:
    """How near ``t`` a time event counts as at ``t``."""
    return EVENT_TOLERANCE * max(1.0, abs(t))


class BoundModelExchangeInstance(BoundInstance):
    """A Model Exchange instance with the set-inputs, step and get-outputs calls of a Co-Simulation one.

    Parameters
    ----------
    instance : Instance
        Instantiated with ``interface="me"``, initialised (in Event Mode at ``t0``).
    buffer
        The system's output buffer.
    integrator : {"rk4", "cvode"}
    rtol : float
        CVode's relative tolerance.
    """

    __slots__ = ("nx", "enter_event_mode", "enter_continuous_time_mode", "update", "set_time", "set_states",
                 "get_states", "get_derivatives", "names", "states", "derivatives", "in_event_mode", "next_event",
                 "integrate")

    def __init__(self, instance, buffer, integrator: str = DEFAULT_INTEGRATOR, rtol: float = DEFAULT_RTOL) -> None:
        super().__init__(instance, buffer)
        if integrator not in INTEGRATORS:
            raise SystemDefinitionError(f"integrator = {integrator!r} must be one of {', '.join(INTEGRATORS)}")
        names = self.names = instance.api.me
        functions = instance.fmu._functions
        self.enter_event_mode = functions[names.enter_event_mode]
        self.enter_continuous_time_mode = functions[names.enter_continuous_time_mode]
        self.update = instance.api.event_update(instance.fmu)
        self.set_time = functions[names.set_time]
        self.set_states = functions[names.set_states]
        self.get_states = functions[names.get_states]
        self.get_derivatives = functions[names.get_derivatives]
        self.nx = int(instance.plan.model.numberOfContinuousStates or 0)
        self.states = (ctypes.c_double * max(self.nx, 1))()
        self.derivatives = (ctypes.c_double * max(self.nx, 1))()
        self.in_event_mode = True  # after fmi2/fmi3ExitInitializationMode
        self.next_event = math.inf  # the next time event the FMU announced (inf: none)
        self.integrate: Optional[Callable[[float, float], None]] = None
        if self.nx:
            self._check(self.get_states(self.c, self.states, self.nx), names.get_states, 0.0)
            if integrator == "rk4":
                self.integrate = RungeKutta4(self, substeps(instance.plan)).integrate
            else:
                self.integrate = CVode(self, rtol).integrate

    def _check(self, status: int, function: str, t: float) -> None:
        if status > 1:
            self.instance.fail(status, function, t)

    # -- the three calls of a macro step --------------------------------------------------------------

    def set_inputs(self, buffer, t: float) -> None:
        """A sampled instance with an event due at ``t`` enters Event Mode first; then set the inputs."""
        if not self.nx and not self.in_event_mode and self.next_event <= t + tolerance(t):
            self._check(self.set_time(self.c, t), self.names.set_time, t)
            self._check(self.enter_event_mode(self.c), self.names.enter_event_mode, t)
            self.in_event_mode = True
        super().set_inputs(buffer, t)

    def step(self, t: float, h: float) -> None:
        """Finish the event at ``t`` (if any), then integrate to ``t + h`` (events inside handled)."""
        if self.in_event_mode:
            self._settle(t)
        elif self.nx and self.next_event <= t + tolerance(t):
            self._event(t)
        t_end = t + h
        inside = t_end - tolerance(t_end)
        if not self.nx:
            while self.next_event < inside:  # with the inputs set at t
                event = self.next_event
                self._event(event)
                self._advanced(event)
            return
        start = t
        while self.next_event < inside:
            event = self.next_event
            if event > start + tolerance(start):
                self.integrate(start, event - start)  # the segment up to the event (the CS plant's t_switch - t0)
                start = event
            self._event(start)
            self._advanced(start)
        self.integrate(start, h if start == t else t_end - start)
        self._check(self.set_time(self.c, t_end), self.names.set_time, t_end)
        self._check(self.set_states(self.c, self.states, self.nx), self.names.set_states, t_end)
        if self.next_event <= t_end + tolerance(t_end):
            self._event(t_end)

    # -- events -----------------------------------------------------------------------------------

    def _event(self, t: float) -> None:
        """A time event at ``t``: time and states set, Event Mode, the event update, back to Continuous-Time Mode."""
        self._check(self.set_time(self.c, t), self.names.set_time, t)
        if self.nx:
            self._check(self.set_states(self.c, self.states, self.nx), self.names.set_states, t)
        self._check(self.enter_event_mode(self.c), self.names.enter_event_mode, t)
        self.in_event_mode = True
        self._settle(t)

    def _settle(self, t: float) -> None:
        """In Event Mode at ``t``: the event update until settled, the states read back, Continuous-Time Mode."""
        for _ in range(EVENT_ITERATIONS):
            status, again, terminate, defined, next_time = self.update()
            self._check(status, self.names.update_discrete_states, t)
            if terminate:
                self._refuse(f"{self.names.update_discrete_states} asked to terminate at t = {seconds(t)}, which the "
                             "master does not implement", t)
            if not again:
                break
        else:
            self._refuse(f"{self.names.update_discrete_states} asked for another event iteration "
                         f"{EVENT_ITERATIONS} times at t = {seconds(t)}", t)
        self.next_event = next_time if defined else math.inf
        if self.nx:  # an event may change the states
            self._check(self.get_states(self.c, self.states, self.nx), self.names.get_states, t)
        self._check(self.enter_continuous_time_mode(self.c), self.names.enter_continuous_time_mode, t)
        self.in_event_mode = False

    def _advanced(self, t: float) -> None:
        """Refuse an FMU whose next time event, after the event at ``t``, is ``t`` again (the step would not end)."""
        if self.next_event <= t + tolerance(t):
            self._refuse(f"after the time event at t = {seconds(t)} the next one is announced at t = "
                         f"{seconds(self.next_event)}, not later", t)

    def _refuse(self, what: str, t: float) -> None:
        inst = self.instance
        inst.failed = True
        raise CosimError(f"component {inst.name!r}: {what}", component=inst.name, time=t)


def substeps(plan) -> int:
    """RK4 sub-steps per segment of a component: its :data:`SUBSTEPS` value (given, else declared), else 1."""
    given = {name: value for name, _, _, value in plan.parameters}
    if SUBSTEPS in given:
        return int(given[SUBSTEPS])
    declared = {v.name: v for v in plan.model.modelVariables}.get(SUBSTEPS)
    return int(declared.start) if declared is not None and declared.start is not None else 1


class RungeKutta4:
    """Fixed-step classical RK4 over a segment, on the states of a :class:`BoundModelExchangeInstance`.

    One segment ``[ts, ts + H]`` is ``n`` sub-steps; sub-step ``i`` (times ``ts + i dt``, never
    accumulated; ``half = 0.5 dt``, ``sixth = dt / 6``)::

        k1 = f(t, x);  k2 = f(t + half, x + half k1);  k3 = f(t + half, x + half k2)
        k4 = f(ts + (i + 1) dt, x + dt k3);  x = x + sixth (k1 + 2 (k2 + k3) + k4)

    with ``f`` = ``SetTime``, ``SetContinuousStates``, the derivatives: the operations, in their order,
    of the Co-Simulation plant's sub-steps (``fmu_src/native/model_library/hpdob_plant.c``).
    """

    def __init__(self, bound: BoundModelExchangeInstance, n: int) -> None:
        if n < 1:
            raise SystemDefinitionError(f"component {bound.instance.name!r}: {SUBSTEPS} = {n} must be >= 1")
        self.bound, self.n = bound, n
        self.stage = (ctypes.c_double * bound.nx)()

    def integrate(self, ts: float, length: float) -> None:
        """Advance the bound instance's states from ``ts`` over ``length``."""
        b = self.bound
        n, nx, c, stage, dx, x = self.n, b.nx, b.c, self.stage, b.derivatives, b.states
        set_time, set_states, get_derivatives = b.set_time, b.set_states, b.get_derivatives
        names = b.names

        def f(t: float, values: list) -> list:
            stage[:] = values
            status = set_time(c, t)
            if status > 1:
                b.instance.fail(status, names.set_time, t)
            status = set_states(c, stage, nx)
            if status > 1:
                b.instance.fail(status, names.set_states, t)
            status = get_derivatives(c, dx, nx)
            if status > 1:
                b.instance.fail(status, names.get_derivatives, t)
            return dx[:]

        dt = length / n
        half = 0.5 * dt
        sixth = dt / 6.0
        state = x[:]
        for i in range(n):
            t = ts + i * dt
            t_mid = t + half
            t_end = ts + (i + 1) * dt
            k1 = f(t, state)
            k2 = f(t_mid, [xi + half * ki for xi, ki in zip(state, k1)])
            k3 = f(t_mid, [xi + half * ki for xi, ki in zip(state, k2)])
            k4 = f(t_end, [xi + dt * ki for xi, ki in zip(state, k3)])
            state = [xi + sixth * (a + 2.0 * (b2 + b3) + d) for xi, a, b2, b3, d in zip(state, k1, k2, k3, k4)]
        x[:] = state


class CVode:
    """SUNDIALS CVode (through FMPy) over a segment, on the states of a :class:`BoundModelExchangeInstance`."""

    def __init__(self, bound: BoundModelExchangeInstance, rtol: float) -> None:
        from fmpy.sundials import CVodeSolver  # loads the SUNDIALS libraries: only when CVode is chosen

        if not (math.isfinite(rtol) and 0 < rtol < 1):
            raise SystemDefinitionError(f"relative tolerance = {rtol!r} must satisfy 0 < rtol < 1")
        self.bound = bound
        self.failure: Optional[tuple] = None  # (status, function, t) of an FMI call that failed inside CVode
        c, nx, names = bound.c, bound.nx, bound.names
        nominals = bound.instance.fmu._functions[names.get_nominals]
        failure = self

        def checked(function, name):
            def call(*args):
                status = function(c, *args)
                if status > 1 and failure.failure is None:
                    failure.failure = (status, name, failure.time)
                return status
            return call

        set_time = checked(bound.set_time, names.set_time)

        def time(t):
            failure.time = t
            set_time(t)

        self.time = 0.0
        outer = self

        class Solver(CVodeSolver):
            def f(self, t, y, ydot, user_data):  # a failed FMI call stops CVode (fmpy's f returns 0 regardless)
                super().f(t, y, ydot, user_data)
                return -1 if outer.failure is not None else 0

        self.solver = Solver(nx=nx, nz=0, get_x=checked(bound.get_states, names.get_states),
                             set_x=checked(bound.set_states, names.set_states),
                             get_dx=checked(bound.get_derivatives, names.get_derivatives), get_z=lambda z, n: 0,
                             get_nominals=checked(nominals, names.get_nominals), set_time=time, input=_NoInput(),
                             startTime=0.0, relativeTolerance=rtol)

    def integrate(self, ts: float, length: float) -> None:
        """Advance the bound instance's states from ``ts`` over ``length`` (CVode restarted at ``ts``)."""
        b = self.bound
        b._check(b.set_states(b.c, b.states, b.nx), b.names.set_states, ts)
        t_end = ts + length
        try:
            self.solver.reset(ts)
            self.solver.step(ts, t_end)
        except RuntimeError as error:  # fmpy's CVodeSolver on a negative CVode flag
            if self.failure is None:
                b.instance.failed = True
                raise CosimError(f"component {b.instance.name!r}: CVode failed between t = {seconds(ts)} and "
                                 f"{seconds(t_end)}: {error}", component=b.instance.name, time=ts) from None
        if self.failure is not None:
            status, function, t = self.failure
            b.instance.fail(status, function, t)
        b._check(b.get_states(b.c, b.states, b.nx), b.names.get_states, t_end)


class _NoInput:
    """FMPy's solver asks its input object for the inputs at a root-function call; the master sets them itself."""

    def apply(self, time, **kwargs) -> None:
        pass
