"""The per-version call table of the master: FMI 2.0 and FMI 3.0 Co-Simulation and Model Exchange through FMPy.

The master (:mod:`.master`) has one loop for both versions.  What differs between them is kept
here, in one small table per version (:class:`Calls`):

- the fmpy class (``FMU2Slave`` / ``FMU3Slave``, ``FMU2Model`` / ``FMU3Model`` for Model Exchange)
  and how an instance is created and logs (FMI 3.0 with ``eventModeUsed`` for the clocked FMUs of
  the ``clocked`` schedule, or as Scheduled Execution instances for the ``scheduled`` one, whose
  clock calls the master binds itself);
- the names of the Model Exchange functions (:class:`ModelExchangeNames`) and the event update
  (``fmi2NewDiscreteStates`` with its ``fmi2EventInfo``, ``fmi3UpdateDiscreteStates`` with six output
  arguments) as one bound call returning the same four values (:meth:`Calls.event_update`);
- the names of the three hot-path functions (``fmi2SetReal``/``fmi3SetFloat64``,
  ``fmi2DoStep``/``fmi3DoStep``, ``fmi2GetReal``/``fmi3GetFloat64``) and the arguments that FMI 3.0
  adds after those of FMI 2.0: ``nValues`` of the array setters and getters, and the four output
  flags of ``fmi3DoStep`` (event encountered, terminate simulation, early return, last successful
  time), bound once per instance;
- initialisation: FMI 2.0 ``fmi2SetupExperiment`` + ``fmi2EnterInitializationMode``, FMI 3.0
  ``fmi3EnterInitializationMode`` with the same start and stop time;
- the setter of each variable type (FMI 2.0 ``Real``/``Integer``/``Boolean``/``String``; FMI 3.0
  ``Float64``, the integer types, ``Boolean``, ``String``).

The loop calls ``set(c, vrs, n, values, *set_tail)``, ``do_step(c, t, h, 1, *step_tail)`` and
``get(c, vrs, n, values, *get_tail)``; the tails are ``()`` for FMI 2.0, so an FMI 2.0 run makes
exactly the calls it made before this table existed.  The master reads only the status of
``fmi3DoStep``: an FMU of this package that cannot complete a step returns ``fmi3Error``; the output
flags (``terminateSimulation`` with an OK status, ``earlyReturn``, which the master does not
allow) are not looked at.

FMI 3.0 messages arrive through ``logMessage(instanceEnvironment, status, category, message)``,
already formatted (no variadic arguments, so no fmpy logger proxy); each instance gets its own
callback, which knows the instance's name and appends to the same per-instance message store as
the FMI 2.0 logger.
"""

from __future__ import annotations

import ctypes
import os
from typing import Callable, Deque, Dict, Mapping, NamedTuple, Tuple

from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2Boolean, fmi2EventInfo, fmi2Integer, fmi2Real
from fmpy.fmi3 import FMU3Model, FMU3ScheduledExecution, FMU3Slave

from ..core.errors import SystemDefinitionError
from .fmi_logging import message_line


INTEGER_TYPES = {  # FMI 3.0 integer types -> ctypes
    "Int8": ctypes.c_int8, "UInt8": ctypes.c_uint8, "Int16": ctypes.c_int16, "UInt16": ctypes.c_uint16,
    "Int32": ctypes.c_int32, "UInt32": ctypes.c_uint32, "Int64": ctypes.c_int64, "UInt64": ctypes.c_uint64,
}
SSP_TYPES = {"Float64": "Real", "Float32": "Real", **{name: "Integer" for name in INTEGER_TYPES}}
"""FMI 3.0 variable types as the SSP (and FMI 2.0) type names: what an SSD binding is compared with."""


def ssp_type(fmi_type: str) -> str:
    """The FMI 2.0 / SSP name of a variable type (``Float64`` -> ``Real``, ``Int32`` -> ``Integer``)."""
    return SSP_TYPES.get(fmi_type, fmi_type)


def fmi_major(model) -> int:
    """2 or 3: the major FMI version of an fmpy ``ModelDescription``."""
    return int(str(model.fmiVersion).split(".")[0])


