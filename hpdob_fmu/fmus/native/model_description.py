"""``modelDescription.xml`` of the native FMUs, FMI 2.0 and FMI 3.0, from the one declaration.

FMI 2.0: a skeleton with the names, value references, causalities, variabilities and the Integer
and Boolean starts goes through :func:`hpdob_fmu.fmus.pythonfmu.model_description`, the post-processing of
the PythonFMU flavour, which adds the units, bounds, Real starts, ``DefaultExperiment`` and
``ModelStructure``; so both flavours describe the variables with the same code.  Then the native
facts: ``needsExecutionTool="false"``, the token as GUID and ``<SourceFiles>``.

FMI 3.0: Float64, Int32 and Boolean variables with the same names, value references, units,
bounds, starts and documentation, the independent variable ``time`` after the declared ones,
``<ModelStructure>`` with ``Output`` and ``InitialUnknown`` (value references), Co-Simulation only
with ``hasEventMode="false"`` and, for the fixed-step FMUs,
``canHandleVariableCommunicationStepSize="false"`` and ``fixedInternalStepSize`` = Ts.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Sequence

from ... import __version__
from ..pythonfmu import model_description as python_flavour_model_description
from ...core import fmu_variables

GENERATION_TOOL = f"hpdob-fmu {__version__} (native)"

LOG_CATEGORIES = (
    ("logStatusWarning", "Log messages with status Warning."),
    ("logStatusDiscard", "Log messages with status Discard."),
    ("logStatusError", "Log messages with status Error (on by default)."),
    ("logStatusFatal", "Log messages with status Fatal."),
    ("logAll", "Log all messages."),
)
"""The categories of the C layer (``hpdob_log_categories`` in ``hpdob_instance.c``), same order."""

_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def _start_text(v: fmu_variables.Variable) -> str:
    if v.type == "Boolean":
        return "true" if v.start else "false"
    return str(int(v.start)) if v.type == "Integer" else repr(float(v.start))


def _bound_text(v: fmu_variables.Variable, bound: float) -> str:
    return repr(float(bound)) if v.type == "Real" else str(int(bound))


def _log_categories() -> ET.Element:
    node = ET.Element("LogCategories")
    for name, description in LOG_CATEGORIES:
        ET.SubElement(node, "Category", name=name, description=description)
    return node


def _serialise(root: ET.Element) -> bytes:
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode").encode() + b"\n"


def fmi2(declaration: fmu_variables.FmuDeclaration, token: str, sources: Sequence[str]) -> bytes:
    """FMI 2.0 ``modelDescription.xml`` (module docstring); ``sources`` are the C files to compile."""
    root = ET.Element("fmiModelDescription", fmiVersion="2.0", modelName=declaration.name, guid=token,
                      generationTool=GENERATION_TOOL, variableNamingConvention="structured",
                      numberOfEventIndicators="0")
    ET.SubElement(root, "CoSimulation", modelIdentifier=declaration.name, needsExecutionTool="false",
                  canHandleVariableCommunicationStepSize=str(not declaration.fixed_step).lower(),
                  canInterpolateInputs="false", canBeInstantiatedOnlyOncePerProcess="false",
                  canNotUseMemoryManagementFunctions="true", canGetAndSetFMUstate="true",
                  canSerializeFMUstate="true", providesDirectionalDerivative="false")
    root.append(_log_categories())
    variables = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(declaration.variables):
        scalar = ET.SubElement(variables, "ScalarVariable", name=v.name, valueReference=str(vr),
                               description=v.description, causality=v.causality, variability=v.variability)
        if v.causality == "output":
            scalar.set("initial", "calculated")
        typed = ET.SubElement(scalar, v.type)
        if v.causality != "output" and v.type != "Real":  # Real starts: the shared post-processing
            typed.set("start", _start_text(v))
    ET.SubElement(root, "ModelStructure")
    completed = ET.fromstring(python_flavour_model_description(ET.tostring(root), declaration, token))
    completed.set("guid", token)
    cosim = completed.find("CoSimulation")
    files = ET.SubElement(cosim, "SourceFiles")
    for name in sources:
        ET.SubElement(files, "File", name=name)
    return _serialise(completed)


def fmi3(declaration: fmu_variables.FmuDeclaration, token: str) -> bytes:
    """FMI 3.0 ``modelDescription.xml`` (module docstring)."""
    root = ET.Element("fmiModelDescription", fmiVersion="3.0", modelName=declaration.name,
                      instantiationToken=token, description=declaration.description, version=__version__,
                      author="hpdob-fmu", generationTool=GENERATION_TOOL, variableNamingConvention="structured")
    cosim = ET.SubElement(root, "CoSimulation", modelIdentifier=declaration.name, needsExecutionTool="false",
                          canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUState="true",
                          canSerializeFMUState="true", providesDirectionalDerivatives="false",
                          providesAdjointDerivatives="false", providesPerElementDependencies="false",
                          canHandleVariableCommunicationStepSize=str(not declaration.fixed_step).lower(),
                          hasEventMode="false", providesIntermediateUpdate="false",
                          canReturnEarlyAfterIntermediateUpdate="false", maxOutputDerivativeOrder="0")
    if declaration.fixed_step:
        cosim.set("fixedInternalStepSize", repr(declaration.step_size))
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted({v.unit for v in declaration.variables if v.unit} | {"s"}):
        ET.SubElement(ET.SubElement(units, "Unit", name=unit), "BaseUnit",
                      {base: str(exponent) for base, exponent in fmu_variables.UNITS[unit].items()})
    root.append(_log_categories())
    ET.SubElement(root, "DefaultExperiment", startTime="0", stopTime=repr(declaration.stop_time),
                  stepSize=repr(declaration.step_size))
    variables = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(declaration.variables):
        node = ET.SubElement(variables, _FMI3_TYPES[v.type], name=v.name, valueReference=str(vr),
                             description=v.description, causality=v.causality, variability=v.variability)
        if v.causality == "output":
            node.set("initial", "calculated")
        else:
            node.set("start", _start_text(v))
        if v.unit:
            node.set("unit", v.unit)
        for attribute, bound in (("min", v.low), ("max", v.high)):
            if bound is not None:
                node.set(attribute, _bound_text(v, bound))
    ET.SubElement(variables, "Float64", name="time", valueReference=str(time_vr(declaration)),
                  description="Simulation time", causality="independent", variability="continuous", unit="s")
    structure = ET.SubElement(root, "ModelStructure")
    vr_of = {v.name: vr for vr, v in enumerate(declaration.variables)}
    outputs = [v for v in declaration.variables if v.causality == "output"]
    for v in outputs:  # no output depends on an input within a communication point
        ET.SubElement(structure, "Output", valueReference=str(vr_of[v.name]), dependencies="")
    for v in outputs:
        knowns = " ".join(str(vr) for vr in sorted(vr_of[name] for name in v.initial_dependencies))
        ET.SubElement(structure, "InitialUnknown", valueReference=str(vr_of[v.name]), dependencies=knowns)
    return _serialise(root)


def time_vr(declaration: fmu_variables.FmuDeclaration) -> int:
    """Value reference of the FMI 3.0 independent variable ``time``: the one after the declared ones."""
    return len(declaration.variables)


def fmi3_build_description(declaration: fmu_variables.FmuDeclaration, sources: Sequence[str]) -> bytes:
    """``sources/buildDescription.xml`` of an FMI 3.0 FMU: one C99 source file set."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=declaration.name)
    file_set = ET.SubElement(configuration, "SourceFileSet", language="C99")
    for name in sources:
        ET.SubElement(file_set, "SourceFile", name=name)
    return _serialise(root)
