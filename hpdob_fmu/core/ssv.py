"""SSP parameter values files (``.ssv``): the user's start values, read, checked, written.

An ``.ssv`` is the SSP standard's ``ssv:ParameterSet``: a list of named, typed values
(``ssv:Real``/``ssv:Integer``/``ssv:Boolean``, a unit on reals) and the units' definitions.  The
commands that produce parameters (``identify``, ``tune``) write one; ``build --parameters`` and
``simulate --parameters`` read it.  A name says which FMU parameter it sets:

``NAME``
    parameter ``NAME`` of every FMU (or component) that has one, e.g. ``Jn`` sets the nominal
    inertia of the observers and of the controller;
``QUALIFIER.NAME``
    only that of the FMU whose model name is ``QUALIFIER`` (``HPDOb2.g_o``), or, in a system, of
    the component named ``QUALIFIER`` (``observer.g_o``); it overrides an unqualified ``NAME``.
    A system without that FMU skips it (one tuned file holds the gains of every observer).

Every value is checked against the declared bound of the parameter it sets
(:func:`~.fmu_variables.check_parameter`); a name that sets nothing, a type that is not the
parameter's, or a value out of bounds is refused with the file, the name, the value and the bound.
Standard library only, like the rest of :mod:`hpdob_fmu.core`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict, Mapping, NamedTuple, Optional, Tuple, Union

from . import fmu_variables
from .errors import ParameterError, SystemDefinitionError

SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
_TYPES = {"Real": float, "Integer": int, "Boolean": bool}

Value = Union[float, int, bool]


class ParameterValue(NamedTuple):
    """One entry of a parameter set: its value, the unit of a real (``""`` if none) and a description."""

    value: Value
    unit: str = ""
    description: str = ""


def _type_of(value: Value) -> str:
    return "Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int) else "Real"


def _text(value: Value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value) if isinstance(value, int) else repr(float(value))


def ssv_text(values: Mapping[str, ParameterValue], name: str = "parameters", description: str = "") -> str:
    """The ``.ssv`` document of ``values`` (name -> :class:`ParameterValue`), units defined once."""
    ET.register_namespace("ssv", SSV_NS)
    ET.register_namespace("ssc", SSC_NS)
    root = ET.Element(f"{{{SSV_NS}}}ParameterSet", version="1.0", name=name)
    if description:
        root.set("description", description)
    parameters = ET.SubElement(root, f"{{{SSV_NS}}}Parameters")
    units = []
    for key, entry in values.items():
        kind = _type_of(entry.value)
        if kind == "Real" and not math.isfinite(float(entry.value)):
            raise ParameterError(f"parameter {key} = {entry.value!r} must be finite to be written to an .ssv")
        element = ET.SubElement(parameters, f"{{{SSV_NS}}}Parameter", name=key)
        if entry.description:
            element.set("description", entry.description)
        typed = ET.SubElement(element, f"{{{SSV_NS}}}{kind}", value=_text(entry.value))
        if kind == "Real" and entry.unit:
            typed.set("unit", entry.unit)
            if entry.unit not in units:
                units.append(entry.unit)
    if units:
        unit_list = ET.SubElement(root, f"{{{SSV_NS}}}Units")
        for unit in units:
            u = ET.SubElement(unit_list, f"{{{SSC_NS}}}Unit", name=unit)
            ET.SubElement(u, f"{{{SSC_NS}}}BaseUnit", {k: str(v) for k, v in fmu_variables.UNITS[unit].items()})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_ssv(path: Union[str, Path], values: Mapping[str, ParameterValue], name: str = "parameters",
              description: str = "") -> Path:
    """Write :func:`ssv_text` to ``path``; return it."""
    path = Path(path)
    path.write_text(ssv_text(values, name, description), encoding="utf-8")
    return path


def _parse_value(kind: str, text: Optional[str], where: str) -> Value:
    if text is None:
        raise SystemDefinitionError(f"{where}: ssv:{kind} has no value attribute")
    try:
        if kind == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError
            return text in ("true", "1")
        return int(text) if kind == "Integer" else float(text)
    except ValueError:
        raise SystemDefinitionError(f"{where}: value {text!r} is not an ssv:{kind}") from None


def read_ssv(path: Union[str, Path]) -> Dict[str, ParameterValue]:
    """The entries of the ``.ssv`` at ``path``, in file order (names not yet resolved)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise SystemDefinitionError(f"{path}: not an XML file: {error}") from None
    if root.tag != f"{{{SSV_NS}}}ParameterSet":
        raise SystemDefinitionError(f"{path}: the root element is {root.tag!r}, expected ssv:ParameterSet")
    values: Dict[str, ParameterValue] = {}
    for element in root.iter(f"{{{SSV_NS}}}Parameter"):
        key = element.get("name")
        where = f"{path}: parameter {key!r}"
        if not key:
            raise SystemDefinitionError(f"{path}: an ssv:Parameter has no name")
        if key in values:
            raise SystemDefinitionError(f"{where} is given twice")
        typed = [child for child in element if child.tag.startswith(f"{{{SSV_NS}}}")
                 and child.tag.split("}")[1] in _TYPES]
        if len(typed) != 1:
            raise SystemDefinitionError(f"{where}: expected one ssv:Real, ssv:Integer or ssv:Boolean value")
        kind = typed[0].tag.split("}")[1]
        values[key] = ParameterValue(_parse_value(kind, typed[0].get("value"), where), typed[0].get("unit", ""),
                                     element.get("description", ""))
    return values