class ModelExchangeNames(NamedTuple):
    """The names of the Model Exchange functions of one FMI version (the event update is
    :meth:`Calls.event_update`)."""

    enter_event_mode: str
    enter_continuous_time_mode: str
    update_discrete_states: str
    set_time: str
    set_states: str
    get_states: str
    get_derivatives: str
    get_nominals: str


class Calls:
    """What one FMI version needs from the master: instantiate, initialise, set, step, get."""

    version = 0
    set_real = do_step = get_real = terminate = exit_initialization = reset = ""
    me: ModelExchangeNames

    def open(self, model, unzip_dir: str, name: str, fmi2_callbacks, messages: Dict[str, Deque[str]],
             event_mode: bool = False, scheduled: bool = False, interface: str = "cs"):
        """The fmpy instance of a new, instantiated FMU (with logging on): a Co-Simulation slave (FMI
        3.0: with Event Mode used when ``event_mode``, for the clocked schedule, or as a Scheduled
        Execution instance when ``scheduled``, for the scheduled one), or, with ``interface="me"``,
        a Model Exchange model."""
        raise NotImplementedError

    def event_update(self, fmu) -> Callable[[], Tuple[int, bool, bool, bool, float]]:
        """The event update of the Model Exchange instance ``fmu``, bound once: a call returns
        ``(status, again, terminate, next_event_defined, next_event_time)``."""
        raise NotImplementedError

    def enter_initialization(self, call: Callable, set_parameters: Callable[[], None], t0: float,
                             stop_time: float) -> None:
        """Set the parameters and enter initialization mode at ``t0`` with ``stop_time`` defined
        (``call(function, time, *args)`` makes one checked call)."""
        raise NotImplementedError

    def setter(self, kind: str) -> Tuple[str, object, Callable]:
        """``(function, ctype, convert)`` of a variable type; ``KeyError`` if unknown."""
        raise NotImplementedError

    def set_tail(self, n: int) -> tuple:
        return ()

    def step_tail(self, fmu) -> tuple:
        """The arguments of the doStep function after ``noSetFMUStatePriorToCurrentPoint``."""
        return ()


def load_binary(slave_class, **kwargs):
    """``slave_class(**kwargs)`` (fmpy's ``FMU2Slave``/``FMU3Slave``), keeping the working directory.

    fmpy changes into the binary's folder to load it and changes back only when the load succeeds:
    after a binary that fails to load, the process would be left in the FMU's extraction folder,
    which the master deletes (every later relative path, an output file included, would fail).
    """
    cwd = os.getcwd()
    try:
        return slave_class(**kwargs)
    finally:
        os.chdir(cwd)


