"""The C compiler of the native flavour: which one, with which flags, for which target.

:func:`find_cc` makes the choice explicit: ``"system"`` is the ``cc`` on ``PATH``, ``"zig"`` is
``python -m ziglang cc`` (the ``ziglang`` package from PyPI), ``None`` means the system compiler
if there is one, else zig; any other string is a compiler command (``"gcc"``, ``"clang -v"``).
:func:`compile_binary` compiles one FMU binary for a target triple; :data:`TARGETS` maps the
triples to the FMI 2.0 and FMI 3.0 platform folders.  Only zig cross-compiles; the system compiler
builds for the machine it runs on.

The FMI headers are the ones the installed fmpy ships (:func:`fmi_headers`); they are never copied
into the repository.
"""

from __future__ import annotations

import os
import platform
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Sequence

from .core.errors import UsageError

CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-pedantic", "-O2", "-ffp-contract=off")
"""Every compile of the model library and the FMI layers (no fast-math: bit identity with Python)."""


class Target(NamedTuple):
    """Where a binary for one target triple goes in an FMU."""

    fmi2_platform: Optional[str]  # binaries/<this>/ in an FMI 2.0 FMU (None: FMI 2.0 has no name for it)
    fmi3_platform: str  # binaries/<this>/ in an FMI 3.0 FMU
    suffix: str
    zig_target: str


TARGETS: Dict[str, Target] = {
    "x86_64-linux-gnu": Target("linux64", "x86_64-linux", ".so", "x86_64-linux-gnu"),
    "x86_64-windows-gnu": Target("win64", "x86_64-windows", ".dll", "x86_64-windows-gnu"),
    "x86_64-macos": Target("darwin64", "x86_64-darwin", ".dylib", "x86_64-macos"),
    "aarch64-macos": Target(None, "aarch64-darwin", ".dylib", "aarch64-macos"),
}
"""Target triples this build knows; all but this machine's need zig (see :mod:`.platforms`)."""


def host_target() -> str:
    """The triple of this machine, if it is one of :data:`TARGETS`."""
    machine = platform.machine().lower()
    if sys.platform.startswith("linux") and machine in ("x86_64", "amd64"):
        return "x86_64-linux-gnu"
    raise UsageError(f"no native target for this machine ({sys.platform}, {machine}); known: {sorted(TARGETS)}")


def fmi_headers() -> Path:
    """The FMI 2.0 and 3.0 headers of the installed fmpy (``<fmpy>/c-code``)."""
    try:
        import fmpy
    except ImportError:
        raise UsageError("fmpy is not installed: the native build compiles against its FMI headers") from None
    headers = Path(fmpy.__file__).parent / "c-code"
    if not (headers / "fmi2Functions.h").is_file() or not (headers / "fmi3Functions.h").is_file():
        raise UsageError(f"fmpy's FMI headers not found in {headers}")
    return headers


def zig_cc() -> Optional[List[str]]:
    """``python -m ziglang cc`` if the ``ziglang`` package is installed, else None."""
    try:
        import ziglang  # noqa: F401
    except ImportError:
        return None
    return [sys.executable, "-m", "ziglang", "cc"]


def find_cc(cc: Optional[str] = None) -> List[str]:
    """The compiler command for ``cc`` (module docstring); :class:`UsageError` if it is unavailable."""
    if cc in (None, "system"):
        system = shutil.which("cc")
        if system:
            return [system]
        if cc == "system":
            raise UsageError("--cc system: no C compiler 'cc' on PATH")
    if cc in (None, "zig"):
        zig = zig_cc()
        if zig:
            return zig
        raise UsageError("no C compiler: neither 'cc' on PATH nor the ziglang package (pip install ziglang)")
    command = shlex.split(cc)
    if not command or not shutil.which(command[0]):
        raise UsageError(f"--cc {cc!r}: {command[0] if command else cc!r} not found on PATH")
    return command


def is_zig(command: Sequence[str]) -> bool:
    """Whether ``command`` is zig's C compiler (which takes ``-target``)."""
    return "ziglang" in command or Path(command[0]).name.startswith("zig")


def compile_binary(sources: Sequence[Path], target: str, out: Path, cc: Optional[str] = None,
                   include_dirs: Sequence[Path] = ()) -> Path:
    """Compile ``sources`` into the shared library ``out`` for the triple ``target``.

    ``cc`` as for :func:`find_cc`; ``None`` is zig for a target other than this machine.
    ``include_dirs`` come before fmpy's FMI headers (included as system headers).  Only the FMI functions are exported
    (``-fvisibility=hidden``; the FMI headers mark them visible).  Raises :class:`UsageError` with
    the compiler's output if it fails, or if ``target`` needs a cross compiler and ``cc`` is not zig.
    """
    if target not in TARGETS:
        raise UsageError(f"unknown target {target!r}; known: {sorted(TARGETS)}")
    cross = target != host_target()
    command = find_cc("zig" if cc is None and cross else cc)  # only zig cross-compiles
    flags = list(CFLAGS) + ["-shared", "-fvisibility=hidden"]
    if is_zig(command):
        flags += ["-target", TARGETS[target].zig_target]
    elif cross:
        raise UsageError(f"target {target} needs a cross compiler: use --cc zig")
    if TARGETS[target].suffix == ".so":
        flags.append("-fPIC")
    if TARGETS[target].suffix == ".dylib":  # else the install name is the (temporary) output path
        flags.append(f"-Wl,-install_name,@rpath/{Path(out).name}")
    # the standard's headers as system headers: their own warnings (clang: -Wstrict-prototypes) are not ours
    includes = [f"-I{d}" for d in include_dirs] + ["-isystem", str(fmi_headers())]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    libs = ["-lm"] if TARGETS[target].suffix != ".dll" else []
    argv = [*command, *flags, *includes, *[str(s) for s in sources], "-o", str(out), *libs]
    env = dict(os.environ)
    result = subprocess.run(argv, capture_output=True, text=True, env=env)
    if result.returncode != 0 or result.stderr.strip():
        raise UsageError(f"compiling {out.name} for {target} failed or warned:\n{' '.join(argv)}\n"
                         f"{result.stdout}{result.stderr}")
    return out
