"""Reference results inside every FMU, in the layout of the fmi-ls-ref layered standard.

As the Modelica Reference-FMUs do, each FMU carries ``extra/org.fmi-standard.fmi-ls-ref/``:

``fmi-ls-manifest.xml``
    ``<fmiReferences>`` with the layered standard's name and version attributes and one
    ``<Related type="text/csv" source=... role=...>`` per file: ``<Model>_out.csv`` (role
    ``result``: the output of the default experiment, as in the Reference-FMUs) and
    ``<Model>_in.csv`` (role ``input``, which the Reference-FMUs do not use: the input signals of
    that experiment, named as the FMI cross-check names them).
``<Model>_in.csv``, ``<Model>_out.csv``
    CSV in the FMI cross-check format (quoted header, ``time`` first, numbers as Python's shortest
    round-trip literals, so they read back bit for bit).

Both are produced by the core at build time (:func:`~hpdob_fmu.core.fmu_records.run_core`), never
by the FMU.  The default experiment is the FMU's ``DefaultExperiment`` (start values, ``n =
(stopTime - startTime) / stepSize`` communication steps) driven by the inputs of the core's closed
loop of the configuration :data:`INPUT_CONFIGURATION` (Gauss-Seidel, the paper's zero-delay loop),
so they are realistic: an observer gets the plant's ``q``, ``qd`` and ``u_applied`` at ``t_k``, the
controller ``q``, ``qd`` and the estimate ``tau_hat`` computed at ``t_k``, the plant the command
``u`` computed at ``t_k`` (and ``tau_in = 0``).  The plant also runs without inputs, but its start
values switch every disturbance off, so that experiment would record zeros only and reveal nothing.  Input row
``k`` holds the values at ``t_k = k h`` set before the ``doStep`` from ``t_k``; the input file has
``n + 1`` rows (to the stop time; an importer that interpolates linearly reads the same values at
the communication points), the result file ``n + 1`` rows too (row 0 after initialisation, row
``k + 1`` after the ``doStep`` from ``t_k``).

:func:`add_references` is the one build step every flavour calls while writing its archive;
:func:`read_references` reads them back (``hpdob-fmu check``, the cross-check bundle).
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from ..core import fmu_variables
from ..core.errors import SystemDefinitionError
from ..core.fmu_records import run_core

LS_NAME = "org.fmi-standard.fmi-ls-ref"
LS_VERSION = "1.0.0-alpha.1"  # the version the Reference-FMUs declare
FOLDER = f"extra/{LS_NAME}"
MANIFEST = f"{FOLDER}/fmi-ls-manifest.xml"
LS_NS = "http://fmi-standard.org/fmi-ls-manifest"
INPUT_CONFIGURATION = "hpdob2_g0.15"
"""Key of the closed loop (:mod:`hpdob_fmu.loop.configurations`) whose signals feed the observers
and the controller in their default experiments."""


def n_steps(declaration: fmu_variables.FmuDeclaration) -> int:
    """Communication steps of the default experiment of ``declaration``."""
    return int(round(declaration.stop_time / declaration.step_size))


def _inputs_of(declaration: fmu_variables.FmuDeclaration) -> List[str]:
    return [v.name for v in declaration.variables if v.causality == "input"]


def default_inputs(name: str, starts: Optional[Mapping[str, Any]] = None) -> Dict[str, np.ndarray]:
    """``{"time": ..., input: ...}`` of FMU ``name``'s default experiment (``n + 1`` rows); with
    start values ``starts``, the experiment of that declaration (its ``Ts`` a multiple of the loop's)."""
    from ..loop import configurations as cfg
    from ..loop.monolithic import simulate

    declaration = fmu_variables.with_start_values(fmu_variables.FMUS[name], dict(starts or {}))
    n = n_steps(declaration)
    every = int(round(declaration.step_size / cfg.TS))  # loop samples per communication step
    if every < 1 or abs(every * cfg.TS - declaration.step_size) > 1e-9 * declaration.step_size:
        raise SystemDefinitionError(f"{name}: Ts = {declaration.step_size!r} s must be a whole multiple of the "
                                    f"loop's {cfg.TS!r} s for its embedded results")
    loop = simulate(cfg.loop_config(cfg.BY_KEY[INPUT_CONFIGURATION]), every * n + 1, "gauss-seidel")
    at = np.arange(n + 1) * every  # the loop's rows at the FMU's communication points
    # what the loop computes at t_k is recorded in row k + 1 (the estimate, the command)
    signals = {"q": loop["q"][at], "qd": loop["qd"][at], "u": loop["u_applied"][at], "tau_hat": loop["tau_hat"][at + 1],
               "tau_in": np.zeros(n + 1)}
    if name == "ServoPlant":
        signals["u"] = loop["u"][at + 1]  # the command held over [t_k, t_k+1]
    columns = {"time": np.arange(n + 1) * declaration.step_size}
    columns.update((input_name, np.asarray(signals[input_name], dtype=float)) for input_name in _inputs_of(declaration))
    return columns


def default_result(name: str, inputs: Mapping[str, Sequence[float]],
                   starts: Optional[Mapping[str, Any]] = None) -> Dict[str, np.ndarray]:
    """The core's outputs of FMU ``name`` in its default experiment on ``inputs`` (``n + 1`` rows,
    ``time`` first), with the start values ``starts`` in place of the declared ones."""
    declaration = fmu_variables.with_start_values(fmu_variables.FMUS[name], dict(starts or {}))
    n = n_steps(declaration)
    run = run_core(name, dict(starts or {}), {key: list(values)[:n] for key, values in inputs.items() if key != "time"},
                   step_size=declaration.step_size)
    columns = {"time": np.arange(n + 1) * declaration.step_size}
    columns.update((output, np.asarray(values, dtype=float)) for output, values in run.outputs.items())
    return columns


def csv_text(columns: Mapping[str, Sequence[float]]) -> str:
    """FMI cross-check CSV: quoted header, one row per sample, ``repr`` of each float (exact)."""
    names = list(columns)
    lines = [",".join(f'"{n}"' for n in names)]
    for row in zip(*(columns[n] for n in names)):
        lines.append(",".join(repr(float(x)) for x in row))
    return "\n".join(lines) + "\n"


def manifest_xml(name: str) -> str:
    """``fmi-ls-manifest.xml`` of FMU ``name`` (the Reference-FMUs' form, plus the input file)."""
    related = [f'    <Related type="text/csv" source="{name}_in.csv" role="input" '
               f'description="Input of the default experiment"/>',
               f'    <Related type="text/csv" source="{name}_out.csv" role="result" '
               f'description="Output of the default experiment"/>']
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<fmiReferences",
        '    xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"',
        f'    xmlns:fmi-ls="{LS_NS}"',
        f'    fmi-ls:fmi-ls-name="{LS_NAME}"',
        f'    fmi-ls:fmi-ls-version="{LS_VERSION}">',
        *related,
        "</fmiReferences>",
        "",
    ])


