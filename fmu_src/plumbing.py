"""FMI plumbing shared by every hpdob-fmu slave (PythonFMU 0.7.0): no maths here.

Inside an FMU this module is ``<bundle>.plumbing`` of the FMU's private, versioned package
``_hpdob_fmu_<version>_<contenthash>_<Name>`` that also holds the core (``<bundle>.core``) and
PythonFMU's runtime (``<bundle>.pythonfmu``), hence the relative imports; :mod:`hpdob_fmu.fmus.pythonfmu`
assembles it.  Every PythonFMU FMU of a process shares one interpreter and one ``sys.modules``, so
nothing here is imported under a public name.

What a slave gets from :class:`HpdobSlave`:

* its variables, registered from :mod:`~.core.fmu_variables` (values live in ``self.values``);
* parameter checks at ``exit_initialization_mode`` (declared bounds, then the core's ``make_*``);
* ``do_step`` that checks the communication point, refuses non-finite inputs or outputs, commits
  a new state only when everything succeeded, and otherwise logs why and returns ``False``;
* get/set/serialise FMU state covering every variable and all internal state.

How errors reach the host.  PythonFMU 0.7.0 gives a Python slave two ways to fail: ``do_step``
returning ``False`` becomes ``fmi2Discard`` (the step is refused, the state is unchanged, and
``fmi2GetRealStatus(fmi2LastSuccessfulTime)`` is the start of the refused step); any exception
becomes ``fmi2Fatal``.  No path yields ``fmi2Error``.  A refused step is logged with status
``fmi2Error`` (category ``logStatusError``) and also to the standard :mod:`logging` logger
``hpdob_fmu.fmu``, because PythonFMU forwards FMI log messages only when the importer enabled
debug logging (``fmpy simulate --debug-logging``).  Parameter errors at
``fmi2ExitInitializationMode`` raise, so that call returns ``fmi2Fatal`` with the message.

The pieces this base is made of, each importable (and tested) on its own outside an FMU:
:mod:`.timing` (which communication steps a fixed-step or continuous FMU accepts, and the
tolerances), :mod:`.fmi_states` (the FMI 2.0 Co-Simulation state machine as one table; a call it
forbids raises, ``fmi2Fatal``, with a message naming the call and the state, and a ``fmi2DoStep``
outside stepComplete is refused like any bad step, ``fmi2Discard``) and :mod:`.pythonfmu_fixes`
(the PythonFMU 0.7.0 reference-count and printf workarounds).  A stop time given to
``fmi2SetupExperiment`` is enforced: a step past it is refused.
"""

from __future__ import annotations

import functools
import json
import logging
import math
from typing import Any, Callable, Dict, Optional, Tuple

from . import fmi_states, timing
from .core import fmu_records, fmu_variables, observers
from .core.errors import HpdobError, NonFiniteError, StepError, UsageError
from .fmi_states import INITIALIZATION_MODE, INSTANTIATED, STEP_COMPLETE, TERMINATED
from .pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from .pythonfmu.enums import Fmi2Status
from .pythonfmu_fixes import fatal_on_error, hold_module_globals, printf_safe_text

STATE_FORMAT = 1
BUNDLE = __name__.rpartition(".")[0]
LOGGER = logging.getLogger("hpdob_fmu.fmu")

_PYTHONFMU_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


def _allowed_in(function: str) -> Callable:
    """Refuse ``function`` in the states :data:`.fmi_states.ALLOWED` forbids (raise -> ``fmi2Fatal``)."""

    def decorate(method: Callable) -> Callable:
        @functools.wraps(method)
        def checked(self, *args, **kwargs):
            if not fmi_states.is_allowed(function, self.fmi_state):
                self._refuse_call(function)
            return method(self, *args, **kwargs)

        return fatal_on_error(checked)

    return decorate


