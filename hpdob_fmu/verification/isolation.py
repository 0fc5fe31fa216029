"""Run one FMU through FMPy, in this interpreter or in a fresh virtual environment without it.

Item 5 of the verification matrix (:mod:`hpdob_fmu.verification.matrix`): each FMU must run in a Python that
has fmpy but neither this package, nor scipy, nor pythonfmu.  :func:`drive_fmu` imports only fmpy
and the standard library, so the same source runs in both interpreters and the outputs can be
compared bit for bit.
"""

from __future__ import annotations

import re
import subprocess
import venv
from pathlib import Path
from typing import List, Mapping, Sequence

import numpy as np

from ..core.errors import CosimError, SystemDefinitionError


def drive_fmu(fmu: str, parameters: dict, inputs: dict, step_size: float) -> dict:
    """Drive one FMU through fmpy's ``FMU2Slave`` or ``FMU3Slave`` (FMI 2.0 or 3.0 Co-Simulation):
    row 0 after initialisation, row ``k + 1`` after the ``doStep`` from ``t_k = k * step_size`` with
    input row ``k``; ``{"time"/output: list}``.

    An FMI 3.0 FMU with input clocks (the clocked flavour) is instantiated with Event Mode and
    sampled as a clock importer does: at ``t_k``, in Event Mode, set input row ``k``, activate the
    clocks, read the outputs (row ``k + 1``: what the unclocked FMU gives after its ``doStep`` from
    ``t_k``), update the discrete states; then Step Mode and the ``doStep`` to ``t_(k+1)``.

    Imports only fmpy and the standard library: it also runs, from its source, in the isolated
    interpreter of item 5.
    """
    import os
    import shutil

    from fmpy import extract, read_model_description

    md = read_model_description(fmu)
    fmi3 = md.fmiVersion.startswith("3")
    variables = {v.name: v for v in md.modelVariables}
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type in ("Real", "Float64")]
    names = list(inputs)
    clocks = [v.valueReference for v in md.modelVariables if v.type == "Clock" and v.causality == "input"]
    unzip = extract(fmu)
    messages = []
    if fmi3:
        from fmpy.fmi3 import FMU3Slave as Slave
    else:
        from fmpy.fmi2 import FMU2Slave as Slave
    cwd = os.getcwd()
    try:  # fmpy stays in the binary's folder when the load fails (see cosim.fmi_calls.load_binary)
        slave = Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=md.modelName)
    except Exception:  # e.g. no binary for this platform: the extracted copy goes too
        shutil.rmtree(unzip, ignore_errors=True)
        raise
    finally:
        os.chdir(cwd)
    t = 0.0
    try:
        if fmi3:
            slave.instantiate(eventModeUsed=bool(clocks),
                              logMessage=lambda env, status, category, message: messages.append(message))
            setters = {"Float64": slave.setFloat64, "Int32": slave.setInt32, "Int64": slave.setInt64,
                       "UInt32": slave.setUInt32, "UInt64": slave.setUInt64, "Boolean": slave.setBoolean}
            set_real, get_real = slave.setFloat64, slave.getFloat64
        else:
            slave.instantiate()
            slave.setupExperiment(startTime=0.0)
            setters = {"Real": slave.setReal, "Integer": slave.setInteger, "Boolean": slave.setBoolean}
            set_real, get_real = slave.setReal, slave.getReal
        for name, value in parameters.items():
            v = variables[name]
            setters[v.type]([v.valueReference], [value])
        slave.enterInitializationMode(**({"startTime": 0.0} if fmi3 else {}))
        slave.exitInitializationMode()
        out_vrs = [v.valueReference for v in outputs]
        in_vrs = [variables[name].valueReference for name in names]
        rows = [[0.0] + get_real(out_vrs)]
        for k in range(len(inputs[names[0]]) if names else 0):
            t = k * step_size
            if clocks and k:  # exitInitializationMode left the clocked FMU in Event Mode at t_0
                slave.enterEventMode()
            set_real(in_vrs, [float(inputs[name][k]) for name in names])
            if clocks:
                slave.setClock(clocks, [True] * len(clocks))
                sample = get_real(out_vrs)
                slave.updateDiscreteStates()
                slave.enterStepMode()
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=step_size)
            rows.append([(k + 1) * step_size] + (sample if clocks else get_real(out_vrs)))
        slave.terminate()
    except Exception as error:  # args: message, FMU, time (run_fmu makes a CosimError of them)
        log = "; ".join(m.decode(errors="replace") if isinstance(m, bytes) else str(m) for m in messages[-3:])
        raise RuntimeError(f"fmpy: {md.modelName}: failed at t = {t:.10g} s: {error}" + (f" ({log})" if log else ""),
                           md.modelName, t) from None
    finally:
        try:
            slave.freeInstance()
        except Exception:  # not instantiated: nothing to free
            pass
        shutil.rmtree(unzip, ignore_errors=True)
    columns = ["time"] + [v.name for v in outputs]
    return {c: [row[j] for row in rows] for j, c in enumerate(columns)}


