"""More platforms in one FMU: cross-compile a built native FMU's own ``sources/`` with zig.

``hpdob-fmu build --native --platforms linux64,win64,darwin64,darwin-arm64`` (or
``--all-platforms``) first builds each FMU for this machine, then :func:`add_platforms` compiles
the FMU's ``sources/`` (the same files a user gets) for every other platform with
``python -m ziglang cc -target <triple>`` (:func:`.toolchain.compile_binary`) and adds the
binaries to the archive.  The default is this machine only, zig or not: a first zig build of a
target also builds that target's C runtime (about 10 s for macOS, one to two minutes for Windows,
cached afterwards in zig's global cache), which a plain build should not pay.

Binary folders:

============== ==================== ====================== =============================
platform        zig target           FMI 2.0 folder          FMI 3.0 folder
============== ==================== ====================== =============================
linux64         x86_64-linux-gnu     ``linux64/*.so``        ``x86_64-linux/*.so``
win64           x86_64-windows-gnu   ``win64/*.dll``         ``x86_64-windows/*.dll``
darwin64        x86_64-macos         ``darwin64/*.dylib``    ``x86_64-darwin/*.dylib``
darwin-arm64    aarch64-macos        (none, see below)       ``aarch64-darwin/*.dylib``
============== ==================== ====================== =============================

FMI 2.0 names no folder for arm64 macOS (its platforms are ``darwin32``/``darwin64``, both Intel);
an FMI 2.0 FMU gets no arm64 binary rather than one in a folder the standard does not define, or
an arm64 slice in ``darwin64`` that Intel-only importers would misread.  On an arm64 Mac use the
FMI 3.0 FMU (``aarch64-darwin``), run the FMI 2.0 one in an x86_64 host under Rosetta 2, or
compile its ``sources/`` there (``fmpy compile``).
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Dict, List, Optional, Sequence
from xml.etree import ElementTree

from ..core.errors import UsageError
from . import toolchain

PLATFORMS: Dict[str, str] = {
    "linux64": "x86_64-linux-gnu",
    "win64": "x86_64-windows-gnu",
    "darwin64": "x86_64-macos",
    "darwin-arm64": "aarch64-macos",
}
"""``--platforms`` name -> target triple of :data:`.toolchain.TARGETS`."""


def parse_platforms(text: Optional[str], all_platforms: bool = False) -> List[str]:
    """Target triples of a ``--platforms`` list (``"win64,darwin64"``); all of them for
    ``--all-platforms``; ``[]`` (this machine only) when neither is given."""
    if all_platforms:
        return list(PLATFORMS.values())
    if not text:
        return []
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in PLATFORMS]
    if unknown:
        raise UsageError(f"--platforms {text!r}: unknown platform(s) {unknown}; expected some of {list(PLATFORMS)}")
    return [PLATFORMS[n] for n in names]


def binary_folder(target: str, fmi_version: int) -> Optional[str]:
    """``binaries/<folder>`` of ``target`` in an FMU of ``fmi_version``, or None (FMI 2.0 arm64 macOS)."""
    spec = toolchain.TARGETS[target]
    return spec.fmi2_platform if fmi_version == 2 else spec.fmi3_platform


def add_platforms(fmu: Path, targets: Sequence[str]) -> List[str]:
    """Compile ``fmu``'s ``sources/`` for each of ``targets`` other than this machine with zig and add
    the binaries to the archive; return the ``binaries/...`` entries added.

    Raises :class:`UsageError` if the ziglang package is missing or a compilation fails or warns.
    """
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
        fmi_version = 2 if root.get("fmiVersion", "").startswith("2") else 3
        identifier = root.find("CoSimulation").get("modelIdentifier")
        present = set(archive.namelist())
        sources = [n for n in present if n.startswith("sources/")]
    wanted = [t for t in targets if t != toolchain.host_target() and binary_folder(t, fmi_version) is not None]
    if not wanted:
        return []
    if toolchain.zig_cc() is None:
        raise UsageError("cross-compiling needs zig: pip install ziglang (python -m ziglang cc)")
    added = []
    with tempfile.TemporaryDirectory(prefix="hpdob_fmu_platforms_") as tmp:
        work = Path(tmp)
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(work, members=sources)
        c_files = sorted((work / "sources").glob("*.c"))
        for target in wanted:
            entry = f"binaries/{binary_folder(target, fmi_version)}/{identifier}{toolchain.TARGETS[target].suffix}"
            if entry in present:
                continue
            # in a folder of its own: zig writes .pdb and .lib files next to a .dll
            out = toolchain.compile_binary(c_files, target, work / "out" / target / Path(entry).name, cc="zig",
                                           include_dirs=[work / "sources"])
            with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as archive:
                archive.write(out, entry)
            added.append(entry)
            shutil.rmtree(out.parent)
    return added