class HpdobSlave(Fmi2Slave):
    """Base of every slave: registration, checks, commit-or-refuse stepping, FMU state.

    Subclasses implement :meth:`make_params` (call the core's ``make_*``), :meth:`initial` and
    :meth:`advance` (call the core), and :meth:`export_state` / :meth:`import_state`.
    """

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Hold the slave module's globals once per class definition (module docstring)."""
        super().__init_subclass__(**kwargs)
        hold_module_globals(cls, __name__)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)  # cheap, no I/O: PythonFMU instantiates the slave at build time
        declaration = fmu_variables.FMUS[type(self).__name__]
        self.declaration = declaration
        self.description = declaration.description
        self.values: Dict[str, Any] = {v.name: v.start for v in declaration.variables}
        self.params: Any = None
        self.state: Any = None
        self.start_time = 0.0
        self.stop_time: Optional[float] = None
        self.initialized = False
        self.fmi_state = INSTANTIATED
        self._parameters = tuple(v for v in declaration.variables if v.causality == "parameter")
        self._inputs = tuple(v.name for v in declaration.variables if v.causality == "input")
        self._outputs = tuple(v.name for v in declaration.variables if v.causality == "output")
        for v in declaration.variables:
            self.register_variable(self._scalar_variable(v))
        references = {var.name: vr for vr, var in self.vars.items()}
        self._real_names = {references[v.name]: v.name for v in declaration.variables if v.type == "Real"}
        self._real_inputs = {references[v.name]: v.name for v in declaration.variables
                             if v.type == "Real" and v.causality == "input"}

    def _scalar_variable(self, v: fmu_variables.Variable):
        def setter(value, name=v.name, causality=v.causality):
            if causality == "output" or (causality == "parameter" and self.initialized):
                raise UsageError(f"{name} ({causality}) cannot be set now")
            self.values[name] = value

        return _PYTHONFMU_TYPES[v.type](
            v.name,
            causality=Fmi2Causality[v.causality],
            variability=Fmi2Variability[v.variability],
            initial=Fmi2Initial.calculated if v.causality == "output" else None,
            description=v.description,
            getter=lambda name=v.name: self.values[name],
            setter=setter,
        )

    # -- hooks for the FMU slaves ----------------------------------------------------------------

    def make_params(self, values: Dict[str, Any]) -> Any:
        """Validated core parameters from the checked parameter values (core ``make_*``)."""
        raise NotImplementedError

    def initial(self, inputs: Dict[str, float]) -> Tuple[Any, Dict[str, float]]:
        """``(state, outputs)`` at ``fmi2ExitInitializationMode``."""
        raise NotImplementedError

    def advance(self, t: float, h: float, inputs: Dict[str, float]) -> Tuple[Any, Dict[str, float]]:
        """``(state, outputs)`` after the step ``[t, t + h]``; must not modify ``self``."""
        raise NotImplementedError

    def export_state(self) -> Any:
        """``self.state`` (and the communication bookkeeping) as JSON-able data."""
        raise NotImplementedError

    def import_state(self, data: Any) -> None:
        """Inverse of :meth:`export_state`."""
        raise NotImplementedError

    def check_communication(self, t: float, h: float) -> None:
        """Raise :class:`StepError` unless ``[t, t + h]`` is an acceptable next step."""
        raise NotImplementedError

    # -- FMI life cycle ----------------------------------------------------------------------------

    def to_xml(self, model_options: Optional[Dict[str, str]] = None):
        """PythonFMU's builder reads the start values through the getters, at build time only."""
        saved, self.fmi_state = self.fmi_state, INITIALIZATION_MODE
        try:
            return super().to_xml(model_options or {})
        finally:
            self.fmi_state = saved

    def _refuse_call(self, function: str) -> None:
        """Raise the :class:`UsageError` of ``function`` called in a state that forbids it."""
        message = f"{self.modelName} {self.instance_name!r}: {fmi_states.refusal(function, self.fmi_state)}"
        LOGGER.error(message)
        raise UsageError(message)

    @_allowed_in("fmi2SetupExperiment")
    def setup_experiment(self, start_time: float, stop_time: Optional[float], tolerance: Optional[float]):
        if not math.isfinite(start_time) or (stop_time is not None and not start_time <= stop_time < math.inf):
            message = (f"{self.modelName} {self.instance_name!r}: fmi2SetupExperiment(startTime = {start_time!r} s, "
                       f"stopTime = {stop_time!r} s): the start time must be finite and the stop time, if "
                       f"defined, finite and not before it")
            LOGGER.error(message)
            raise UsageError(message)
        self.start_time = float(start_time)
        self.stop_time = None if stop_time is None else float(stop_time)

    @_allowed_in("fmi2EnterInitializationMode")
    def enter_initialization_mode(self) -> None:
        self.fmi_state = INITIALIZATION_MODE

    @_allowed_in("fmi2Terminate")
    def terminate(self) -> None:
        self.fmi_state = TERMINATED

    @_allowed_in("fmi2ExitInitializationMode")
    def exit_initialization_mode(self) -> None:
        try:
            self.params = self._build_params()
            state, outputs = self.initial(self._checked_inputs())
            self._check_outputs(outputs)
        except HpdobError as error:
            message = f"{self.modelName} {self.instance_name!r}: {error} (fmi2ExitInitializationMode)"
            LOGGER.error(message)
            raise type(error)(message) from None
        self.state = state
        self.values.update(outputs)
        self.initialized = True
        self.fmi_state = STEP_COMPLETE

    def do_step(self, current_time: float, step_size: float) -> bool:
        # Commit or refuse: advance() returns a new state and outputs without touching self, and
        # they are committed below only when everything succeeded, so a refused step needs to undo
        # only what advance() mutates in place (volatile_state: the plant's noise generator).
        saved = self.volatile_state()
        try:
            if not fmi_states.is_allowed("fmi2DoStep", self.fmi_state):
                raise UsageError(fmi_states.refusal("fmi2DoStep", self.fmi_state))
            self.check_communication(current_time, step_size)
            state, outputs = self.advance(current_time, step_size, self._checked_inputs())
            self._check_outputs(outputs)
        except (Exception, KeyboardInterrupt) as error:  # refuse the step, keep the process and the state
            self.restore_volatile_state(saved)
            kind = ("" if isinstance(error, HpdobError) else "interrupted (Ctrl-C in the host)"
                    if isinstance(error, KeyboardInterrupt) else f"internal error {type(error).__name__}: ")
            message = (f"{self.modelName} {self.instance_name!r}: doStep(t = {current_time!r} s, "
                       f"h = {step_size!r} s) refused, state unchanged: {kind}{error}")
            self.log(printf_safe_text(message), Fmi2Status.error)  # PythonFMU passes it as a printf format
            LOGGER.error(message)
            return False
        self.state = state
        self.values.update(outputs)
        return True

    def _build_params(self) -> Any:
        checked = {v.name: fmu_variables.check_parameter(v, self.values[v.name]) for v in self._parameters}
        return self.make_params(checked)  # the core refuses coefficients that overflow, too

    def _checked_inputs(self) -> Dict[str, float]:
        values = self.values
        inputs = {name: values[name] for name in self._inputs}
        if not all(map(math.isfinite, inputs.values())):
            for name, value in inputs.items():
                if not math.isfinite(value):
                    raise NonFiniteError(f"input {name} = {value!r} is not finite")
        return inputs

    @staticmethod
    def _check_outputs(outputs: Dict[str, float]) -> None:
        if not all(map(math.isfinite, outputs.values())):
            for name, value in outputs.items():
                if not math.isfinite(value):
                    raise NonFiniteError(f"output {name} = {value!r} would not be finite")

    def volatile_state(self) -> Any:
        """What :meth:`advance` may change in place, saved before each step (default: nothing)."""
        return None

    def restore_volatile_state(self, saved: Any) -> None:
        """Undo in-place changes of a refused step (see :meth:`volatile_state`)."""

    # -- FMU state ---------------------------------------------------------------------------------

    def _capture(self) -> Dict[str, Any]:
        return {
            "format": STATE_FORMAT,
            "fmu": self.modelName,
            "bundle": BUNDLE,
            "values": dict(self.values),
            "start_time": self.start_time,
            "stop_time": self.stop_time,
            "initialized": self.initialized,
            "fmi_state": self.fmi_state,
            "internal": self.export_state() if self.initialized else None,
        }

    def _restore(self, saved: Dict[str, Any]) -> None:
        self.values = dict(saved["values"])
        self.start_time = saved["start_time"]
        self.stop_time = saved.get("stop_time")
        self.initialized = saved["initialized"]
        self.fmi_state = saved.get("fmi_state", STEP_COMPLETE if self.initialized else INSTANTIATED)
        if self.initialized:
            self.params = self._build_params()
            self.import_state(saved["internal"])

    @fatal_on_error
    def _get_fmu_state(self) -> Dict[str, Any]:
        return self._capture()

    @fatal_on_error
    def _set_fmu_state(self, state: Dict[str, Any]) -> None:
        expected = (STATE_FORMAT, self.modelName, BUNDLE)
        if not isinstance(state, dict) or "invalid" in state:
            raise UsageError(f"{self.modelName}: FMU state could not be decoded: {state!r:.200}")
        found = tuple(state.get(key) for key in ("format", "fmu", "bundle"))
        if found != expected:
            raise UsageError(f"{self.modelName}: FMU state {found!r} does not belong to this FMU {expected!r}")
        self._restore(state)

    @staticmethod
    def _fmu_state_to_bytes(state: Dict[str, Any]) -> bytes:
        return json.dumps(state, sort_keys=True).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> Any:
        try:  # never raise here: PythonFMU calls this on the class, where we cannot compensate
            return json.loads(state.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as error:
            return {"invalid": str(error)}

    # -- getters and setters ---------------------------------------------------------------------------

    @fatal_on_error
    def get_real(self, vrs):
        """PythonFMU's ``get_real`` over a precomputed reference -> name map (the per-step hot path)."""
        if not fmi_states.is_allowed("fmi2GetReal", self.fmi_state):
            self._refuse_call("fmi2GetReal")
        values, names = self.values, self._real_names
        try:
            return [float(values[names[vr]]) for vr in vrs]
        except KeyError:  # not a Real: PythonFMU's own method raises its TypeError
            return Fmi2Slave.get_real(self, vrs)

    @fatal_on_error
    def set_real(self, vrs, values):
        """PythonFMU's ``set_real``; inputs (settable until fmi2Terminate) through a precomputed map."""
        if not fmi_states.is_allowed("fmi2SetReal", self.fmi_state):
            self._refuse_call("fmi2SetReal")
        names = self._real_inputs
        if all(vr in names for vr in vrs):
            store = self.values
            for vr, value in zip(vrs, values):
                store[names[vr]] = value
            return None
        return Fmi2Slave.set_real(self, vrs, values)  # parameters and errors: the checking setters

    # an exception in any of these (unknown reference, wrong type, wrong state) must not crash the host
    get_integer = _allowed_in("fmi2GetInteger")(Fmi2Slave.get_integer)
    get_boolean = _allowed_in("fmi2GetBoolean")(Fmi2Slave.get_boolean)
    get_string = _allowed_in("fmi2GetString")(Fmi2Slave.get_string)
    set_integer = _allowed_in("fmi2SetInteger")(Fmi2Slave.set_integer)
    set_boolean = _allowed_in("fmi2SetBoolean")(Fmi2Slave.set_boolean)
    set_string = _allowed_in("fmi2SetString")(Fmi2Slave.set_string)


class FixedStepSlave(HpdobSlave):
    """A sampled FMU: one doStep = one sample of period ``Ts``; samples counted as integers.

    The doStep at ``t_k = t_start + k Ts`` processes sample ``k`` (docs/design.md section 2); subclasses
    implement :meth:`sample`.  Before the first doStep the outputs are, unless :meth:`initial` is
    overridden, a preview of sample 0 with the inputs present at ``fmi2ExitInitializationMode``
    (the observers' start values).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.next_sample = 0

    def sample(self, k: int, state: Any, inputs: Dict[str, float]) -> Tuple[Any, Dict[str, float]]:
        """``(state, outputs)`` of sample ``k`` from the state after sample ``k - 1``."""
        raise NotImplementedError

    def initial(self, inputs):
        self.next_sample = 0
        return self.sample(0, None, inputs)

    def advance(self, t, h, inputs):
        return self.sample(self.next_sample, self.state, inputs)

    def check_communication(self, t: float, h: float) -> None:
        problem = timing.fixed_step_problem(self.modelName, t, h, self.values["Ts"], self.start_time,
                                            self.next_sample, self.stop_time)
        if problem is not None:
            raise StepError(problem)

    def _capture(self):
        saved = super()._capture()
        saved["next_sample"] = self.next_sample
        return saved

    def _restore(self, saved):
        super()._restore(saved)
        self.next_sample = int(saved["next_sample"])

    def do_step(self, current_time, step_size):
        ok = super().do_step(current_time, step_size)
        if ok:
            self.next_sample += 1
        return ok


class ContinuousSlave(HpdobSlave):
    """A continuous-time FMU: any positive step, but contiguous (``t`` = end of the last step)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.time = 0.0

    def initial(self, inputs):
        self.time = self.start_time
        return self.initial_at(self.start_time, inputs)

    def initial_at(self, t0: float, inputs: Dict[str, float]) -> Tuple[Any, Dict[str, float]]:
        """``(state, outputs)`` at the start time ``t0``."""
        raise NotImplementedError

    def check_communication(self, t: float, h: float) -> None:
        problem = timing.continuous_problem(t, h, self.time, self.stop_time)
        if problem is not None:
            raise StepError(problem)

    def _capture(self):
        saved = super()._capture()
        saved["time"] = self.time
        return saved

    def _restore(self, saved):
        super()._restore(saved)
        self.time = float(saved["time"])

    def do_step(self, current_time, step_size):
        ok = super().do_step(current_time, step_size)
        if ok:
            self.time = current_time + step_size
        return ok


class ObserverSlave(FixedStepSlave):
    """The observer FMUs over :mod:`~.core.observers`; the order comes from the FMU name.

    Sample 0 is :func:`~.core.observers.start`, sample ``k > 0`` is :func:`~.core.observers.step`
    with ``q(k)``, ``qd(k)`` and ``u = u(k-1)`` (docs/design.md section 2).
    """

    def make_params(self, values):
        return fmu_records.params_from_values(self.modelName, values)

    def sample(self, k, state, inputs):
        if k == 0:  # start() refuses a non-finite state; step() checks what derives from it
            new = observers.start(self.params, inputs["q"], inputs["qd"], self.values["tau_hat_start"])
        else:
            new = observers.step(self.params, state, inputs["q"], inputs["qd"], inputs["u"])
        return new, {name: getattr(new, name) for name in self._outputs}

    def export_state(self):
        return self.state._asdict()

    def import_state(self, data):
        self.state = observers.ObserverState(**{**data, "history": tuple(data["history"])})
