"""The flavours of the five FMUs: which exist, how to build one, and which one a folder holds.

================  =========  ==========================================================
flavour           FMI        built by
================  =========  ==========================================================
pythonfmu         2.0 CS     ``hpdob-fmu build --flavour pythonfmu`` (PythonFMU 0.7.0;
                             needs Python)
native2           2.0 CS     ``hpdob-fmu build --flavour native2`` (C99, a C compiler;
                             old spelling ``--native``)
native3           3.0 CS     ``--flavour native3`` (``--native --fmi-version 3``)
native3-clocked   3.0 CS     ``--flavour native3-clocked`` (``--native --fmi-version 3
                  + clocks   --clocked``): observers and controller with Event Mode and an
                             input clock; the ServoPlant is the native3 one
================  =========  ==========================================================

**The default flavour** of every command that builds or picks FMUs (``build``, ``paper``,
``sweep``, ``cross-check``, the pytest plugin) is decided here, by :func:`default`: ``native2``
when a C compiler is available (the system ``cc``, else the ``ziglang`` package), else
``pythonfmu``.  :func:`add_option` gives a command the one ``--flavour`` option and
:func:`choose` the flavour of a run with the line that says which and why, which the command
prints first.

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
from typing import Dict, List, Optional, Sequence, Tuple

from ..core import fmu_variables
from ..core.errors import SystemDefinitionError, UsageError

FLAVOURS = ("pythonfmu", "native2", "native3")
CLOCKED_FLAVOURS = ("native3-clocked",)
KNOWN_FLAVOURS = FLAVOURS + CLOCKED_FLAVOURS
BUILD_ARGUMENTS: Dict[str, List[str]] = {name: ["--flavour", name] for name in KNOWN_FLAVOURS}
OLD_SPELLINGS: Dict[str, Tuple[str, ...]] = {  # build's options before --flavour, kept as aliases
    "native2": ("--native",),
    "native3": ("--native", "--fmi-version", "3"),
    "native3-clocked": ("--native", "--fmi-version", "3", "--clocked"),
}
DEFAULT_RULE = "native2 when a C compiler is available, else pythonfmu"
FMI_VERSION = {"pythonfmu": 2, "native2": 2, "native3": 3, "native3-clocked": 3}
BUILD_TIMEOUT = 900


def default() -> Tuple[str, str]:
    """``(flavour, why)``: ``native2`` when a C compiler is available, else ``pythonfmu``."""
    from ..toolchain import find_cc

    try:
        command = find_cc()
    except UsageError as error:
        return "pythonfmu", f"the default without a C compiler ({error}); native2 needs one"
    return "native2", f"the default: the C compiler {' '.join(command)} is available"


def choose(given: Optional[str]) -> Tuple[str, str]:
    """``(flavour, line)``: ``given`` or the :func:`default`, and the line a run prints first."""
    if given is not None:
        if given not in KNOWN_FLAVOURS:
            raise UsageError(f"--flavour {given!r} must be one of {', '.join(KNOWN_FLAVOURS)}")
        return given, f"flavour: {given} (given)"
    flavour, why = default()
    return flavour, f"flavour: {flavour} ({why})"


def add_option(parser, choices: Sequence[str] = KNOWN_FLAVOURS, what: str = "the FMUs to build") -> None:
    """The one ``--flavour`` option (same names, same default in every command)."""
    parser.add_argument("--flavour", choices=tuple(choices), default=None,
                        help=f"{what}: {', '.join(choices)} (default: {DEFAULT_RULE}; the run's first line says "
                        "which and why)")


def parse(text: str) -> List[str]:
    """``"pythonfmu,native2"`` -> the flavours, checked; ``"all"`` -> every unclocked flavour."""
    names = list(FLAVOURS) if text.strip() == "all" else [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in KNOWN_FLAVOURS]
    if unknown or not names:
        raise SystemDefinitionError(f"flavour(s) {unknown or text!r} must be some of {', '.join(KNOWN_FLAVOURS)} "
                                    "(or all)")
    return names


def build_here(flavour: str, dest: Path, names: Optional[Sequence[str]] = None, cc: Optional[str] = None,
               platforms: Optional[Sequence[str]] = None, starts: Optional[Dict[str, dict]] = None) -> List[Path]:
    """Build the FMUs ``names`` (default: all five) of ``flavour`` into ``dest`` in this process; their paths.

    ``cc`` and ``platforms`` (targets of :mod:`.native.platforms`) apply to the native flavours;
    ``starts``: start values per FMU, as ``build --parameters`` gives them.
    """
    if flavour == "pythonfmu":
        from .pythonfmu import build_all

        return build_all(dest, names=names or None, starts=starts)
    if flavour not in KNOWN_FLAVOURS:
        raise SystemDefinitionError(f"flavour {flavour!r} must be one of {', '.join(KNOWN_FLAVOURS)}")
    from .native.fmu import build_native

    return build_native(dest, names=names or None, fmi_version=FMI_VERSION[flavour], cc=cc, targets=platforms,
                        clocked=flavour == "native3-clocked", starts=starts)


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
    from .native.model_description import CLOCKED_FMUS  # here, not at the top: it loads the FMU build (~1 s), and
    # every command's parser imports this module for its --flavour option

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
