"""Resolve a :class:`~.system.System` against its FMUs' model descriptions into an execution plan.

Every check that can be made before an FMU is loaded is made here, with an error that names the
component, the variable and what was expected: unknown component or variable, causality or type
mismatch, an input connected twice or not at all (an unconnected input must be given a value in
the component's parameter bindings), a parameter that is not settable, and a system step that
differs from the ``Ts`` of a fixed-step discrete FMU.

The plan lays all outputs of all components in one array (``outputs``: component by component,
in the order of the model description); each component reads its inputs from fixed indexes of it.

Each component runs under one FMI interface (:mod:`hpdob_fmu.core.interfaces`): the one the master
is given for it, else the one its ``ssd:Component/@implementation`` names, else Co-Simulation.  A
Model Exchange component whose FMU has no ``<ModelExchange>`` (a PythonFMU FMU) is refused here.  A
Model Exchange component that declares a sensor period (:data:`SAMPLE_PERIOD`) and is given no
value for it samples at the system step: its outputs at each communication point are then those of
the Co-Simulation FMU after the step that ends there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

from ..core.errors import ParameterError, SystemDefinitionError
from ..core.interfaces import DEFAULT_INTERFACE, INTERFACES
from ..core.parameters import parse_text
from .fmi_calls import ssp_type
from .system import Component, System, Value, model_description

STEP_TOLERANCE = 1e-9  # relative; fmpy's own steps carry ~1e-12 round-off
SAMPLE_PERIOD = "sensor_period"
"""The parameter of a Model Exchange FMU that sets the period of its sampled outputs; the plan binds it
to the system step when the system gives it no value."""


@dataclass(frozen=True)
class ComponentPlan:
    """One component, resolved: value references and where its inputs come from."""

    component: Component
    model: object  # fmpy ModelDescription
    output_names: Tuple[str, ...]
    output_vrs: Tuple[int, ...]
    output_offset: int  # index of its first output in the system's output array
    input_vrs: Tuple[int, ...]
    input_sources: Tuple[int, ...]  # indexes in the system's output array
    parameters: Tuple[Tuple[str, int, str, Value], ...]  # (name, vr, type, value)
    discrete: bool
    interface: str = DEFAULT_INTERFACE  # "cs" (Co-Simulation) or "me" (Model Exchange)


@dataclass(frozen=True)
class Plan:
    """A resolved system: components in Gauss-Seidel order and the output layout."""

    system: System
    components: Tuple[ComponentPlan, ...]
    output_names: Tuple[str, ...]  # "<component>.<variable>"

    @property
    def n_outputs(self) -> int:
        """Number of outputs of all components together."""
        return len(self.output_names)


def _variables(model) -> Dict[str, object]:
    return {v.name: v for v in model.modelVariables}


def _variable(component: Component, variables: Mapping[str, object], name: str, role: str):
    if name not in variables:
        raise SystemDefinitionError(
            f"component {component.name!r} ({component.fmu.name}) has no variable {name!r} ({role})"
        )
    return variables[name]


def _fixed_step(model, variables, component: Component) -> Optional[float]:
    """The sample time of a fixed-step discrete FMU (its ``Ts`` or its default step), else None."""
    cs = model.coSimulation
    if cs is None or cs.canHandleVariableCommunicationStepSize:
        return None
    if "Ts" in component.parameters:
        return float(component.parameters["Ts"])
    if "Ts" in variables and variables["Ts"].start is not None:
        return float(variables["Ts"].start)
    experiment = model.defaultExperiment
    return float(experiment.stepSize) if experiment is not None and experiment.stepSize else None


def _gauss_seidel_order(system: System, discrete: Mapping[str, bool]) -> List[str]:
    """Discrete components in dependency order (sources first), then the continuous ones.

    The continuous components' outputs at ``t_k`` are known before they step, so the loop is cut
    there: this gives the paper's observer -> controller -> plant.
    """
    names = [c.name for c in system.components if discrete[c.name]]
    edges = {n: set() for n in names}
    for connection in system.connections:
        src, dst = connection.source[0], connection.target[0]
        if src in edges and dst in edges and src != dst:
            edges[dst].add(src)
    order: List[str] = []
    while edges:
        ready = [n for n in names if n in edges and not edges[n]]
        if not ready:
            raise SystemDefinitionError(
                f"the discrete components {sorted(edges)} form a loop: give the Gauss-Seidel order explicitly"
            )
        for n in ready:
            order.append(n)
            del edges[n]
        for deps in edges.values():
            deps.difference_update(ready)
    return order + [c.name for c in system.components if not discrete[c.name]]


def make_plan(system: System, order: Optional[Sequence[str]] = None,
              start_values: Optional[Mapping[str, Value]] = None,
              interfaces: Optional[Mapping[str, str]] = None) -> Plan:
    """Check ``system`` against its FMUs and lay out the execution plan.

    Parameters
    ----------
    system : System
    order : sequence of str, optional
        Gauss-Seidel order of the component names; by default derived from the connections.
    start_values : mapping, optional
        ``{"<component>.<variable>": value}`` overriding the system's parameter values.
    interfaces : mapping, optional
        ``{component: "cs" | "me"}`` overriding the interface the system file names (module docstring).
    """
    components = {c.name: c for c in system.components}
    if len(components) != len(system.components):
        raise SystemDefinitionError(f"system {system.name!r}: two components have the same name")
    overrides = _overrides(system, start_values)
    models = {n: model_description(c.fmu) for n, c in components.items()}
    chosen = resolve_interfaces(system, models, interfaces)
    variables = {n: _variables(m) for n, m in models.items()}
    _read_texts(components, variables, overrides)
    configured = {n: Component(n, c.fmu, {**_sampling(variables[n], chosen[n], system.step_size), **c.parameters,
                                          **overrides[n]}, c.parameter_types, chosen[n])
                  for n, c in components.items()}  # the system's parameter values with the start values over them
    sources = _connection_sources(system, variables)
    discrete = {n: _is_discrete(configured[n], models[n], variables[n], system.step_size) for n in components}
    order = list(order) if order is not None else _gauss_seidel_order(system, discrete)
    if sorted(order) != sorted(components):
        raise SystemDefinitionError(f"order {order} must name every component once: {sorted(components)}")
    layout = _output_layout(order, models)
    names = [f"{name}.{v.name}" for name in order for v in layout[name][1]]
    index = {n: i for i, n in enumerate(names)}
    plans = []
    for name in order:
        offset, outs = layout[name]
        parameters = _parameters(configured[name], variables[name], overrides[name])
        input_vrs, input_sources = _inputs(name, models[name], configured[name].parameters, sources, index)
        plans.append(ComponentPlan(
            component=configured[name],
            model=models[name],
            output_names=tuple(v.name for v in outs),
            output_vrs=tuple(v.valueReference for v in outs),
            output_offset=offset,
            input_vrs=input_vrs,
            input_sources=input_sources,
            parameters=parameters,
            discrete=discrete[name],
            interface=chosen[name],
        ))
    return Plan(system=system, components=tuple(plans), output_names=tuple(names))


def resolve_interfaces(system: System, models: Mapping[str, object],
                       interfaces: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """``{component: "cs" | "me"}``: ``interfaces`` over the system file's ``implementation`` over
    Co-Simulation, each checked against the FMU's model description."""
    given = dict(interfaces or {})
    for name, interface in given.items():
        system.component(name)  # an unknown name is refused with the known ones
        if interface not in INTERFACES:
            raise SystemDefinitionError(f"interface of component {name!r} = {interface!r} must be one of "
                                        f"{', '.join(INTERFACES)}")
    chosen = {}
    for component in system.components:
        interface = given.get(component.name) or component.interface or DEFAULT_INTERFACE
        model = models[component.name]
        if interface == "me" and model.modelExchange is None:
            raise SystemDefinitionError(
                f"component {component.name!r} ({component.fmu.name}) has no Model Exchange interface (its model "
                "description has no <ModelExchange>; PythonFMU FMUs are Co-Simulation only): run it as Co-Simulation "
                "or use the native flavour (hpdob-fmu build --native)")
        if interface == "cs" and model.coSimulation is None:
            raise SystemDefinitionError(
                f"component {component.name!r} ({component.fmu.name}) has no Co-Simulation interface: run it as "
                "Model Exchange")
        chosen[component.name] = interface
    return chosen


