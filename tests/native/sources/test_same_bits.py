"""The FMUs' sources give the same bits whoever compiles them, and the five FMUs of one FMI version link
into one C program.

Each cell of the matrix compiles the five entry files ``<Name>_fmu.c`` of an FMI version (as the FMUs
carry them in ``sources/``, each with its own ``FMI<v>_FUNCTION_PREFIX``) together with the C host
``loop_host.c`` into one program, with a compiler line that is not the project's: gcc or clang (zig
cc), ISO C (``-std=c99``) or GNU C (``-std=gnu11``, where GCC fuses ``a * b + c`` by default), ``-O0``,
``-O2`` or ``-O3``, x86_64 as is or with FMA (``-march=haswell``), and aarch64 Linux (zig
cross-compiles, Debian's ``qemu-aarch64`` runs it; every aarch64 has FMA).  No ``-ffp-contract``
flag: the sources must keep the order of operations by themselves.  The program runs the closed loop
(plant with its nonlinear terms, encoder and noise -> three observers -> controller -> plant) and
prints every output of every FMU at every sample; it must equal, bit for bit, the same host loading
the shipped Linux binaries (``hpdob-fmu build --native``) with ``dlopen``.

The default run compiles :data:`SAMPLE` (one FMA cell per compiler and architecture, at ``-O2``); the
whole matrix (:data:`CELLS`, 30 builds per FMI version) runs with ``-m slow`` (``.ci/run`` runs it).
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional

import pytest

from hpdob_fmu.core.fmu_variables import FMU_NAMES, FMUS
from hpdob_fmu.toolchain import fmi_headers, zig_cc

HERE = Path(__file__).resolve().parent
SAMPLES = 1000
"""Samples of the closed loop (0.1 s); 16 outputs each, so 16 000 values compared per build."""

PLANT_REAL = {"coulomb": 0.05, "gravity": 0.3, "periodic_amplitude": 0.1, "periodic_frequency": 5.0,
              "velocity_noise": 0.01}
PLANT_INT = {"encoder_counts": 4096, "seed": 3}
QEMU = ("qemu-aarch64", "-L", "/usr/aarch64-linux-gnu")
"""Runs an aarch64 Linux program here, with Debian's aarch64 glibc (packages qemu-user, libc6-arm64-cross)."""


class Cell(NamedTuple):
    compiler: str  # "gcc" or "zig"
    std: str
    opt: str
    target: str  # "x86_64", "x86_64-fma", "aarch64"

    @property
    def id(self) -> str:
        return f"{self.compiler}-{self.target}-{self.std}-{self.opt}"


CELLS = [Cell(compiler, std, opt, target)
         for compiler, targets in (("gcc", ("x86_64", "x86_64-fma")), ("zig", ("x86_64", "x86_64-fma", "aarch64")))
         for target in targets for std in ("c99", "gnu11") for opt in ("-O0", "-O2", "-O3")]
SAMPLE = [Cell("gcc", "gnu11", "-O2", "x86_64-fma"), Cell("zig", "c99", "-O2", "x86_64-fma"),
          Cell("zig", "gnu11", "-O2", "aarch64")]
"""The default run's share: cells that fuse without the sources' pragmas (GCC in a GNU mode, clang in any
mode, on FMA targets: 12 726 of the 16 000 values differed there with the pragmas removed)."""
VERSIONS = (2, 3)


def _vr(name: str, variable: str) -> int:
    return [v.name for v in FMUS[name].variables].index(variable)


def _outputs(name: str) -> List[str]:
    return [v.name for v in FMUS[name].variables if v.causality == "output"]