@functools.lru_cache(maxsize=None)
def reference_files(name: str, starts: Tuple[Tuple[str, Any], ...] = ()) -> Dict[str, str]:
    """``{path inside the FMU: text}`` of FMU ``name``'s embedded references with the start values
    ``starts`` (``(parameter, value)`` pairs; computed once per process and values: they depend on
    the code and the values only).  Do not modify the returned dict."""
    inputs = default_inputs(name, dict(starts))
    return {MANIFEST: manifest_xml(name), f"{FOLDER}/{name}_in.csv": csv_text(inputs),
            f"{FOLDER}/{name}_out.csv": csv_text(default_result(name, inputs, dict(starts)))}


def add_references(archive: zipfile.ZipFile, name: str, starts: Optional[Mapping[str, Any]] = None) -> None:
    """Write FMU ``name``'s embedded references (with the start values ``starts``) into ``archive``."""
    for path, text in reference_files(name, tuple(sorted((starts or {}).items()))).items():
        archive.writestr(path, text)


# -- reading them back -------------------------------------------------------------------------------


class EmbeddedReferences(NamedTuple):
    """The references found in one FMU: its input (None if it has none) and its result."""

    inputs: Optional[np.ndarray]
    result: np.ndarray
    files: Dict[str, str]  # role -> path inside the FMU


