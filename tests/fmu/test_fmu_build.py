"""The build pipeline itself: one list of names, entry points, clean interpreter, bundled sources."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from hpdob_fmu.fmus import pythonfmu as build
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES, build_all, bundle_name
from hpdob_fmu.core import fmu_variables
from hpdob_fmu.core.errors import UsageError

ROOT = Path(__file__).resolve().parents[2]


def test_one_list_of_names():
    assert FMU_NAMES == fmu_variables.FMU_NAMES == ("ConventionalDOb", "HPDOb1", "HPDOb2", "ServoPlant",
                                                    "PDController")
    slaves = [p.stem for p in (ROOT / "fmu_src").glob("*.py") if p.stem[0].isupper()]
    assert sorted(slaves) == sorted(FMU_NAMES)  # a capitalised module is a slave, each declared once
    assert [p.name for p in build.runtime_sources()] == ["fmi_states.py", "plumbing.py", "pythonfmu_fixes.py",
                                                         "timing.py"]


def test_build_a_subset_in_the_given_order(tmp_path):
    paths = build_all(tmp_path, ["PDController", "HPDOb1"])
    assert paths == [tmp_path / "PDController.fmu", tmp_path / "HPDOb1.fmu"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["HPDOb1.fmu", "PDController.fmu"]


def test_unknown_name_is_refused(tmp_path):
    with pytest.raises(UsageError, match="unknown FMU name.*'Nope'.*ConventionalDOb"):
        build_all(tmp_path, ["Nope"])


def test_build_leaves_sys_path_and_sys_modules_as_found(tmp_path, open_fmu):
    loaded = open_fmu("HPDOb2")  # a loaded FMU of the same bundle must not disturb, nor be disturbed
    assert loaded.initialize() == 0
    path, modules = list(sys.path), dict(sys.modules)
    build_all(tmp_path, ["HPDOb2"])
    assert sys.path == path
    assert set(sys.modules) - set(modules) == set()
    assert all(sys.modules[name] is module for name, module in modules.items() if name.startswith("_hpdob_fmu_"))
    assert loaded.step(0.0, 1e-4) == 0


def test_build_is_reproducible(tmp_path, fmu_paths):
    again = build_all(tmp_path, ["ServoPlant"])[0]
    first, second = (read_model_description(str(p)) for p in (fmu_paths["ServoPlant"], again))
    assert first.guid == second.guid
    with zipfile.ZipFile(fmu_paths["ServoPlant"]) as a, zipfile.ZipFile(again) as b:
        assert a.namelist() == b.namelist()
        for name in a.namelist():
            if name != "modelDescription.xml":
                assert a.read(name) == b.read(name), name


@pytest.mark.parametrize("name", FMU_NAMES)
def test_bundle_carries_the_core_unchanged(name, fmu_paths):
    bundle = bundle_name(name)
    assert bundle.startswith("_hpdob_fmu_") and bundle.endswith(f"_{name}")
    with zipfile.ZipFile(fmu_paths[name]) as z:
        for source in (ROOT / "hpdob_fmu" / "core").glob("*.py"):
            assert z.read(f"resources/{bundle}/core/{source.name}") == source.read_bytes()
        for source in build.runtime_sources():
            assert z.read(f"resources/{bundle}/{source.name}") == source.read_bytes()
        assert f"resources/{bundle}/__init__.py" in z.namelist()
        assert z.read(f"resources/{bundle}/__init__.py") != (ROOT / "fmu_src" / "__init__.py").read_bytes()
        slave = z.read(f"resources/{bundle}_slave.py").decode()
    assert slave == build.slave_source(name, bundle) and build.PLACEHOLDER not in slave.split('"""')[-1]


def test_slave_importing_anything_but_the_bundle_is_refused(tmp_path, monkeypatch):
    (tmp_path / "HPDOb1.py").write_text("from hpdob_fmu.core import observers\nfrom _hpdob_bundle import plumbing\n")
    monkeypatch.setattr(build, "FMU_SRC", tmp_path)
    with pytest.raises(UsageError, match="may import only the standard library"):
        build.slave_source("HPDOb1", "_hpdob_fmu_x")


@pytest.mark.parametrize("command", [
    pytest.param([sys.executable, str(ROOT / "build_scripts" / "build_fmus.py")], id="build_script"),
    pytest.param([sys.executable, "-m", "hpdob_fmu.fmus.pythonfmu"], id="module"),
])
def test_entry_points_build_into_dest(command, tmp_path):
    result = subprocess.run(command + ["--dest", str(tmp_path / "out"), "ConventionalDOb"], capture_output=True,
                            text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [str(tmp_path / "out" / "ConventionalDOb.fmu")]


def test_hpdob_fmu_build_command(tmp_path):
    try:
        from hpdob_fmu import cli
        cli.make_parser()
    except ImportError as error:
        pytest.skip(f"hpdob-fmu CLI not available yet: {error}")
    result = subprocess.run([sys.executable, "-m", "hpdob_fmu", "build", "--dest", str(tmp_path), "--flavour",
                             "pythonfmu"],
                            capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.glob("*.fmu")) == sorted(f"{n}.fmu" for n in FMU_NAMES)


def test_pythonfmu_exit_bug_is_patched_in_the_linux_binary(fmu_paths):
    import pythonfmu

    binaries = Path(pythonfmu.__file__).parent / "resources" / "binaries"
    original = (binaries / "linux64" / "libpythonfmu-export.so").read_bytes()
    patched = build.patch_exit_bug(original)
    if patched == original:
        pytest.skip("the installed PythonFMU binary is not the 0.7.0 one this patch is made for")
    assert len(patched) == len(original)
    assert sum(a != b for a, b in zip(patched, original)) <= 5  # one jump became a ret
    for name, path in fmu_paths.items():
        with zipfile.ZipFile(path) as z:
            assert z.read(f"binaries/linux64/{name}.so") == patched
            assert z.read(f"binaries/win64/{name}.dll") == (binaries / "win64" / "pythonfmu-export.dll").read_bytes()


def test_other_binaries_are_not_patched():
    other = b"\x7fELF not the PythonFMU 0.7.0 wrapper"
    assert build.patch_exit_bug(other) == other
