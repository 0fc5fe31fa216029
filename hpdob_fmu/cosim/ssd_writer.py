"""Write SSP 1.0 ``SystemStructure.ssd`` files for the paper's configurations.

The files are read by :func:`~.system.read_ssd` (FMPy's parser) and by libcosim
(``CosimExecution.from_ssp_file``), so they use the forms both accept: literal ``ssd:``/``ssc:``/
``ssv:``/``osp:`` prefixes, a typed connector for every input and output, inline parameter sets
(one per component, all named ``parameters``, which ecos also needs), the step size as libcosim's
OSP ``FixedStepAlgorithm`` annotation (SSP 1.0, whose schema FMPy validates against, has no
element for it), and FMU sources relative to the file.  Connector types come from :mod:`hpdob_fmu.core.fmu_variables`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import List, Union
from xml.sax.saxutils import quoteattr

from ..core.fmu_variables import FMUS
from ..loop.configurations import CONFIGURATIONS, STOP_TIME, TS, Configuration
from .system import NAMESPACES

PARAMETER_SET = "parameters"


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def _xml_type(fmu: str, name: str) -> str:
    for v in FMUS[fmu].variables:
        if v.name == name:
            return v.type
    raise KeyError(f"{fmu} has no variable {name!r}")


def ssd_text(configuration: Configuration, fmu_dir: str) -> str:
    """The ``.ssd`` XML of ``configuration``; ``fmu_dir`` is the FMU folder relative to the file."""
    params = configuration.parameters()
    lines: List[str] = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<ssd:SystemStructureDescription "
        + "\n    ".join(f'xmlns:{prefix}="{uri}"' for prefix, uri in NAMESPACES.items()),
        f'    name={quoteattr(configuration.key)} version="1.0" generationTool="hpdob-fmu">',
        f'  <ssd:System name={quoteattr(configuration.key)} description={quoteattr(configuration.description)}>',
        "    <ssd:Elements>",
    ]
    for name, fmu in configuration.components():
        source = f"{fmu_dir}/{fmu}.fmu"
        lines.append(f'      <ssd:Component name="{name}" source={quoteattr(source)} type="application/x-fmu-sharedlibrary">')
        lines.append("        <ssd:Connectors>")
        for v in FMUS[fmu].variables:
            if v.causality in ("input", "output"):
                lines.append(f'          <ssd:Connector name="{v.name}" kind="{v.causality}"><ssc:{v.type}/></ssd:Connector>')
        lines.append("        </ssd:Connectors>")
        lines += [
            "        <ssd:ParameterBindings>",
            "          <ssd:ParameterBinding>",
            "            <ssd:ParameterValues>",
            f'              <ssv:ParameterSet version="1.0" name="{PARAMETER_SET}">',
            "                <ssv:Parameters>",
        ]
        for pname, value in params[name].items():
            kind = _xml_type(fmu, pname)
            lines.append(f'                  <ssv:Parameter name="{pname}"><ssv:{kind} value="{_value(value)}"/></ssv:Parameter>')
        lines += [
            "                </ssv:Parameters>",
            "              </ssv:ParameterSet>",
            "            </ssd:ParameterValues>",
            "          </ssd:ParameterBinding>",
            "        </ssd:ParameterBindings>",
            "      </ssd:Component>",
        ]
    lines.append("    </ssd:Elements>")
    lines.append("    <ssd:Connections>")
    for src, out, dst, inp in configuration.connections():
        lines.append(f'      <ssd:Connection startElement="{src}" startConnector="{out}" endElement="{dst}" endConnector="{inp}"/>')
    lines += [
        "    </ssd:Connections>",
        "  </ssd:System>",
        f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{STOP_TIME!r}">',
        "    <ssd:Annotations>",
        '      <ssc:Annotation type="com.opensimulationplatform">',
        f'        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{TS!r}"/></osp:Algorithm>',
        "      </ssc:Annotation>",
        "    </ssd:Annotations>",
        "  </ssd:DefaultExperiment>",
        "</ssd:SystemStructureDescription>",
        "",
    ]
    return "\n".join(lines)


def write_models(dest: Union[str, Path], fmu_dir: Union[str, Path]) -> List[Path]:
    """Write one ``<key>.ssd`` per configuration into ``dest``, referencing the FMUs in ``fmu_dir``."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    relative = Path(os.path.relpath(Path(fmu_dir).resolve(), dest.resolve())).as_posix()
    written = []
    for configuration in CONFIGURATIONS:
        path = dest / f"{configuration.key}.ssd"
        path.write_text(ssd_text(configuration, relative))
        written.append(path)
    return written
