"""The platforms of ``hpdob-fmu build --native --platforms LIST`` / ``--all-platforms``.

``--platforms linux64,win64,darwin64,darwin-arm64`` (or ``--all-platforms``) compiles each FMU for
this machine and cross-compiles it for the others with ``python -m ziglang cc -target <triple>``
(:func:`.toolchain.compile_binary`), all binaries in one FMU.  The default is this machine only,
zig or not: a first zig build of a target also builds that target's C runtime (about 10 s for
macOS, one to two minutes for Windows on two shared cores, cached afterwards in zig's global
cache), which a plain build should not pay.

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

from typing import Dict, List, Optional

from ...core.errors import UsageError
from ... import toolchain

PLATFORMS: Dict[str, str] = {
    "linux64": "x86_64-linux-gnu",
    "win64": "x86_64-windows-gnu",
    "darwin64": "x86_64-macos",
    "darwin-arm64": "aarch64-macos",
}
"""``--platforms`` name -> target triple of :data:`.toolchain.TARGETS`."""


def binary_folder(target: str, fmi_version: int) -> Optional[str]:
    """``binaries/<folder>`` of ``target`` in an FMU of ``fmi_version``, or None (FMI 2.0 arm64 macOS)."""
    spec = toolchain.TARGETS[target]
    return spec.fmi2_platform if fmi_version == 2 else spec.fmi3_platform


def parse_platforms(text: Optional[str], all_platforms: bool = False, fmi_version: int = 2) -> List[str]:
    """The target triples to build: this machine's, then those of a ``--platforms`` list
    (``"win64,darwin64"``) or, for ``--all-platforms``, every one that ``fmi_version`` has a folder
    for (FMI 2.0: not darwin-arm64, which named explicitly is an error)."""
    names = list(PLATFORMS) if all_platforms else [n.strip() for n in (text or "").split(",") if n.strip()]
    unknown = [n for n in names if n not in PLATFORMS]
    if unknown:
        raise UsageError(f"--platforms {text!r}: unknown platform(s) {unknown}; expected some of {list(PLATFORMS)}")
    targets = [toolchain.host_target()]
    for name in names:
        target = PLATFORMS[name]
        if binary_folder(target, fmi_version) is None:
            if all_platforms:
                continue
            raise UsageError(f"--platforms {name}: FMI {fmi_version}.0 has no binary folder for {target}; "
                             "use --fmi-version 3 (aarch64-darwin)")
        if target not in targets:
            targets.append(target)
    return targets
