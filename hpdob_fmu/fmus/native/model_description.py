"""``modelDescription.xml`` of the native FMUs, FMI 2.0 and FMI 3.0, from the one declaration.

FMI 2.0: a skeleton with the names, value references, causalities, variabilities and the Integer
and Boolean starts goes through :func:`hpdob_fmu.fmus.pythonfmu.model_description`, the post-processing of
the PythonFMU flavour, which adds the units, bounds, Real starts, ``DefaultExperiment`` and
``ModelStructure``; so both flavours describe the variables with the same code.  Then the native
facts: ``needsExecutionTool="false"``, the token as GUID, ``<SourceFiles>``, and Model Exchange:
``<ModelExchange>`` before ``<CoSimulation>``, and the variables only the native FMUs have
(:attr:`~hpdob_fmu.core.fmu_variables.FmuDeclaration.model_exchange`, after the declared ones): the
plant's ``sensor_period`` and its state derivatives, each with ``derivative`` = its state's index, in
``<Derivatives>`` and ``<InitialUnknowns>``.

FMI 3.0: Float64, Int32 and Boolean variables with the same names, value references, units,
bounds, starts and documentation (the Model Exchange ones included), the independent variable
``time`` after them, ``<ModelStructure>`` with ``Output``, ``ContinuousStateDerivative`` and
``InitialUnknown`` (value references); ``<ModelExchange>`` and ``<CoSimulation>`` with
``hasEventMode="false"`` and, for the fixed-step FMUs,
``canHandleVariableCommunicationStepSize="false"`` and ``fixedInternalStepSize`` = Ts.

FMI 3.0 clocked (``clocked=True``, the observers and the controller of ``build --clocked``):
``hasEventMode="true"``, ``canHandleVariableCommunicationStepSize="true"`` (a doStep only
advances time, by any step up to the next tick), one input Clock ``tick`` (value reference after ``time``) with
``intervalVariability="constant"`` and ``intervalDecimal`` = the default Ts (which ``Ts`` declares as
its ``min`` and ``max``: the only value the FMU accepts); every input and output
has ``clocks`` = tick (inputs become ``variability="discrete"``); in ``<ModelStructure>`` each
output depends on the clock and on the inputs it reads within the tick (:data:`CLOCKED_FEEDTHROUGH`),
and the clocked outputs are no ``InitialUnknown`` (the standard lists clocked variables there only if
the FMU wishes, and ``fmpy validate`` expects none).  The same FMUs declare ``<ScheduledExecution>``
(the clock has ``priority="0"``): a scheduler activates the partition with
``fmi3ActivateModelPartition(tick, t_k)``; they have no Model Exchange interface.  The protocol is in
``fmu_src/native/fmi/README.md``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Sequence

from ... import __version__
from ..pythonfmu import model_description as python_flavour_model_description
from ...core import fmu_variables
from ...core.errors import UsageError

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

CLOCK_NAME = "tick"
CLOCKED_FMUS = ("ConventionalDOb", "HPDOb1", "HPDOb2", "PDController")
"""The FMUs that have a clocked variant; the ServoPlant stays an unclocked Co-Simulation FMU."""

CLOCKED_FEEDTHROUGH = {
    "tau_hat": ("q", "qd", "u"), "tau_hat_p": ("q", "qd", "u"), "delta_hat": ("q", "qd", "u"),  # observers
    "u": ("q", "qd", "tau_hat"), "q_ref": (), "qd_ref": (),  # controller
}
"""Output -> the inputs it depends on within one tick (besides the clock itself), by output name.
An observer's ``u`` is the plant's ``u_applied`` = u(k-1), so plant -> observer -> controller -> plant
has no algebraic loop at one tick."""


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


def _model_exchange_attributes(declaration: fmu_variables.FmuDeclaration) -> dict:
    return {"modelIdentifier": declaration.name, "needsExecutionTool": "false",
            "completedIntegratorStepNotNeeded": "true", "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"}


def states(declaration: fmu_variables.FmuDeclaration) -> tuple:
    """The continuous states of the FMU's Model Exchange interface, in the order of its state vector
    (the variables a derivative of :attr:`~.FmuDeclaration.model_exchange` names); () for a sampled FMU."""
    return tuple(v.derivative for v in declaration.model_exchange if v.derivative)


def fmi2(declaration: fmu_variables.FmuDeclaration, token: str, sources: Sequence[str]) -> bytes:
    """FMI 2.0 ``modelDescription.xml`` (module docstring); ``sources`` are the C files to compile."""
    native = declaration._replace(variables=fmu_variables.native_variables(declaration), model_exchange=())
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
    for vr, v in enumerate(native.variables):
        scalar = ET.SubElement(variables, "ScalarVariable", name=v.name, valueReference=str(vr),
                               description=v.description, causality=v.causality, variability=v.variability)
        if v.causality in ("output", "local"):
            scalar.set("initial", "calculated")
        typed = ET.SubElement(scalar, v.type)
        if v.causality != "output" and v.type != "Real":  # Real starts: the shared post-processing
            typed.set("start", _start_text(v))
    ET.SubElement(root, "ModelStructure")
    completed = ET.fromstring(python_flavour_model_description(ET.tostring(root), native, token))
    completed.set("guid", token)
    cosim = completed.find("CoSimulation")
    model_exchange = ET.Element("ModelExchange", _model_exchange_attributes(declaration))
    completed.insert(list(completed).index(cosim), model_exchange)  # ModelExchange comes first (FMI 2.0 schema)
    _fmi2_derivatives(completed, native)
    for interface in (model_exchange, cosim):
        files = ET.SubElement(interface, "SourceFiles")
        for name in sources:
            ET.SubElement(files, "File", name=name)
    return _serialise(completed)


def _fmi2_derivatives(root: ET.Element, native: fmu_variables.FmuDeclaration) -> None:
    """The state derivatives of an FMI 2.0 description: ``derivative`` (the state's 1-based index),
    no start, and their ``<Derivatives>`` and ``<InitialUnknowns>`` entries."""
    index = {v.name: i + 1 for i, v in enumerate(native.variables)}
    scalars = root.find("ModelVariables").findall("ScalarVariable")
    derivatives = [v for v in native.variables if v.derivative]
    if not derivatives:
        return
    for scalar, v in zip(scalars, native.variables):
        if v.derivative:
            scalar[0].attrib.pop("start", None)
            scalar[0].set("derivative", str(index[v.derivative]))
    structure = root.find("ModelStructure")
    node = ET.Element("Derivatives")
    structure.insert(1, node)  # Outputs, Derivatives, InitialUnknowns
    initial = structure.find("InitialUnknowns")
    for v in derivatives:
        ET.SubElement(node, "Unknown", index=str(index[v.name]),
                      dependencies=" ".join(str(index[n]) for n in _derivative_dependencies(native, v)))
        ET.SubElement(initial, "Unknown", index=str(index[v.name]))  # on every known: no dependencies listed
    initial[:] = sorted(initial, key=lambda unknown: int(unknown.get("index")))


def _derivative_dependencies(declaration: fmu_variables.FmuDeclaration, v: fmu_variables.Variable) -> list:
    """What a state derivative depends on in continuous time: der(q) on the velocity state, der(qd) on
    both states and every input."""
    names = [d.derivative for d in declaration.variables if d.derivative]
    if v.derivative == names[0]:
        return names[1:2]
    return names + [x.name for x in declaration.variables if x.causality == "input"]


def fmi3(declaration: fmu_variables.FmuDeclaration, token: str, clocked: bool = False) -> bytes:
    """FMI 3.0 ``modelDescription.xml`` (module docstring); ``clocked``: the Event-Mode variant."""
    if clocked and declaration.name not in CLOCKED_FMUS:
        raise UsageError(f"{declaration.name} has no clocked variant; clocked FMUs: {', '.join(CLOCKED_FMUS)}")
    root = ET.Element("fmiModelDescription", fmiVersion="3.0", modelName=declaration.name,
                      instantiationToken=token, description=declaration.description, version=__version__,
                      author="hpdob-fmu", generationTool=GENERATION_TOOL, variableNamingConvention="structured")
    cosim = ET.SubElement(root, "CoSimulation", modelIdentifier=declaration.name, needsExecutionTool="false",
                          canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUState="true",
                          canSerializeFMUState="true", providesDirectionalDerivatives="false",
                          providesAdjointDerivatives="false", providesPerElementDependencies="false",
                          canHandleVariableCommunicationStepSize=str(clocked or not declaration.fixed_step).lower(),
                          hasEventMode=str(clocked).lower(), providesIntermediateUpdate="false",
                          canReturnEarlyAfterIntermediateUpdate="false", maxOutputDerivativeOrder="0")
    if declaration.fixed_step and not clocked:  # clocked: a doStep only advances time, up to the next tick
        cosim.set("fixedInternalStepSize", repr(declaration.step_size))
    if not clocked:  # the same binary integrated by the importer (ModelExchange comes first in the schema)
        root.insert(list(root).index(cosim), ET.Element(
            "ModelExchange", modelIdentifier=declaration.name, needsExecutionTool="false",
            canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUState="true", canSerializeFMUState="true",
            providesDirectionalDerivatives="false", providesAdjointDerivatives="false",
            providesPerElementDependencies="false", needsCompletedIntegratorStep="false",
            providesEvaluateDiscreteStates="false"))
    if clocked:  # the same binary also runs under a scheduler: fmi3ActivateModelPartition(tick, t_k)
        ET.SubElement(root, "ScheduledExecution", modelIdentifier=declaration.name, needsExecutionTool="false",
                      canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUState="true",
                      canSerializeFMUState="true", providesDirectionalDerivatives="false",
                      providesAdjointDerivatives="false", providesPerElementDependencies="false")
    units = ET.SubElement(root, "UnitDefinitions")
    native = fmu_variables.native_variables(declaration)
    for unit in sorted({v.unit for v in native if v.unit} | {"s"}):
        ET.SubElement(ET.SubElement(units, "Unit", name=unit), "BaseUnit",
                      {base: str(exponent) for base, exponent in fmu_variables.UNITS[unit].items()})
    root.append(_log_categories())
    ET.SubElement(root, "DefaultExperiment", startTime="0", stopTime=repr(declaration.stop_time),
                  stepSize=repr(declaration.step_size))
    variables = ET.SubElement(root, "ModelVariables")
    tick = str(clock_vr(declaration))
    vr_of = {v.name: vr for vr, v in enumerate(native)}
    for vr, v in enumerate(native):
        node = ET.SubElement(variables, _FMI3_TYPES[v.type], name=v.name, valueReference=str(vr),
                             description=v.description, causality=v.causality, variability=v.variability)
        if clocked and v.causality in ("input", "output"):
            node.set("variability", "discrete")  # clocked variables are discrete (or tunable)
            node.set("clocks", tick)
        if clocked and v.name == "Ts":
            node.set("description", "Sampling period; must equal the constant interval of the input clock tick")
        if v.causality in ("output", "local"):
            node.set("initial", "calculated")
        else:
            node.set("start", _start_text(v))
        if v.derivative:
            node.set("derivative", str(vr_of[v.derivative]))
        if v.unit:
            node.set("unit", v.unit)
        bounds = fmu_variables.declared_bounds(v)  # inclusive, as FMI's
        if clocked and v.name == "Ts":  # the only value accepted: the constant interval of the clock
            bounds = (v.start, v.start)
        for attribute, bound in zip(("min", "max"), bounds):
            if bound is not None:
                node.set(attribute, _bound_text(v, bound))
    ET.SubElement(variables, "Float64", name="time", valueReference=str(time_vr(declaration)),
                  description="Simulation time", causality="independent", variability="continuous", unit="s")
    if clocked:
        ET.SubElement(variables, "Clock", name=CLOCK_NAME, valueReference=tick, causality="input",
                      variability="discrete", intervalVariability="constant", priority="0",
                      intervalDecimal=repr(next(v.start for v in declaration.variables if v.name == "Ts")),
                      description="Sampling clock: one activation per sample t_k = t_start + k Ts (Ts must stay at "
                      "this interval)")
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in declaration.variables if v.causality == "output"]
    derivatives = [v for v in native if v.derivative]
    for v in outputs:  # unclocked: no output depends on an input within a communication point
        knowns = [tick] + [str(vr_of[name]) for name in CLOCKED_FEEDTHROUGH[v.name]] if clocked else []
        ET.SubElement(structure, "Output", valueReference=str(vr_of[v.name]), dependencies=" ".join(knowns))
    for v in derivatives:
        ET.SubElement(structure, "ContinuousStateDerivative", valueReference=str(vr_of[v.name]), dependencies=" ".join(
            str(vr_of[name]) for name in _derivative_dependencies(declaration._replace(variables=native), v)))
    initial_unknowns = []
    for v in outputs if not clocked else ():
        knowns = " ".join(str(vr) for vr in sorted(vr_of[name] for name in v.initial_dependencies))
        initial_unknowns.append(ET.Element("InitialUnknown", valueReference=str(vr_of[v.name]), dependencies=knowns))
    initial_unknowns += [ET.Element("InitialUnknown", valueReference=str(vr_of[v.name])) for v in derivatives]
    structure.extend(sorted(initial_unknowns, key=lambda unknown: int(unknown.get("valueReference"))))
    return _serialise(root)


def time_vr(declaration: fmu_variables.FmuDeclaration) -> int:
    """Value reference of the FMI 3.0 independent variable ``time``: the one after the declared ones."""
    return len(fmu_variables.native_variables(declaration))


def clock_vr(declaration: fmu_variables.FmuDeclaration) -> int:
    """Value reference of the input Clock ``tick`` of a clocked FMU: the one after ``time``."""
    return time_vr(declaration) + 1


def fmi3_build_description(declaration: fmu_variables.FmuDeclaration, sources: Sequence[str]) -> bytes:
    """``sources/buildDescription.xml`` of an FMI 3.0 FMU: one C99 source file set (the entry file,
    which includes the others from ``sources/``, the include directory), and the C math library."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=declaration.name)
    file_set = ET.SubElement(configuration, "SourceFileSet", language="C99")
    for name in sources:
        ET.SubElement(file_set, "SourceFile", name=name)
    ET.SubElement(file_set, "IncludeDirectory", name=".")
    ET.SubElement(configuration, "Library", name="m", external="true",
                  description="the C math library (sin, cos, exp, log, tanh, sqrt, rint): -lm where it is a library "
                  "of its own (Linux); part of the C runtime on Windows and macOS")
    return _serialise(root)
