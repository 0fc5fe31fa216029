"""What a macro step calls on one instance, bound once per run: the records both loops read.

A :class:`BoundInstance` holds, as named fields, the C entry points, the value-reference and
value arrays, the buffer indexes of the inputs and the address of the outputs in the system's
output buffer of one :class:`~.instances.Instance`.  The master's Python loop calls its three
methods per macro step; the C loop (:mod:`.c_loop`) copies the same fields into its C struct.
:class:`BoundClockedInstance` adds what one tick of a clocked FMU calls (Event Mode, the input
clock, ``fmi3UpdateDiscreteStates``), :class:`BoundScheduledInstance` what one activation of a
Scheduled Execution instance calls.

Each method tests the returned status inline (``status > 1``: above ``fmi2Warning``) and hands a
failure to :meth:`~.instances.Instance.fail`, which raises.
"""

from __future__ import annotations

import ctypes

from ..core.errors import CosimError
from ..core.formatting import seconds


class BoundInstance:
    """One instance's set-inputs, doStep and get-outputs calls, bound to the system's output buffer."""

    __slots__ = ("instance", "version", "c", "set_real", "do_step", "get_real", "in_vrs", "n_in", "in_values",
                 "inputs", "out_vrs", "n_out", "output_offset", "outputs", "set_tail", "step_tail", "get_tail",
                 "set_args", "get_args")

    def __init__(self, instance, buffer) -> None:
        plan = instance.plan
        self.instance = instance  # the Instance whose fail() raises the run's error
        self.version = instance.api.version  # 2 or 3
        self.c = instance.c  # the fmi2Component / fmi3Instance
        self.set_real, self.do_step, self.get_real = instance.set_real, instance.do_step, instance.get_real
        self.in_vrs, self.n_in, self.in_values = instance.in_vrs, instance.n_in, instance.in_values
        self.inputs = tuple(enumerate(plan.input_sources))  # (input index, index in the output buffer)
        self.out_vrs, self.n_out = instance.out_vrs, instance.n_out
        self.output_offset = plan.output_offset  # index of the first output in the buffer
        self.outputs = ctypes.cast(ctypes.addressof(buffer) + 8 * plan.output_offset, ctypes.POINTER(ctypes.c_double))
        self.set_tail, self.step_tail, self.get_tail = instance.set_tail, instance.step_tail, instance.get_tail
        # the whole argument lists of the set and get calls, built once: one attribute load per call
        # instead of five keeps the Python loop as fast as over plain tuples
        self.set_args = (self.c, self.in_vrs, self.n_in, self.in_values, *self.set_tail)
        self.get_args = (self.c, self.out_vrs, self.n_out, self.outputs, *self.get_tail)

    def set_inputs(self, buffer, t: float) -> None:
        """Gather the inputs from the output buffer and set them (``fmi2SetReal`` / ``fmi3SetFloat64``)."""
        if self.n_in:
            values = self.in_values
            for i, source in self.inputs:
                values[i] = buffer[source]
            status = self.set_real(*self.set_args)  # (c, in_vrs, n_in, in_values, *set_tail)
            if status > 1:
                self.instance.fail(status, self.instance.api.set_real, t)

    def step(self, t: float, h: float) -> None:
        """``fmi2DoStep`` / ``fmi3DoStep`` from ``t`` by ``h``."""
        status = self.do_step(self.c, t, h, 1, *self.step_tail)
        if status > 1:
            self.instance.fail(status, self.instance.api.do_step, t)

    def get_outputs(self, t: float) -> None:
        """Read the outputs into the output buffer (``fmi2GetReal`` / ``fmi3GetFloat64``); ``t``: their time."""
        if self.n_out:
            status = self.get_real(*self.get_args)  # (c, out_vrs, n_out, outputs, *get_tail)
            if status > 1:
                self.instance.fail(status, self.instance.api.get_real, t)


class BoundClockedInstance(BoundInstance):
    """A clocked instance (Event Mode used): its tick at ``t_k`` and its return to Step Mode.

    ``in_event_mode`` is true after initialisation (the FMU is in Event Mode then) and after
    :meth:`tick`, false after :meth:`advance`.
    """

    __slots__ = ("enter_event_mode", "set_clock", "clock_vr", "clock_on", "update_discrete_states", "flags",
                 "flag_refs", "enter_step_mode", "in_event_mode")

    def __init__(self, instance, buffer) -> None:
        super().__init__(instance, buffer)
        functions = instance.fmu._functions
        self.enter_event_mode = functions["fmi3EnterEventMode"]
        self.set_clock = functions["fmi3SetClock"]
        self.clock_vr = (ctypes.c_uint * 1)(instance.clock.value_reference)
        self.clock_on = (ctypes.c_bool * 1)(True)
        self.update_discrete_states = functions["fmi3UpdateDiscreteStates"]
        self.flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(),
                      ctypes.c_double())  # fmi3UpdateDiscreteStates' six outputs
        self.flag_refs = tuple(ctypes.byref(f) for f in self.flags)
        self.enter_step_mode = functions["fmi3EnterStepMode"]
        self.in_event_mode = True

    def tick(self, buffer, t: float) -> None:
        """Sample ``k`` at ``t``: (enter Event Mode,) set the inputs, activate the clock, get the outputs."""
        if not self.in_event_mode:
            status = self.enter_event_mode(self.c)
            if status > 1:
                self.instance.fail(status, "fmi3EnterEventMode", t)
            self.in_event_mode = True
        self.set_inputs(buffer, t)
        status = self.set_clock(self.c, self.clock_vr, 1, self.clock_on)
        if status > 1:
            self.instance.fail(status, "fmi3SetClock", t)
        self.get_outputs(t)

    def advance(self, t: float, h: float) -> None:
        """After the tick: update the discrete states, enter Step Mode and step to ``t + h``.

        Event iteration (``discreteStatesNeedUpdate``) is refused: the FMUs of this package settle
        in one ``fmi3UpdateDiscreteStates``.
        """
        inst = self.instance
        status = self.update_discrete_states(self.c, *self.flag_refs)
        if status > 1:
            inst.fail(status, "fmi3UpdateDiscreteStates", t)
        if self.flags[0].value or self.flags[1].value:
            inst.failed = True
            asked = "another event iteration (discreteStatesNeedUpdate)" if self.flags[0].value else "to terminate"
            raise CosimError(f"component {inst.name!r}: fmi3UpdateDiscreteStates asked for {asked} at t = {seconds(t)}, "
                             "which the clocked master does not implement", component=inst.name, time=t)
        status = self.enter_step_mode(self.c)
        if status > 1:
            inst.fail(status, "fmi3EnterStepMode", t)
        self.in_event_mode = False
        self.step(t, h)


class BoundScheduledInstance(BoundInstance):
    """A Scheduled Execution instance: one activation of its model partition per tick."""

    __slots__ = ("activate_model_partition", "clock_reference")

    def __init__(self, instance, buffer) -> None:
        super().__init__(instance, buffer)
        self.activate_model_partition = instance.fmu._functions["fmi3ActivateModelPartition"]
        self.clock_reference = instance.clock.value_reference

    def activate(self, buffer, t: float) -> None:
        """Set the inputs, ``fmi3ActivateModelPartition(tick, t)``, get the outputs of the same instant."""
        self.set_inputs(buffer, t)
        status = self.activate_model_partition(self.c, self.clock_reference, ctypes.c_double(t))
        if status > 1:
            self.instance.fail(status, "fmi3ActivateModelPartition", t)
        self.get_outputs(t)