def loop_config(tokens: Dict[str, str]) -> str:
    """``loop_config.h``: names, tokens, value references and the plant's parameters, from the declaration."""
    inputs = {"ConventionalDOb": ("q", "qd", "u"), "HPDOb1": ("q", "qd", "u"), "HPDOb2": ("q", "qd", "u"),
              "ServoPlant": ("u", "tau_in", "tau_in"), "PDController": ("q", "qd", "tau_hat")}
    assert FMU_NAMES == tuple(inputs) and _outputs("ServoPlant")[:3] == ["q", "qd", "u_applied"]
    width = max(len(_outputs(n)) for n in FMU_NAMES)

    def row(values) -> str:
        return "{" + ", ".join(str(v) for v in values) + "}"

    return "\n".join([
        "/* Written by tests/native/sources/test_same_bits.py from the declaration. */",
        f"#define N_FMUS {len(FMU_NAMES)}",
        f"#define MAX_OUTPUTS {width}",
        "enum { PLANT = 3, PD = 4, FEEDBACK = 2 }; /* FEEDBACK: the observer whose tau_hat the controller takes */",
        f"#define TS {FMUS['HPDOb2'].step_size!r}",
        "static const char *const FMU_NAMES[N_FMUS] = " + row(f'"{n}"' for n in FMU_NAMES) + ";",
        "static const char *const FMU_TOKENS[N_FMUS] = " + row(f'"{tokens[n]}"' for n in FMU_NAMES) + ";",
        "static const unsigned VR_IN[N_FMUS][3] = " + row(row(_vr(n, v) for v in inputs[n]) for n in FMU_NAMES) + ";",
        "static const unsigned N_OUT[N_FMUS] = " + row(len(_outputs(n)) for n in FMU_NAMES) + ";",
        "static const unsigned VR_OUT[N_FMUS][MAX_OUTPUTS] = "
        + row(row(_vr(n, v) for v in _outputs(n)) for n in FMU_NAMES) + ";",
        "static const unsigned PLANT_REAL_VR[] = " + row(_vr("ServoPlant", v) for v in PLANT_REAL) + ";",
        "static const double PLANT_REAL[] = " + row(repr(x) for x in PLANT_REAL.values()) + ";",
        "static const unsigned PLANT_INT_VR[2] = " + row(_vr("ServoPlant", v) for v in PLANT_INT) + ";",
        "static const int PLANT_INT[2] = " + row(PLANT_INT.values()) + ";",
        "",
    ])


class Loop(NamedTuple):
    """One FMI version: the unpacked FMUs, the config folder, the shipped binaries' output."""

    version: int
    unpacked: Dict[str, Path]
    config: Path
    reference: str


def _run(argv, **kwargs) -> subprocess.CompletedProcess:
    result = subprocess.run([str(a) for a in argv], capture_output=True, text=True, **kwargs)
    assert result.returncode == 0 and not result.stderr.strip(), (argv, result.stdout[-2000:], result.stderr[-4000:])
    return result


@pytest.fixture(scope="module")
def loops(native_paths, tmp_path_factory) -> Dict[int, Loop]:
    if shutil.which("cc") is None:
        pytest.skip("no system C compiler 'cc' on PATH")
    loops = {}
    for version in VERSIONS:
        root = tmp_path_factory.mktemp(f"same_bits{version}")
        unpacked, tokens = {}, {}
        shipped = root / "shipped"
        shipped.mkdir()
        for name in FMU_NAMES:
            with zipfile.ZipFile(native_paths[version][name]) as fmu:
                fmu.extractall(root / name)
            text = (root / name / "modelDescription.xml").read_text()
            key = "guid" if version == 2 else "instantiationToken"
            tokens[name] = text.split(f'{key}="', 1)[1].split('"', 1)[0]
            unpacked[name] = root / name
            (binary,) = (root / name / "binaries").glob(f"*linux*/{name}.so")
            shutil.copy(binary, shipped / binary.name)
        (root / "loop_config.h").write_text(loop_config(tokens))
        host = root / "loaded_host"
        _run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", f"-DHOST_FMI={version}", "-I", root, "-isystem",
              fmi_headers(), HERE / "loop_host.c", "-o", host, "-ldl"])
        reference = _run([host, shipped, SAMPLES]).stdout
        assert len(reference.splitlines()) == SAMPLES
        loops[version] = Loop(version, unpacked, root, reference)
    return loops


def _compiler(cell: Cell) -> List[str]:
    if cell.compiler == "gcc":
        return ["gcc"]
    zig = zig_cc()
    if zig is None:
        pytest.skip("zig cc needs the ziglang package (part of the test extra)")
    return zig + ["-target", "aarch64-linux-gnu" if cell.target == "aarch64" else "x86_64-linux-gnu"]


def build(loop: Loop, cell: Cell, folder: Path) -> Path:
    """The linked program of ``cell``: one compiler line, the five entry files each with its own prefix."""
    folder.mkdir(parents=True, exist_ok=True)
    units = []
    for name in FMU_NAMES:  # the prefix macro of the FMI standard, set before the FMU's entry file
        unit = folder / f"{name}_prefixed.c"
        entry = loop.unpacked[name] / "sources" / f"{name}_fmu.c"
        unit.write_text(f"#define FMI{loop.version}_FUNCTION_PREFIX {name}_\n#include \"{entry}\"\n")
        units.append(unit)
    program = folder / "loop_host"
    march = ["-march=haswell"] if cell.target == "x86_64-fma" else []
    compile_line = [*_compiler(cell), f"-std={cell.std}", cell.opt, *march, f"-DHOST_FMI={loop.version}",
                    "-DHOST_LINKED", "-I", loop.config, "-isystem", fmi_headers(), HERE / "loop_host.c", *units]
    if cell.compiler != "zig":
        _run([*compile_line, "-o", program, "-lm"])
        return program
    # zig links a debug build (-O0) with its own compiler-rt, which defines sin, cos, exp, log and sqrt
    # (musl's algorithms) and so replaces the C library's libm: its sin differs from glibc's by one ulp
    # for some arguments.  The objects are compiled at the cell's level (without the UBSan checks zig adds
    # at -O0, whose runtime only its debug link has); the link, at -O2, takes libm's.
    _run([*compile_line, "-fno-sanitize=undefined", "-c"], cwd=folder)
    _run([*_compiler(cell), "-O2", *sorted(folder.glob("*.o")), "-o", program, "-lm"])
    return program