def _sampling(variables: Mapping[str, object], interface: str, step_size: float) -> Dict[str, Value]:
    """``{SAMPLE_PERIOD: step_size}`` for a Model Exchange component that declares that parameter
    (given values override it), else nothing."""
    declared = variables.get(SAMPLE_PERIOD)
    if interface == "me" and declared is not None and declared.causality == "parameter":
        return {SAMPLE_PERIOD: step_size}
    return {}


def _overrides(system: System, start_values: Optional[Mapping[str, Value]]) -> Dict[str, Dict[str, Value]]:
    """``{component: {variable: value}}`` of the ``"<component>.<variable>"`` start values."""
    overrides: Dict[str, Dict[str, Value]] = {c.name: {} for c in system.components}
    for key, value in (start_values or {}).items():
        comp, _, var = key.partition(".")
        if not var:
            raise SystemDefinitionError(f"start value {key!r}: expected '<component>.<variable>'")
        overrides[system.component(comp).name][var] = value
    return overrides


def _read_texts(components: Mapping[str, Component], variables: Mapping[str, Mapping[str, object]],
                overrides: Dict[str, Dict[str, Value]]) -> None:
    """Start values given as text (the command line's) read in place by their variable's declared type
    (one spelling of Booleans: :func:`~hpdob_fmu.core.parameters.parse_text`)."""
    for name, values in overrides.items():
        for var, value in values.items():
            if isinstance(value, str):
                declared = _variable(components[name], variables[name], var, "start value")
                if ssp_type(declared.type) in ("Real", "Integer", "Boolean"):
                    try:
                        values[var] = parse_text(f"{name}.{var}", value, ssp_type(declared.type))
                    except ParameterError as error:
                        raise SystemDefinitionError(f"start value {error}") from None


