"""The native build: ``hpdob-fmu build --native [--fmi-version 3]`` writes five FMUs that fmpy
validates with zero problems, that carry their C sources and documentation, and whose binaries
export the FMI functions only."""

import subprocess
import sys
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from native_helpers import VERSIONS
from hpdob_fmu.core.errors import UsageError
from hpdob_fmu.core.fmu_variables import FMU_NAMES
from hpdob_fmu import toolchain
from hpdob_fmu.fmus.native.fmu import build_native

CASES = [(v, n) for v in VERSIONS for n in FMU_NAMES]
IDS = [f"fmi{v}-{n}" for v, n in CASES]


@pytest.mark.parametrize("version,name", CASES, ids=IDS)
def test_fmpy_validate_finds_no_problem(native_paths, version, name):
    assert validate_fmu(str(native_paths[version][name])) == []


@pytest.mark.parametrize("version,name", CASES, ids=IDS)
def test_fmu_carries_sources_documentation_and_one_binary(native_paths, version, name):
    with zipfile.ZipFile(native_paths[version][name]) as fmu:
        names = set(fmu.namelist())
        page = fmu.read("documentation/index.html").decode()
    sources = {n[len("sources/"):] for n in names if n.startswith("sources/")}
    assert {"hpdob_instance.c", f"hpdob_fmi{version}.c", f"{name}.c", "hpdob_variables.h", "hpdob_timing.h",
            "hpdob_observers.c", "hpdob_plant.c"} <= sources
    assert f"hpdob_fmi{5 - version}.c" not in sources
    platform = "linux64" if version == 2 else "x86_64-linux"
    assert [n for n in names if n.startswith("binaries/")] == [f"binaries/{platform}/{name}.so"]
    assert "native" in page and "PythonFMU" not in page and "Error" in page
    md = read_model_description(str(native_paths[version][name]))
    listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert sorted(listed) == sorted(s for s in sources if s.endswith(".c"))
    if version == 3:
        assert "buildDescription.xml" in sources


@pytest.mark.parametrize("version", VERSIONS)
def test_binary_exports_fmi_functions_only(native_paths, version):
    binary = zipfile.ZipFile(native_paths[version]["HPDOb1"])
    platform = "linux64" if version == 2 else "x86_64-linux"
    symbols = _exported_functions(binary.read(f"binaries/{platform}/HPDOb1.so"))
    assert symbols and all(s.startswith(f"fmi{version}") for s in symbols), sorted(symbols)[:10]
    assert {f"fmi{version}DoStep", f"fmi{version}FreeInstance", f"fmi{version}SerializeFMU"
            + ("state" if version == 2 else "State")} <= symbols


def _exported_functions(binary: bytes) -> set:
    lief = pytest.importorskip("lief")
    parsed = lief.parse(list(binary))
    return {s.name for s in parsed.exported_functions}


def test_cli_builds_both_versions(tmp_path):
    for version in VERSIONS:
        out = tmp_path / f"fmi{version}"
        result = subprocess.run([sys.executable, "-m", "hpdob_fmu", "build", "--dest", str(out), "--native",
                                 "--fmi-version", str(version), "HPDOb2"], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        assert result.stdout.split() == [str(out / "HPDOb2.fmu")]
        assert read_model_description(str(out / "HPDOb2.fmu")).fmiVersion == f"{version}.0"


def test_cli_refuses_fmi3_without_native(tmp_path):
    result = subprocess.run([sys.executable, "-m", "hpdob_fmu", "build", "--dest", str(tmp_path), "--fmi-version",
                             "3"], capture_output=True, text=True)
    assert result.returncode != 0 and "--native" in result.stderr


def test_compiler_choice_is_explicit(monkeypatch):
    assert toolchain.find_cc("system") == [toolchain.shutil.which("cc")]
    if toolchain.zig_cc() is not None:
        assert toolchain.find_cc("zig")[-3:] == ["-m", "ziglang", "cc"]
    monkeypatch.setattr(toolchain.shutil, "which", lambda name: None)
    with pytest.raises(UsageError, match="no C compiler 'cc'"):
        toolchain.find_cc("system")
    zig = toolchain.zig_cc()
    if zig is not None:  # no system compiler: zig is the default
        assert toolchain.find_cc(None) == zig


def test_cross_target_needs_zig(tmp_path):
    monkeypatch_targets = dict(toolchain.TARGETS)
    monkeypatch_targets["x86_64-windows-gnu"] = toolchain.Target("win64", "x86_64-windows", ".dll", "x86_64-windows-gnu")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(toolchain, "TARGETS", monkeypatch_targets)
        with pytest.raises(UsageError, match="cross compiler"):
            toolchain.compile_binary([], "x86_64-windows-gnu", tmp_path / "x.dll", cc="system")


def test_zig_cc_builds_warning_free_and_gives_the_same_bits(tmp_path, native_paths):
    if toolchain.zig_cc() is None:
        pytest.skip("ziglang not installed")
    from fmpy import simulate_fmu
    import numpy as np

    build_native(tmp_path, ["HPDOb2"], fmi_version=2, cc="zig")  # raises on any warning
    kwargs = dict(stop_time=0.02, output_interval=1e-4, start_values={"u": 0.7, "q": 0.2, "qd": -0.4})
    a = simulate_fmu(str(tmp_path / "HPDOb2.fmu"), **kwargs)
    b = simulate_fmu(str(native_paths[2]["HPDOb2"]), **kwargs)
    assert a.tobytes() == b.tobytes() and np.ptp(b["tau_hat"]) > 0


def test_unknown_name_and_version_are_refused(tmp_path):
    with pytest.raises(UsageError, match="unknown FMU"):
        build_native(tmp_path, ["Nope"])
    with pytest.raises(UsageError, match="fmi-version"):
        build_native(tmp_path, fmi_version=4)


def test_cli_cc_flag_selects_the_compiler(tmp_path):
    ok = subprocess.run([sys.executable, "-m", "hpdob_fmu", "build", "--dest", str(tmp_path), "--native", "--cc",
                         "system", "PDController"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run([sys.executable, "-m", "hpdob_fmu", "build", "--dest", str(tmp_path / "x"), "--native",
                          "--cc", "no-such-compiler-here", "PDController"], capture_output=True, text=True)
    assert bad.returncode != 0 and "'no-such-compiler-here' not found on PATH" in bad.stderr
