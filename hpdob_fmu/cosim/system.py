"""Co-simulation systems: read an SSP ``SystemStructure.ssd`` and check it against the FMUs.

The structure (components, connectors, connections, inline parameter sets) is parsed with FMPy's
SSD reader (``fmpy.ssp.ssd``, validated against the SSP 1.0 schema it ships).  ``fmpy.ssp.ssd``
opens only zipped ``.ssp`` packages and ignores ``DefaultExperiment`` and the step size, so this
module feeds it an ``.ssd`` file or the ``SystemStructure.ssd`` inside an ``.ssp`` itself, and
reads those few attributes here.  SSP 1.0 has no element for the step size; it is taken from
libcosim's OSP annotation ``osp:FixedStepAlgorithm/@baseStepSize`` in the default experiment, so
that libcosim runs the same file.

Component ``source`` paths are relative to the folder of the ``.ssd`` file (or, for an ``.ssp``,
to its root inside the archive).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from functools import lru_cache
from multiprocessing.util import Finalize
from pathlib import Path
from typing import Dict, Mapping, Optional, Tuple, Union

from fmpy import read_model_description
from fmpy.ssp import ssd as fmpy_ssd
from lxml import etree

from ..core.errors import ParameterError, SystemDefinitionError
from ..core.interfaces import SSP_IMPLEMENTATIONS
from ..core.parameters import parse_text

Value = Union[float, int, bool, str]

NAMESPACES: Dict[str, str] = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
"""Prefix -> namespace of the SSP 1.0 (and libcosim OSP annotation) elements this package writes and reads."""


@dataclass(frozen=True)
class Component:
    """One FMU instance of a system: its name, its FMU file and its parameter values."""

    name: str
    fmu: Path
    parameters: Mapping[str, Value] = field(default_factory=dict)
    parameter_types: Mapping[str, str] = field(default_factory=dict)  # SSP type of each bound value
    interface: Optional[str] = None  # "cs", "me" or None (the master's default), from ssd:Component/@implementation


@dataclass(frozen=True)
class Connection:
    """``source`` output -> ``target`` input, each a ``(component, variable)`` pair."""

    source: Tuple[str, str]
    target: Tuple[str, str]


@dataclass(frozen=True)
class System:
    """A co-simulation system: components, connections and the default experiment."""

    name: str
    components: Tuple[Component, ...]
    connections: Tuple[Connection, ...]
    step_size: float
    start_time: float = 0.0
    stop_time: Optional[float] = None
    source: Optional[Path] = None

    def component(self, name: str) -> Component:
        """The component called ``name`` (``SystemDefinitionError`` naming the known ones otherwise)."""
        for component in self.components:
            if component.name == name:
                return component
        known = ", ".join(c.name for c in self.components)
        raise SystemDefinitionError(f"unknown component {name!r} in system {self.name!r} (components: {known})")


def _typed(parameter, where: str) -> Value:
    kind, text = parameter.type, parameter.value
    if kind in ("Real", "Integer", "Boolean"):
        try:
            return parse_text(parameter.name, text, kind)
        except ParameterError as error:
            raise SystemDefinitionError(f"{where}: parameter {error}") from None
    if kind == "String":
        return text
    raise SystemDefinitionError(f"parameter {parameter.name!r}: type {kind!r} is not supported")


def _interface(implementation: Optional[str], where: str) -> Optional[str]:
    """The interface of an ``ssd:Component/@implementation`` (absent or ``any``: None, the master's choice)."""
    if implementation is None:
        return None
    if implementation not in SSP_IMPLEMENTATIONS:
        raise SystemDefinitionError(f"{where}: implementation = {implementation!r} is not supported: expected "
                                    f"{', '.join(SSP_IMPLEMENTATIONS)}")
    return SSP_IMPLEMENTATIONS[implementation]


def _float_attribute(element, name: str, where: str) -> Optional[float]:
    if element is None or element.get(name) is None:
        return None
    try:
        return float(element.get(name))
    except ValueError:
        raise SystemDefinitionError(f"{where}/@{name} = {element.get(name)!r} is not a number") from None


_UNPACKED: Dict[tuple, Path] = {}


def unpacked(package: Path) -> Path:
    """The folder an ``.ssp`` package is unpacked into, once per process and version of the file.

    The component FMUs of the package are read from there for as long as the process runs; the
    folder is deleted when it ends (also a worker process of a pool, also after an error or Ctrl-C:
    ``multiprocessing.util.Finalize`` runs in the process that made it, at its exit).
    """
    stat = package.stat()
    key = (str(package.resolve()), stat.st_mtime_ns, stat.st_size, os.getpid())
    base = _UNPACKED.get(key)
    if base is not None and base.is_dir():
        return base
    base = Path(tempfile.mkdtemp(prefix="hpdob-ssp-"))
    Finalize(None, shutil.rmtree, args=(str(base),), kwargs={"ignore_errors": True}, exitpriority=0)
    try:
        with zipfile.ZipFile(package) as archive:
            archive.extractall(base)
    except (zipfile.BadZipFile, OSError) as error:
        shutil.rmtree(base, ignore_errors=True)
        raise SystemDefinitionError(f"{package}: not a readable SSP package (zip archive): {error}") from None
    _UNPACKED[key] = base
    return base


def read_ssd(path: Union[str, Path], fmu_dir: Optional[Union[str, Path]] = None) -> System:
    """Read a system from an ``.ssd`` file or an ``.ssp`` package.

    Parameters
    ----------
    path : str or Path
    fmu_dir : str or Path, optional
        Take each component's FMU from this folder (by the file name of its ``source``) instead of
        the path the file gives, e.g. for FMUs built with ``hpdob-fmu build --dest DIR``.

    Raises
    ------
    SystemDefinitionError
        If the file is missing, not valid SSP 1.0, or lacks a step size.
    """
    path = Path(path)
    if path.is_dir():
        raise SystemDefinitionError(f"system file {str(path)!r} is a folder, not an .ssd or .ssp file")
    if not path.is_file():
        raise SystemDefinitionError(f"system file {str(path)!r} does not exist")
    if path.suffix == ".ssp":
        if not zipfile.is_zipfile(path):
            raise SystemDefinitionError(f"system file {str(path)!r} is not an SSP package: not a zip file")
        with zipfile.ZipFile(path) as archive:
            if "SystemStructure.ssd" not in archive.namelist():
                raise SystemDefinitionError(f"system file {str(path)!r} is a zip but not an SSP package: "
                                            "it has no SystemStructure.ssd")
        base = unpacked(path)
        ssd_file = base / "SystemStructure.ssd"
    else:
        base, ssd_file = path.parent, path
    try:
        root = etree.parse(str(ssd_file)).getroot()
        fmpy_ssd.validate_tree(root, "SystemStructureDescription.xsd")
    except etree.XMLSyntaxError as error:
        raise SystemDefinitionError(f"{path}: not well-formed XML: {error}") from None
    except Exception as error:  # fmpy raises a bare Exception with the schema's messages
        raise SystemDefinitionError(f"{path}: {error}") from None
    ns = fmpy_ssd.ns
    system_element = root.find("ssd:System", namespaces=ns)
    parsed = fmpy_ssd.handle_system(system_element, filename=str(path))

    implementations = {c.get("name"): c.get("implementation") for c in
                       system_element.findall("ssd:Elements/ssd:Component", namespaces=ns)}  # fmpy drops it
    components = []
    for element in parsed.elements:
        if not isinstance(element, fmpy_ssd.Component):
            raise SystemDefinitionError(f"{path}: element {element.name!r}: only FMU components are supported")
        parameters: Dict[str, Value] = {}
        types: Dict[str, str] = {}
        for binding in element.parameterBindings:
            for parameter_set in binding.parameterValues:
                for parameter in parameter_set.parameters:
                    parameters[parameter.name] = _typed(parameter, f"{path}: component {element.name!r}")
                    types[parameter.name] = parameter.type
        source = Path(fmu_dir) / Path(element.source).name if fmu_dir is not None else base / element.source
        components.append(Component(element.name, source.resolve(), parameters, types,
                                    _interface(implementations.get(element.name), f"{path}: component {element.name!r}")))
    connections = tuple(
        Connection((c.startElement, c.startConnector), (c.endElement, c.endConnector)) for c in parsed.connections
    )
    experiment = root.find("ssd:DefaultExperiment", namespaces=ns)
    osp = root.find(f".//{{{NAMESPACES['osp']}}}FixedStepAlgorithm")
    step_size = _float_attribute(osp, "baseStepSize", "osp:FixedStepAlgorithm")
    if step_size is None or not step_size > 0:
        raise SystemDefinitionError(
            f"{path}: no positive step size: give ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation"
            f"[@type='com.opensimulationplatform']/osp:Algorithm/osp:FixedStepAlgorithm/@baseStepSize"
        )
    return System(
        name=parsed.name or path.stem,
        components=tuple(components),
        connections=connections,
        step_size=step_size,
        start_time=_float_attribute(experiment, "startTime", "ssd:DefaultExperiment") or 0.0,
        stop_time=_float_attribute(experiment, "stopTime", "ssd:DefaultExperiment"),
        source=path,
    )


@lru_cache(maxsize=32)
def _model_description(fmu: Path, mtime: float):
    return read_model_description(str(fmu))


def model_description(fmu: Path):
    """The FMU's model description (cached per file and modification time)."""
    fmu = Path(fmu)
    if fmu.is_dir():
        raise SystemDefinitionError(f"FMU file {str(fmu)!r} is a folder, not an .fmu file")
    if not fmu.is_file():
        raise SystemDefinitionError(
            f"FMU file {str(fmu)!r} does not exist: build the FMUs with `hpdob-fmu build --dest DIR` and "
            f"pass `--fmu-dir DIR` (or build them where the system file points)")
    if not zipfile.is_zipfile(fmu):
        raise SystemDefinitionError(f"FMU file {str(fmu)!r} is not an FMU: not a zip file")
    try:
        return _model_description(fmu, fmu.stat().st_mtime)
    except Exception as error:
        raise SystemDefinitionError(f"cannot read the model description of {str(fmu)!r}: {error}") from None


def system_units(system: System) -> Dict[str, str]:
    """``{"component.variable": unit}`` of every variable of a system's FMUs (their model descriptions)."""
    units: Dict[str, str] = {}
    for component in system.components:
        for variable in model_description(component.fmu).modelVariables:
            unit = variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None)
            units[f"{component.name}.{variable.name}"] = unit or ""
    return units