class Fmi2Calls(Calls):
    version = 2
    set_real, do_step, get_real, terminate = "fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2Terminate"
    reset = "fmi2Reset"
    exit_initialization = "fmi2ExitInitializationMode"
    me = ModelExchangeNames("fmi2EnterEventMode", "fmi2EnterContinuousTimeMode", "fmi2NewDiscreteStates",
                            "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetContinuousStates", "fmi2GetDerivatives",
                            "fmi2GetNominalsOfContinuousStates")

    def open(self, model, unzip_dir, name, fmi2_callbacks, messages, event_mode=False, scheduled=False,
             interface="cs"):
        if interface == "me":
            fmu = load_binary(FMU2Model, guid=model.guid, unzipDirectory=unzip_dir,
                              modelIdentifier=model.modelExchange.modelIdentifier, instanceName=name)
        else:
            fmu = load_binary(FMU2Slave, guid=model.guid, unzipDirectory=unzip_dir,
                              modelIdentifier=model.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate(callbacks=fmi2_callbacks, loggingOn=True)
        return fmu

    def event_update(self, fmu):
        function, c = fmu._functions[self.me.update_discrete_states], fmu.component
        info = fmi2EventInfo()
        reference = ctypes.byref(info)

        def update():
            status = function(c, reference)
            return (status, info.newDiscreteStatesNeeded != 0, info.terminateSimulation != 0,
                    info.nextEventTimeDefined != 0, info.nextEventTime)

        return update

    def enter_initialization(self, call, set_parameters, t0, stop_time):
        call("fmi2SetupExperiment", t0, 0, 0.0, t0, 1, stop_time)
        set_parameters()
        call("fmi2EnterInitializationMode", t0)

    def setter(self, kind):
        return {"Real": ("fmi2SetReal", fmi2Real, float), "Integer": ("fmi2SetInteger", fmi2Integer, int),
                "Boolean": ("fmi2SetBoolean", fmi2Boolean, bool),
                "String": ("fmi2SetString", ctypes.c_char_p, lambda v: str(v).encode())}[kind]


class Fmi3Calls(Calls):
    version = 3
    set_real, do_step, get_real, terminate = "fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64", "fmi3Terminate"
    reset = "fmi3Reset"
    exit_initialization = "fmi3ExitInitializationMode"
    me = ModelExchangeNames("fmi3EnterEventMode", "fmi3EnterContinuousTimeMode", "fmi3UpdateDiscreteStates",
                            "fmi3SetTime", "fmi3SetContinuousStates", "fmi3GetContinuousStates",
                            "fmi3GetContinuousStateDerivatives", "fmi3GetNominalsOfContinuousStates")

    def open(self, model, unzip_dir, name, fmi2_callbacks, messages, event_mode=False, scheduled=False,
             interface="cs"):
        log: Deque[str] = messages[name]  # the master's store of this instance's last messages

        def log_message(environment, status, category, message) -> None:
            log.append(message_line(status, message))

        if interface == "me":
            fmu = load_binary(FMU3Model, guid=model.guid, unzipDirectory=unzip_dir,
                              modelIdentifier=model.modelExchange.modelIdentifier, instanceName=name)
            fmu.instantiate(loggingOn=True, logMessage=log_message)  # fmpy keeps the callback
            return fmu
        if scheduled:
            fmu = load_binary(FMU3ScheduledExecution, guid=model.guid, unzipDirectory=unzip_dir,
                              modelIdentifier=model.scheduledExecution.modelIdentifier, instanceName=name)
            fmu.instantiate(loggingOn=True, logMessage=log_message)
        else:
            fmu = load_binary(FMU3Slave, guid=model.guid, unzipDirectory=unzip_dir,
                              modelIdentifier=model.coSimulation.modelIdentifier, instanceName=name)
            fmu.instantiate(loggingOn=True, eventModeUsed=event_mode, logMessage=log_message)  # fmpy keeps the callback
        fmu._hpdob_flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
        return fmu

    def enter_initialization(self, call, set_parameters, t0, stop_time):
        set_parameters()  # FMI 3.0 has no setupExperiment: the times come with fmi3EnterInitializationMode
        call("fmi3EnterInitializationMode", t0, False, 0.0, t0, True, stop_time)

    def setter(self, kind):
        if kind in INTEGER_TYPES:
            return f"fmi3Set{kind}", INTEGER_TYPES[kind], int
        return {"Float64": ("fmi3SetFloat64", ctypes.c_double, float),
                "Float32": ("fmi3SetFloat32", ctypes.c_float, float),
                "Boolean": ("fmi3SetBoolean", ctypes.c_bool, bool),
                "String": ("fmi3SetString", ctypes.c_char_p, lambda v: str(v).encode())}[kind]

    def event_update(self, fmu):
        function, c = fmu._functions[self.me.update_discrete_states], fmu.component
        flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
        references = tuple(ctypes.byref(flag) for flag in flags)  # the six outputs, in the standard's order
        again, terminate, _, _, defined, next_time = flags

        def update():
            status = function(c, *references)
            return status, again.value, terminate.value, defined.value, next_time.value

        return update

    def set_tail(self, n):
        return (n,)  # nValues: one value per scalar variable

    def step_tail(self, fmu) -> tuple:
        return tuple(ctypes.byref(flag) for flag in fmu._hpdob_flags)


CALLS: Mapping[int, Calls] = {2: Fmi2Calls(), 3: Fmi3Calls()}


def calls_for(model) -> Calls:
    """The call table of an fmpy ``ModelDescription`` (FMI 2.0 or 3.0 Co-Simulation)."""
    major = fmi_major(model)
    if major not in CALLS:
        raise SystemDefinitionError(f"FMI version {model.fmiVersion!r} of {model.modelName!r} is not supported: "
                                    "use FMI 2.0 or 3.0 Co-Simulation FMUs")
    return CALLS[major]
