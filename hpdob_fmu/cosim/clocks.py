"""FMI 3.0 clocks in a system: which components are clocked, and in which order one tick runs.

The ``clocked`` schedule of the master (:mod:`.master`, docs/clocks.md) drives FMI 3.0
Co-Simulation FMUs that declare ``hasEventMode="true"`` and one periodic input clock (a
``<Clock causality="input">``); the ``scheduled`` schedule drives the same FMUs through their
``<ScheduledExecution>`` interface, one ``fmi3ActivateModelPartition`` per tick, in the same
order.  At every communication point ``t_k`` the master activates each clock (in Event Mode) and
reads the clocked outputs at the same instant, so a clocked component's outputs feed the inputs
of another clocked component *within* the tick.  This module derives
the order of that tick from the model descriptions, not from names:

- an edge ``a.y -> b.u`` for every connection between two clocked components;
- an edge ``b.u -> b.z`` for every input ``u`` that the output ``z`` depends on, as the
  ``<ModelStructure><Output dependencies="...">`` of ``b`` declares (no ``dependencies``
  attribute: the output depends on every input, as the standard says).

A cycle in that graph is an algebraic loop at one tick: no order can give every output its
inputs of the same tick, and the system is refused with the loop named.  The components are
then ordered so that every connection between clocked components runs forwards (ties by
name, so the order does not depend on the order in which the SSP file lists the components);
a cycle of connections between clocked components that is not an algebraic loop (an output on
it depends on no input of the tick, or a component feeds itself) is refused too, with its own
message: this master evaluates each clocked component once per tick.  The components without
a clock (the plant) step after the tick, in the plan's order.

fmpy's model-description reader keeps a clock's ``intervalVariability`` but not its
``intervalDecimal``; that attribute is read here from ``modelDescription.xml``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Set, Tuple

from ..core.errors import SystemDefinitionError
from .fmi_calls import fmi_major
from .plan import STEP_TOLERANCE, Plan


@dataclass(frozen=True)
class InputClock:
    """The input clock of one clocked component."""

    component: str
    name: str
    value_reference: int
    interval: float  # its intervalDecimal (constant)


@dataclass(frozen=True)
class TickPlan:
    """The clocked components in tick order, their clocks, and the whole execution order."""

    clocks: Mapping[str, InputClock]
    order: Tuple[str, ...]  # clocked components in tick order, then the others in plan order


@lru_cache(maxsize=32)
def _clock_elements(fmu: Path, mtime: float) -> Dict[int, Dict[str, str]]:
    with zipfile.ZipFile(fmu) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    variables = root.find("ModelVariables")
    return {int(e.get("valueReference")): dict(e.attrib) for e in (variables if variables is not None else ())
            if e.tag == "Clock"}


def _interval(fmu: Path, vr: int) -> Optional[float]:
    fmu = Path(fmu)
    attributes = _clock_elements(fmu, fmu.stat().st_mtime).get(vr, {})
    text = attributes.get("intervalDecimal")
    return None if text is None else float(text)


def input_clocks(model) -> List[object]:
    """The ``<Clock causality="input">`` variables of an fmpy ``ModelDescription`` (none for FMI 2.0)."""
    if fmi_major(model) < 3:
        return []
    return [v for v in model.modelVariables if v.type == "Clock" and v.causality == "input"]


def feedthrough(model) -> Dict[str, Tuple[str, ...]]:
    """``{output: inputs it depends on}`` from the model description's ``<Output dependencies>``.

    Only inputs that are values count (a clock is the trigger of the tick, not a value); an
    output declared without ``dependencies`` depends on every input.
    """
    inputs = [v.name for v in model.modelVariables if v.causality == "input" and v.type != "Clock"]
    declared = {u.variable.name: u.dependencies for u in model.outputs}
    out: Dict[str, Tuple[str, ...]] = {}
    for v in model.modelVariables:
        if v.causality != "output":
            continue
        deps = declared.get(v.name)
        out[v.name] = tuple(inputs) if deps is None else tuple(
            d.name for d in deps if d.causality == "input" and d.type != "Clock")
    return out


def _clock_of(plan: Plan, cp, scheduled: bool) -> Optional[InputClock]:
    name, model = cp.component.name, cp.model
    clocks = input_clocks(model)
    if not clocks:
        return None
    if len(clocks) > 1:
        raise SystemDefinitionError(
            f"component {name!r} ({cp.component.fmu.name}) has {len(clocks)} input clocks "
            f"({', '.join(c.name for c in clocks)}); the clocked master drives one periodic input clock per FMU")
    clock = clocks[0]
    if scheduled and model.scheduledExecution is None:
        raise SystemDefinitionError(
            f"component {name!r} ({cp.component.fmu.name}) has the input clock {clock.name!r} but no "
            "<ScheduledExecution>: it cannot be activated by fmi3ActivateModelPartition; use --schedule clocked")
    if not scheduled and (model.coSimulation is None or not model.coSimulation.hasEventMode):
        raise SystemDefinitionError(
            f"component {name!r} ({cp.component.fmu.name}) has the input clock {clock.name!r} but no "
            "hasEventMode=\"true\": it cannot be ticked in Event Mode")
    interval = _interval(cp.component.fmu, clock.valueReference)
    if clock.intervalVariability != "constant" or interval is None:
        raise SystemDefinitionError(
            f"component {name!r} ({cp.component.fmu.name}): its clock {clock.name!r} has intervalVariability = "
            f"{clock.intervalVariability!r} and intervalDecimal = {interval!r}; the clocked master drives periodic "
            "clocks of a constant interval only (intervalVariability=\"constant\" with an intervalDecimal)")
    step = plan.system.step_size
    if not math.isclose(interval, step, rel_tol=STEP_TOLERANCE, abs_tol=0):
        raise SystemDefinitionError(
            f"component {name!r} ({cp.component.fmu.name}): its clock {clock.name!r} has the interval "
            f"{interval!r} s, but the system step is {step!r} s: the clocked master ticks every clock at every "
            f"communication point, so use a step of {interval!r} s")
    return InputClock(name, clock.name, clock.valueReference, interval)


def _find_cycle(edges: Mapping[str, Sequence[str]]) -> Optional[List[str]]:
    """One cycle of a directed graph as ``[n0, n1, ..., n0]``, or None (depth first, in sorted order)."""
    state: Dict[str, int] = {}  # 1 on the path, 2 done
    path: List[str] = []

    def visit(node: str) -> Optional[List[str]]:
        state[node] = 1
        path.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def tick_plan(plan: Plan, scheduled: bool = False) -> TickPlan:
    """Check ``plan``'s system for the clocked (or, ``scheduled``, the Scheduled Execution) schedule
    and order its tick (module docstring).

    Raises
    ------
    SystemDefinitionError
        A fixed-step discrete component has no input clock (it would add a sample of delay), a
        clock is not periodic with a constant interval or does not tick at the system step, the
        clocked components form an algebraic loop at one tick (named), or they feed each other in
        a way one pass per tick cannot order.
    """
    clocks: Dict[str, InputClock] = {}
    for cp in plan.components:
        clock = _clock_of(plan, cp, scheduled)
        if clock is not None:
            clocks[cp.component.name] = clock
        elif cp.discrete:
            raise SystemDefinitionError(
                f"component {cp.component.name!r} ({cp.component.fmu.name}) is a fixed-step discrete FMU without "
                "an input clock: the clocked schedule needs the clocked FMUs (hpdob-fmu build --native "
                "--fmi-version 3 --clocked), or use --schedule gauss-seidel")
    if not clocks:
        raise SystemDefinitionError(
            f"system {plan.system.name!r} has no clocked FMU (an FMI 3.0 FMU with an input clock): the clocked "
            "schedule needs the clocked FMUs (hpdob-fmu build --native --fmi-version 3 --clocked)")
    models = {cp.component.name: cp.model for cp in plan.components}
    edges: Dict[str, Set[str]] = {}
    after: Dict[str, Set[str]] = {name: set() for name in clocks}  # component -> clocked components it needs
    for connection in plan.system.connections:
        (src, out), (dst, inp) = connection.source, connection.target
        if src in clocks and dst in clocks:
            edges.setdefault(f"{src}.{out}", set()).add(f"{dst}.{inp}")
            after[dst].add(src)  # a component wired to itself is never ready: refused below
    for name in clocks:
        for out, inputs in feedthrough(models[name]).items():
            for inp in inputs:
                edges.setdefault(f"{name}.{inp}", set()).add(f"{name}.{out}")
    loop = _find_cycle(edges)
    if loop:
        raise SystemDefinitionError(
            f"the clocked components form an algebraic loop at one tick: {' -> '.join(loop)} (connections, and "
            "outputs that depend on inputs by the model descriptions' dependencies): no order of the tick gives "
            "every output the inputs of the same tick; break the loop with a component that is not clocked, "
            "or with an FMU whose output does not depend on that input")
    order: List[str] = []
    waiting = dict(after)
    while waiting:
        ready = sorted(n for n, needs in waiting.items() if not needs - set(order))
        if not ready:
            raise SystemDefinitionError(
                f"the clocked components {sorted(waiting)} feed each other (or themselves) in a cycle that is "
                "not an algebraic loop (an output on it depends on no input of the tick), but one that a tick could "
                "only run by reading a component's outputs before setting all its inputs; the clocked master "
                "evaluates each clocked FMU once per tick (inputs, clock, outputs) and cannot order them")
        for n in ready:
            order.append(n)
            del waiting[n]
    rest = [cp.component.name for cp in plan.components if cp.component.name not in clocks]
    return TickPlan(clocks=clocks, order=tuple(order + rest))