def run_fmu(fmu: Path, parameters: Mapping, inputs: Mapping, step_size: float) -> np.ndarray:
    """:func:`drive_fmu` in this process, as a structured array; ``CosimError`` if the FMU fails."""
    try:
        return as_array(drive_fmu(str(fmu), dict(parameters), dict(inputs), step_size))
    except RuntimeError as error:
        if len(error.args) != 3:
            raise
        raise CosimError(error.args[0], component=error.args[1], time=error.args[2]) from None


def as_array(columns: Mapping[str, Sequence[float]]) -> np.ndarray:
    out = np.zeros(len(columns["time"]), dtype=[(c, float) for c in columns])
    for c, values in columns.items():
        out[c] = values
    return out


ISOLATED_MAIN = """
import importlib.util, json, sys
job = json.load(sys.stdin)
report = {"absent": {m: importlib.util.find_spec(m) is None for m in job["absent"]}}
report["outputs"] = {name: drive_fmu(**spec) for name, spec in job["fmus"].items()}
report["loaded"] = sorted({m.split(".")[0] for m in sys.modules} & set(job["absent"]))
report["isolated"] = sys.prefix != sys.base_prefix
print(json.dumps(report))
"""


def isolated_python(directory: Path, mode: str) -> Path:
    """A fresh virtual environment with fmpy but without this package and scipy; its interpreter.

    ``mode = "pip"`` installs fmpy (the host's version) from the package index; ``"link"`` links
    the installed distributions of fmpy and its dependencies into the environment (offline).
    """
    python = directory / "bin" / "python"
    if mode == "pip":
        venv.EnvBuilder(with_pip=True).create(directory)
        from importlib.metadata import version

        command = [str(python), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                   f"fmpy=={version('fmpy')}"]
        done = subprocess.run(command, capture_output=True, text=True, timeout=600)
        if done.returncode:
            raise CosimError(f"pip install fmpy failed (offline? use --isolated link or --skip-isolated): "
                             f"{done.stderr.strip()[-300:]}")
    elif mode == "link":
        venv.EnvBuilder(with_pip=False).create(directory)
        site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                              capture_output=True, text=True, check=True).stdout.strip()
        for top in _distribution_files("fmpy"):
            link = Path(site) / top.name
            if not link.exists():
                link.symlink_to(top, target_is_directory=top.is_dir())
    else:
        raise SystemDefinitionError(f"isolation mode {mode!r} must be 'pip' or 'link'")
    return python


def _distribution_files(name: str) -> List[Path]:
    """Top-level files and folders of distribution ``name`` and of everything it requires."""
    from importlib import metadata

    seen, todo, found = set(), [name], {}
    while todo:
        key = re.sub(r"[-_.]+", "-", todo.pop()).lower()
        if key in seen:
            continue
        seen.add(key)
        try:
            dist = metadata.distribution(key)
        except metadata.PackageNotFoundError:  # an optional or platform-specific requirement
            continue
        for requirement in dist.requires or []:
            if "extra ==" not in requirement:
                todo.append(re.match(r"[A-Za-z0-9._-]+", requirement).group(0))
        for file in dist.files or []:
            if file.parts and file.parts[0] != "..":
                top = Path(dist.locate_file(file.parts[0]))
                found[top.name] = top
    return list(found.values())
