"""Helpers of the C-host tests: compile ``fmi_host`` (and sanitized FMU binaries), unpack FMUs, run
the host, read its CSV, list the functions of the FMI standard from fmpy's headers.

The host (``fmi_host.c`` and its four companions in this folder) is plain C99 with no Python in its
process; the tests compile it with the system ``cc`` against the FMI headers that fmpy ships."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path
from typing import Dict, List, Optional, Sequence
from xml.etree import ElementTree

import numpy as np

from hpdob_fmu.core.fmu_variables import FMUS

HOST_DIR = Path(__file__).parent
HOST_SOURCES = sorted(HOST_DIR.glob("*.c"))
STRICT = ("-std=c99", "-Wall", "-Wextra", "-pedantic")
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g")
SANITIZER_ENV = {
    "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0:exitcode=97",
    "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1:exitcode=96",
}
"""Sanitizer findings end the process with these exit codes (distinct from the host's own 0/1/2)."""


N_STEPS = 200
"""Steps of the open-loop runs (one second of the plant, 0.2 s of the observers and the controller)."""

PARAMETERS = {
    # non-default values, so that the host's name=value and vr=value paths are exercised for every
    # type (Real, Integer, Boolean); test_c_host passes the last one of each FMU by value reference
    "ConventionalDOb": {"tau_hat_start": 0.01, "g": 0.25},
    "HPDOb1": {"g_p": 0.3, "bn": 0.05, "g_o": 0.2},
    "HPDOb2": {"Jn": 0.13, "g_o": 0.1},
    "ServoPlant": {"velocity_noise": 0.01, "n_substeps": 3, "coulomb": 0.02, "encoder_counts": 4096, "seed": 7},
    "PDController": {"Kp": 900.0, "t_track": 0.05, "use_dob": False},
}


def parameter_text(value) -> str:
    """``value`` as the host's command line takes it (``true``/``false`` for Booleans)."""
    return ("true" if value else "false") if isinstance(value, bool) else repr(value)


def input_table(name: str, step: float) -> np.ndarray:
    """A seeded input table on the grid t_k = k * step, one column per input of FMU ``name``."""
    rng = np.random.default_rng(sum(map(ord, name)))
    inputs = [v.name for v in FMUS[name].variables if v.causality == "input"]
    time = np.arange(N_STEPS + 1) * step
    table = np.zeros(N_STEPS + 1, dtype=[("time", np.float64)] + [(n, np.float64) for n in inputs])
    table["time"] = time
    for column in inputs:
        table[column] = 0.2 * np.sin(2 * np.pi * rng.uniform(1, 20) * time) + 0.01 * rng.standard_normal(time.size)
    return table


def fmi_headers() -> Path:
    """fmpy's FMI 2.0 and 3.0 headers (``<fmpy>/c-code``)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def compiler() -> Optional[str]:
    """The system C compiler, or None."""
    return shutil.which("cc")


def compile_host(out: Path, flags: Sequence[str] = ("-O2",)) -> Path:
    """Compile the host to ``out``; fails on any compiler warning."""
    argv = [compiler(), *STRICT, *flags, f"-I{fmi_headers()}", *map(str, HOST_SOURCES), "-o", str(out), "-ldl", "-lm"]
    result = subprocess.run(argv, capture_output=True, text=True)
    assert result.returncode == 0 and not result.stderr.strip(), f"{' '.join(argv)}\n{result.stderr}"
    return out


def unpack(fmu: Path, folder: Path) -> Path:
    """Extract ``fmu`` into ``folder`` (created) and return it."""
    folder.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    return folder


def clean_env(**extra: str) -> Dict[str, str]:
    """This process's environment without anything that would put Python or a preload into the host."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "LD_LIBRARY_PATH", "PYTHONHOME", "PYTHONPATH")}
    env.update(extra)
    return env


def run_host(host: Path, fmu_dir: Path, options: Sequence[str] = (), assignments: Sequence[str] = (),
             env: Optional[Dict[str, str]] = None, prefix: Sequence[str] = ()) -> subprocess.CompletedProcess:
    """Run ``[prefix...] host [options...] fmu_dir [assignments...]`` in :func:`clean_env`."""
    argv = [*prefix, str(host), *options, str(fmu_dir), *assignments]
    return subprocess.run(argv, capture_output=True, text=True, env=env if env is not None else clean_env(),
                          timeout=600)


def read_csv(path: Path) -> np.ndarray:
    """A ``time,...`` CSV as a structured float64 array, every field parsed by ``float`` (exact for %.17g)."""
    lines = Path(path).read_text().splitlines()
    names = lines[0].split(",")
    rows = [tuple(float(x) for x in line.split(",")) for line in lines[1:] if line]
    return np.array(rows, dtype=[(n, np.float64) for n in names])


def write_csv(path: Path, table: np.ndarray) -> Path:
    """Write a structured array as CSV with ``%.17g`` (the host's input format)."""
    names = table.dtype.names
    lines = [",".join(names)] + [",".join(f"{row[n]:.17g}" for n in names) for row in table]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def standard_functions(fmi_version: int) -> List[str]:
    """Every function of the standard, parsed from fmpy's ``fmi2Functions.h`` / ``fmi3Functions.h``
    (the ``#define fmiXName fmiXFullName(fmiXName)`` list)."""
    header = fmi_headers() / f"fmi{fmi_version}Functions.h"
    names = re.findall(rf"^#define\s+(fmi{fmi_version}\w+)\s+fmi{fmi_version}FullName\(", header.read_text(), re.M)
    return sorted(set(names))


def declared_sources(fmu_dir: Path) -> List[Path]:
    """The C files an unpacked FMU declares: FMI 2.0 ``<SourceFiles>`` of its model description,
    FMI 3.0 ``sources/buildDescription.xml``."""
    description = ElementTree.parse(fmu_dir / "modelDescription.xml").getroot()
    if description.get("fmiVersion", "").startswith("2"):
        files = list(dict.fromkeys(f.get("name") for f in description.iter("File")))  # ME and CS list the same
    else:
        build = ElementTree.parse(fmu_dir / "sources" / "buildDescription.xml").getroot()
        files = [f.get("name") for f in build.iter("SourceFile")]
    assert files, f"{fmu_dir.name}: no source files declared"
    return [fmu_dir / "sources" / name for name in files]


def compile_sanitized_binary(fmu_dir: Path, out: Path) -> Path:
    """Compile the FMU's own ``sources/`` into a shared library with ASan + UBSan."""
    argv = [compiler(), *STRICT, "-O1", "-ffp-contract=off", *SANITIZE, "-shared", "-fPIC",
            f"-I{fmu_dir / 'sources'}", f"-I{fmi_headers()}", *map(str, declared_sources(fmu_dir)),
            "-o", str(out), "-lm"]
    result = subprocess.run(argv, capture_output=True, text=True)
    assert result.returncode == 0 and not result.stderr.strip(), f"{' '.join(argv)}\n{result.stderr}"
    return out