def bind(values: Mapping[str, ParameterValue], components: Mapping[str, str],
         source: str = "parameters") -> Dict[str, Dict[str, Value]]:
    """``{component: {parameter: value}}`` that ``values`` sets on ``components`` (name -> FMU model name).

    Qualified names (``component.NAME`` or ``Model.NAME``) override unqualified ones; a name
    qualified by one of the project's FMUs that ``components`` does not use is skipped.  Raises
    :class:`~.errors.SystemDefinitionError` for a name that sets no parameter of any component, a
    unit or type that is not the parameter's, or a value out of its bound (named with ``source``).
    """
    bound: Dict[str, Dict[str, Value]] = {c: {} for c in components}
    qualified: Dict[Tuple[str, str], str] = {}
    for key in sorted(values, key=lambda k: "." in k):  # unqualified first, then the overrides
        entry = values[key]
        qualifier, dot, name = key.rpartition(".")
        targets = [c for c, model in components.items() if not dot or qualifier in (c, model)]
        hits = 0
        for component in targets:
            try:
                variable = fmu_variables.variable(components[component], name)
            except KeyError:
                continue
            if variable.causality != "parameter":
                continue
            hits += 1
            if not dot and (component, name) in qualified:
                continue
            bound[component][name] = _checked(variable, entry, f"{source}: parameter {key!r}")
            if dot:
                qualified[(component, name)] = key
        if not hits and dot and qualifier in fmu_variables.FMUS and qualifier not in components.values():
            continue  # meant for an FMU this system does not use (a tuned file holds every observer's gains)
        if not hits:
            known = ", ".join(f"{c} ({m})" for c, m in components.items())
            raise SystemDefinitionError(f"{source}: parameter {key!r} sets no parameter of {known}")
    return bound


def _checked(variable: fmu_variables.Variable, entry: ParameterValue, where: str) -> Value:
    kind = _type_of(entry.value)
    value: Value = entry.value
    if kind != variable.type:
        if not (variable.type == "Real" and kind == "Integer"):
            raise SystemDefinitionError(f"{where} is an ssv:{kind} but {variable.name} is a {variable.type}")
        value = float(value)
    if entry.unit and entry.unit != variable.unit:
        raise SystemDefinitionError(f"{where} has the unit {entry.unit!r} but {variable.name} is in {variable.unit!r}")
    try:
        return fmu_variables.check_parameter(variable, value)
    except ParameterError as error:
        raise SystemDefinitionError(f"{where}: {error}") from None


def starts_for_fmus(values: Mapping[str, ParameterValue], names, source: str = "parameters") -> Dict[str, Dict[str, Value]]:
    """:func:`bind` for a build: every FMU of ``names`` is its own component."""
    return bind(values, {name: name for name in names}, source)