def run(cell: Cell, program: Path) -> str:
    prefix: tuple = ()
    if cell.target == "aarch64":
        if shutil.which(QEMU[0]) is None or not Path(QEMU[2]).is_dir():
            pytest.skip("running aarch64 Linux programs needs qemu-aarch64 and an aarch64 glibc "
                        "(apt-get install qemu-user libc6-arm64-cross)")
        prefix = QEMU
    return _run([*prefix, program, SAMPLES]).stdout


def differences(reference: str, got: str) -> int:
    """How many of the printed values differ (a missing line counts all its values)."""
    expected, lines = reference.splitlines(), got.splitlines()
    count = sum(a != b for e, g in zip(expected, lines) for a, b in zip(e.split(), g.split()))
    return count + sum(len(e.split()) for e in expected[len(lines):])


def check_cells(loops: Dict[int, Loop], cells: List[Cell], tmp_path: Path) -> None:
    jobs = [(loops[v], c) for v in VERSIONS for c in cells]

    def one(job) -> Optional[str]:
        loop, cell = job
        program = build(loop, cell, tmp_path / f"fmi{loop.version}-{cell.id}")
        n = differences(loop.reference, run(cell, program))
        total = len(loop.reference.split())
        return f"FMI {loop.version}.0 {cell.id}: {n} of {total} values differ" if n else None

    with ThreadPoolExecutor(max_workers=2) as pool:  # the compiles and the qemu runs are separate processes
        failures = [f for f in pool.map(one, jobs) if f]
    assert failures == []


def test_the_reference_loop_moves_every_output(loops):
    """The closed loop is not trivial: every output moves (but the controller's reference, which holds
    its set point over the first 0.1 s: regulation)."""
    for loop in loops.values():
        columns = list(zip(*(line.split() for line in loop.reference.splitlines())))
        assert len(columns) == sum(len(_outputs(n)) for n in FMU_NAMES) == 16
        assert [i for i, column in enumerate(columns) if len(set(column)) < 10] == [14, 15]  # q_ref, qd_ref


@pytest.mark.parametrize("cell", SAMPLE, ids=[c.id for c in SAMPLE])
def test_a_sample_of_builds_gives_the_shipped_bits(loops, tmp_path, cell):
    check_cells(loops, [cell], tmp_path)


@pytest.mark.slow
def test_every_build_of_the_matrix_gives_the_shipped_bits(loops, tmp_path):
    check_cells(loops, CELLS, tmp_path)


@pytest.mark.slow
def test_the_shipped_aarch64_linux_binaries_give_the_shipped_x86_64_bits(loops, tmp_path):
    """``hpdob-fmu build --native --fmi-version 3 --platforms linux-arm64``: its ``binaries/aarch64-linux``
    libraries, loaded by the same host compiled for aarch64 and run under qemu, print the x86_64 bits."""
    from hpdob_fmu.fmus.native.fmu import build_native

    cell = Cell("zig", "c99", "-O2", "aarch64")
    dest, shipped = tmp_path / "fmus", tmp_path / "aarch64"
    shipped.mkdir()
    for fmu in build_native(dest, fmi_version=3, targets=["x86_64-linux-gnu", "aarch64-linux-gnu"]):
        with zipfile.ZipFile(fmu) as archive:
            (member,) = [m for m in archive.namelist() if m.startswith("binaries/aarch64-linux/")]
            (shipped / Path(member).name).write_bytes(archive.read(member))
    host = tmp_path / "loaded_host"
    _run([*_compiler(cell), "-std=c99", "-O2", "-DHOST_FMI=3", "-I", loops[3].config, "-isystem", fmi_headers(),
          HERE / "loop_host.c", "-o", host, "-ldl"])
    assert differences(loops[3].reference, run_loaded(host, shipped)) == 0


def run_loaded(host: Path, binaries: Path) -> str:
    if shutil.which(QEMU[0]) is None or not Path(QEMU[2]).is_dir():
        pytest.skip("needs qemu-aarch64 and an aarch64 glibc (apt-get install qemu-user libc6-arm64-cross)")
    return _run([*QEMU, host, binaries, SAMPLES]).stdout
