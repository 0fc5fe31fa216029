"""The flavours of the five FMUs: which exist, how to build one, and which one a folder holds.

============  =========  ==============================================================
flavour       FMI        built by
============  =========  ==============================================================
pythonfmu     2.0 CS     ``hpdob-fmu build --dest DIR`` (PythonFMU 0.7.0; needs Python)
native2       2.0 CS     ``hpdob-fmu build --dest DIR --native`` (C99, a C compiler)
native3       3.0 CS     ``hpdob-fmu build --dest DIR --native --fmi-version 3``
native3-      3.0 CS     ``hpdob-fmu build --dest DIR --native --fmi-version 3 --clocked``
clocked       + clocks   (observers and controller with Event Mode and an input clock; the
                         ServoPlant is the native3 one)
============  =========  ==============================================================

``all`` means the three unclocked flavours, which every master of this package runs; the clocked
one needs an importer that drives Event Mode and clocks, so it is named explicitly
(:data:`CLOCKED_FLAVOURS`).

:func:`build` runs the ``build`` command in a subprocess, so a flavour that cannot be built here
(no C compiler, no zig) is reported with the command's own error instead of stopping the caller;
:func:`detect` tells the flavour of a folder of FMUs from their files (an FMI 3.0 model
description, or an FMI 2.0 FMU that carries ``sources/`` and no PythonFMU resources).
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Dict, List, Sequence

from ..core import fmu_variables
from ..core.errors import SystemDefinitionError, UsageError
from .native.model_description import CLOCKED_FMUS

FLAVOURS = ("pythonfmu", "native2", "native3")
CLOCKED_FLAVOURS = ("native3-clocked",)
KNOWN_FLAVOURS = FLAVOURS + CLOCKED_FLAVOURS
BUILD_ARGUMENTS: Dict[str, List[str]] = {
    "pythonfmu": [],
    "native2": ["--native"],
    "native3": ["--native", "--fmi-version", "3"],
    "native3-clocked": ["--native", "--fmi-version", "3", "--clocked"],
}
FMI_VERSION = {"pythonfmu": 2, "native2": 2, "native3": 3, "native3-clocked": 3}
BUILD_TIMEOUT = 900


def parse(text: str) -> List[str]:
    """``"pythonfmu,native2"`` -> the flavours, checked; ``"all"`` -> every unclocked flavour."""
    names = list(FLAVOURS) if text.strip() == "all" else [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in KNOWN_FLAVOURS]
    if unknown or not names:
        raise SystemDefinitionError(f"flavour(s) {unknown or text!r} must be some of {', '.join(KNOWN_FLAVOURS)} "
                                    "(or all)")
    return names


def build(flavour: str, dest: Path) -> Path:
    """Build the five FMUs of ``flavour`` into ``dest``; ``UsageError`` with the command's message if
    it cannot be built here."""
    if flavour not in KNOWN_FLAVOURS:
        raise SystemDefinitionError(f"flavour {flavour!r} must be one of {', '.join(KNOWN_FLAVOURS)}")
    dest = Path(dest)
    command = [sys.executable, "-m", "hpdob_fmu", "build", "--dest", str(dest)] + BUILD_ARGUMENTS[flavour]
    done = subprocess.run(command, capture_output=True, text=True, timeout=BUILD_TIMEOUT)
    missing = [n for n in fmu_variables.FMU_NAMES if not (dest / f"{n}.fmu").is_file()]
    if done.returncode or missing:
        lines = (done.stderr or done.stdout).strip().splitlines()
        raise UsageError(f"cannot build the {flavour} FMUs here (hpdob-fmu build {' '.join(BUILD_ARGUMENTS[flavour])}, "
                         f"exit {done.returncode}): {lines[-1] if lines else f'missing {missing}'}")
    return dest


def detect(fmu_dir: Path) -> str:
    """The flavour of the FMUs in ``fmu_dir``: the one of every FMU that can be read (the others
    are left to the checks, which report them); ``SystemDefinitionError`` if they are mixed or none
    can be read."""
    found = {}
    for name in fmu_variables.FMU_NAMES:
        try:
            found[name] = flavour_of(Path(fmu_dir) / f"{name}.fmu")
        except (OSError, KeyError, zipfile.BadZipFile, SystemDefinitionError):
            continue
    kinds = sorted(set(found.values()))
    if kinds == ["native3", "native3-clocked"] and all(  # the clocked set's ServoPlant is unclocked
            f == "native3-clocked" or name not in CLOCKED_FMUS for name, f in found.items()):
        kinds = ["native3-clocked"]
    if len(kinds) != 1:
        raise SystemDefinitionError(f"{fmu_dir}: " + (f"mixes flavours: {found}" if kinds else
                                    f"holds none of the FMUs {', '.join(fmu_variables.FMU_NAMES)} that can be read"))
    return kinds[0]


def flavour_of(fmu: Path) -> str:
    """``pythonfmu``, ``native2``, ``native3`` or ``native3-clocked`` (Event Mode) from the files inside
    one ``.fmu``."""
    with zipfile.ZipFile(fmu) as archive:
        names = archive.namelist()
        description = archive.read("modelDescription.xml").decode("utf-8", errors="replace")
    if 'fmiVersion="3.' in description:
        return "native3-clocked" if 'hasEventMode="true"' in description else "native3"
    if any(n.startswith("resources/") and n.endswith("slavemodule.txt") for n in names):
        return "pythonfmu"
    if any(n.startswith("sources/") for n in names):
        return "native2"
    raise SystemDefinitionError(f"{fmu}: neither a PythonFMU FMU nor a native one (no sources/)")


def labelled_dirs(dirs: Sequence[Path]) -> Dict[str, Path]:
    """``{flavour: folder}`` of folders given on the command line (each flavour once)."""
    out: Dict[str, Path] = {}
    for d in dirs:
        flavour = detect(Path(d))
        if flavour in out:
            raise SystemDefinitionError(f"{d} and {out[flavour]} both hold {flavour} FMUs: give each flavour once")
        out[flavour] = Path(d)
    return out