def _connection_sources(system: System, variables: Mapping[str, Mapping[str, object]]
                        ) -> Dict[Tuple[str, str], Tuple[str, str]]:
    """``{(component, input): (component, output)}`` of the connections, each checked: an output
    to an input, both Real, no input connected twice."""
    sources: Dict[Tuple[str, str], Tuple[str, str]] = {}
    for connection in system.connections:
        (src, src_var), (dst, dst_var) = connection.source, connection.target
        out = _variable(system.component(src), variables[src], src_var, "connection source")
        inp = _variable(system.component(dst), variables[dst], dst_var, "connection target")
        if out.causality != "output":
            raise SystemDefinitionError(
                f"connection {src}.{src_var} -> {dst}.{dst_var}: {src}.{src_var} has causality "
                f"{out.causality!r}, expected 'output'"
            )
        if inp.causality != "input":
            raise SystemDefinitionError(
                f"connection {src}.{src_var} -> {dst}.{dst_var}: {dst}.{dst_var} has causality "
                f"{inp.causality!r}, expected 'input'"
            )
        if out.type != inp.type or ssp_type(out.type) != "Real":
            raise SystemDefinitionError(
                f"connection {src}.{src_var} -> {dst}.{dst_var}: types {out.type} -> {inp.type}; "
                "only Real -> Real connections are supported"
            )
        if (dst, dst_var) in sources:
            raise SystemDefinitionError(f"input {dst}.{dst_var} is connected twice")
        sources[(dst, dst_var)] = (src, src_var)
    return sources


def _is_discrete(component: Component, model, variables: Mapping[str, object], step_size: float) -> bool:
    """Whether ``component`` is a fixed-step discrete FMU; if so, its ``Ts`` must be the system step.

    A Model Exchange FMU without ``<CoSimulation>`` is discrete when it has no continuous states."""
    if model.coSimulation is None and model.modelExchange is not None:
        return not model.numberOfContinuousStates
    ts = _fixed_step(model, variables, component)
    if ts is not None and not math.isclose(ts, step_size, rel_tol=STEP_TOLERANCE, abs_tol=0):
        raise SystemDefinitionError(
            f"component {component.name!r} ({component.fmu.name}) is a fixed-step discrete FMU with Ts = "
            f"{ts!r} s, but the system step is {step_size!r} s: use a step of "
            f"{ts!r} s or set {component.name}.Ts = {step_size!r}"
        )
    return ts is not None


def _output_layout(order: Sequence[str], models: Mapping[str, object]) -> Dict[str, Tuple[int, list]]:
    """``{component: (offset, outputs)}``: the outputs of all components in one array, in ``order``."""
    layout, offset = {}, 0
    for name in order:
        outs = [v for v in models[name].modelVariables if v.causality == "output"]
        for v in outs:
            if ssp_type(v.type) != "Real":
                raise SystemDefinitionError(f"output {name}.{v.name} has type {v.type}; only Real outputs are supported")
        layout[name] = (offset, outs)
        offset += len(outs)
    return layout


def _parameters(component: Component, variables: Mapping[str, object],
                overridden: Mapping[str, Value]) -> Tuple[Tuple[str, int, str, Value], ...]:
    """``(name, vr, type, value)`` of every value given to ``component``, each checked settable; a
    binding's SSP type is checked against the FMU's unless a start value (``overridden``) replaced it."""
    name, params = component.name, []
    for var_name, value in component.parameters.items():
        var = _variable(component, variables, var_name, "parameter binding")
        if var.causality not in ("parameter", "input") or var.variability == "constant":
            raise SystemDefinitionError(
                f"{name}.{var_name} has causality {var.causality!r} and variability {var.variability!r}: "
                "only parameters and inputs can be given values"
            )
        declared = component.parameter_types.get(var_name)
        if declared is not None and var_name not in overridden and declared != ssp_type(var.type):
            raise SystemDefinitionError(
                f"parameter binding {name}.{var_name} has type {declared}, but the FMU's variable is {var.type}"
            )
        params.append((var_name, var.valueReference, var.type, value))
    return tuple(params)


def _inputs(name: str, model, values: Mapping[str, Value], sources: Mapping[Tuple[str, str], Tuple[str, str]],
            index: Mapping[str, int]) -> Tuple[Tuple[int, ...], Tuple[int, ...]]:
    """``(input_vrs, input_sources)`` of component ``name``: its connected inputs and the index of
    each one's source in the output array; an unconnected input must have a value in ``values``."""
    input_vrs, input_sources = [], []
    for var in model.modelVariables:
        if var.causality != "input" or var.type == "Clock":  # input clocks are the master's (clocks.py)
            continue
        if (name, var.name) in sources:
            input_vrs.append(var.valueReference)
            input_sources.append(index["%s.%s" % sources[(name, var.name)]])
        elif var.name not in values:
            raise SystemDefinitionError(
                f"input {name}.{var.name} is not connected: connect it, or give it a value in the "
                f"component's parameter bindings (or --start-values {name}.{var.name} VALUE)"
            )
    return tuple(input_vrs), tuple(input_sources)