def parse_csv(text: str, where: str) -> np.ndarray:
    """A cross-check CSV (quoted or bare header, ``time`` first) as a structured array; a
    ``SystemDefinitionError`` naming ``where``, the line and the cell if it is not one."""
    lines = [line for line in text.splitlines() if line.strip()]
    if len(lines) < 2:
        raise SystemDefinitionError(f"{where}: needs a header and at least one row, has {len(lines)} line(s)")
    names = [n.strip().strip('"') for n in lines[0].split(",")]
    if names[0] != "time" or len(set(names)) != len(names):
        raise SystemDefinitionError(f"{where}: the header must start with time and name each column once, "
                                    f"got {names[:4]}")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(names):
            raise SystemDefinitionError(f"{where}: line {number} has {len(cells)} cells, the header {len(names)}")
        try:
            rows.append(tuple(float(c) for c in cells))
        except ValueError:
            raise SystemDefinitionError(f"{where}: line {number} holds a cell that is not a number: {line[:80]!r}") from None
    out = np.array(rows, dtype=[(n, float) for n in names])
    if np.any(np.diff(out["time"]) < 0) or not np.all(np.isfinite(out["time"])):
        raise SystemDefinitionError(f"{where}: time must be finite and monotonically increasing")
    return out


def read_references(fmu: Union[str, Path]) -> EmbeddedReferences:
    """The embedded references of ``fmu``; ``SystemDefinitionError`` saying what is missing or damaged."""
    fmu = Path(fmu)
    try:
        with zipfile.ZipFile(fmu) as archive:
            names = set(archive.namelist())
            if MANIFEST not in names:
                raise SystemDefinitionError(f"{fmu}: no embedded references ({MANIFEST} is missing): not an FMU "
                                            "built by hpdob-fmu, or one whose references were removed")
            manifest = archive.read(MANIFEST)
            files = _related(manifest, f"{fmu.name}:{MANIFEST}")
            missing = [path for path in files.values() if path not in names]
            if missing:
                raise SystemDefinitionError(f"{fmu}: the manifest names {', '.join(missing)}, which the FMU lacks")
            texts = {role: archive.read(path).decode("utf-8", errors="replace") for role, path in files.items()}
    except (zipfile.BadZipFile, EOFError) as error:
        raise SystemDefinitionError(f"{fmu}: not a readable FMU (zip archive damaged or truncated: {error})") from None
    result = parse_csv(texts["result"], f"{fmu.name}:{files['result']}")
    inputs = parse_csv(texts["input"], f"{fmu.name}:{files['input']}") if "input" in texts else None
    return EmbeddedReferences(inputs, result, files)


def _related(manifest: bytes, where: str) -> Dict[str, str]:
    try:
        root = ET.fromstring(manifest)
    except ET.ParseError as error:
        raise SystemDefinitionError(f"{where}: not well-formed XML ({error})") from None
    if root.tag != "fmiReferences" or root.get(f"{{{LS_NS}}}fmi-ls-name") != LS_NAME:
        raise SystemDefinitionError(f"{where}: not an {LS_NAME} manifest (root <{root.tag}>)")
    files = {}
    for element in root.iter("Related"):
        role, source = element.get("role"), element.get("source") or ""
        if role in ("input", "result") and element.get("type") == "text/csv":
            if "/" in source or "\\" in source or source.startswith("."):
                raise SystemDefinitionError(f"{where}: source {source!r} must be a file name in {FOLDER}")
            files[role] = f"{FOLDER}/{source}"
    if "result" not in files:
        raise SystemDefinitionError(f"{where}: names no text/csv file with role result")
    return files
