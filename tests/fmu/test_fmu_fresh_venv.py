"""Fresh virtual environments.  Self-contained runtime (docs/design.md section 5, item 5): every FMU
runs in a fresh virtual environment that has fmpy but neither this package, nor scipy, nor pythonfmu,
and gives the same outputs.  Installed package: a wheel of this checkout (``pip install .``, not
editable) carries everything ``hpdob-fmu build`` needs."""

import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmu_helpers import simulate_all
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES

ROOT = Path(__file__).resolve().parents[2]

NETWORK_TROUBLE = ("NewConnectionError", "Max retries exceeded", "Temporary failure in name resolution",
                   "No matching distribution found", "Could not fetch URL", "ProxyError", "Network is unreachable",
                   "Connection refused", "timed out")


@pytest.fixture(scope="session")
def fresh_python(tmp_path_factory):
    """Python of a new venv with only fmpy (same version as here) installed from the registry."""
    root = tmp_path_factory.mktemp("fresh_venv") / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(root)
    python = root / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")
    result = subprocess.run(
        [str(python), "-m", "pip", "install", "--disable-pip-version-check", "--no-input", "-q",
         f"fmpy=={fmpy.__version__}"], capture_output=True, text=True, timeout=900)
    if result.returncode != 0:
        if any(marker in result.stderr for marker in NETWORK_TROUBLE):
            pytest.skip(f"pip cannot reach the package registry to install fmpy: {result.stderr.strip()[-300:]}")
        pytest.fail(f"pip install fmpy failed:\n{result.stderr[-2000:]}")
    return python


def test_fmus_run_without_this_package_scipy_or_pythonfmu(fresh_python, fmu_paths, tmp_path):
    fresh = simulate_all(fresh_python, fmu_paths, tmp_path, isolated=True)
    here = simulate_all(sys.executable, fmu_paths, tmp_path)
    absent = {"hpdob_fmu": False, "scipy": False, "pythonfmu": False}
    assert fresh["importable_before"] == absent
    assert fresh["importable_after"] == absent  # the FMUs bring their own, privately
    assert here["importable_before"]["scipy"] and here["importable_before"]["pythonfmu"]
    assert set(fresh["outputs"]) == set(FMU_NAMES)
    assert fresh["outputs"] == here["outputs"]


def _pip(python: Path, *args: str, cwd: Path) -> None:
    result = subprocess.run([str(python), "-m", "pip", "--disable-pip-version-check", "--no-input", *args],
                            capture_output=True, text=True, timeout=900, cwd=cwd)
    if result.returncode != 0:
        if any(marker in result.stderr for marker in NETWORK_TROUBLE):
            pytest.skip(f"pip cannot reach the package registry: {result.stderr.strip()[-300:]}")
        pytest.fail(f"pip {' '.join(args)} failed:\n{result.stderr[-2000:]}")


def test_wheel_install_builds_the_five_fmus_from_another_folder(tmp_path, fmu_paths):
    """``pip install .`` (a wheel, not editable) into a new venv, then ``hpdob-fmu build --dest DIR``
    run from an unrelated folder writes the five FMUs, which validate and are the FMUs of this
    checkout (same GUID: the GUID hashes every bundled source); ``--native`` builds the five native
    FMUs from the C sources the wheel carries.  Files in subfolders of
    ``fmu_src/`` (a C flavour's sources, say) are carried too, with no packaging change.

    To stay fast, the new venv gets the package with ``--no-deps`` and finds its dependencies
    (fmpy, pythonfmu, numpy, ...) in this interpreter's site-packages through a ``.pth`` line,
    which adds that folder to ``sys.path`` after the venv's own but runs none of its ``.pth``
    files, so this checkout's editable install stays invisible there (the test checks where
    ``hpdob_fmu`` and its FMU sources are imported from).  The checkout is copied first, so that
    building the wheel writes nothing into it."""
    source = tmp_path / "source"
    anywhere = shutil.ignore_patterns("__pycache__", "*.egg-info", ".pytest_cache", ".hypothesis")
    top_level = {".git", ".venv", "build", "dist", "fmus", "out", "report"}  # outputs of the quick start

    inside = {tmp_path, *tmp_path.parents}  # a --basetemp inside the checkout is not copied into itself

    def ignore(folder, names):
        ours = {n for n in names if Path(folder, n) in inside}
        return set(anywhere(folder, names)) | ours | (top_level & set(names) if Path(folder) == ROOT else set())

    shutil.copytree(ROOT, source, ignore=ignore)
    nested = Path("fmu_src", "native", "include", "probe_for_the_wheel_test.h")
    (source / nested).parent.mkdir(parents=True, exist_ok=True)
    (source / nested).write_text("/* a file in a subfolder of fmu_src */\n")
    root = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(root)
    python = root / "bin" / "python"
    purelib = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  capture_output=True, text=True, check=True).stdout.strip())
    (purelib / "zz_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _pip(python, "install", "-q", "--no-deps", str(source), cwd=tmp_path)
    shutil.rmtree(source)  # nothing may still read the checkout copy
    assert (purelib / "hpdob_fmu" / nested).read_text() == "/* a file in a subfolder of fmu_src */\n"

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    where = subprocess.run(
        [str(python), "-c", "import hpdob_fmu, hpdob_fmu.fmus.pythonfmu as b; print(hpdob_fmu.__file__); print(b.FMU_SRC)"],
        capture_output=True, text=True, cwd=elsewhere, check=True).stdout.split()
    assert all(Path(p).is_relative_to(purelib / "hpdob_fmu") for p in where), where
    result = subprocess.run([str(root / "bin" / "hpdob-fmu"), "build", "--dest", "out", "--flavour",
                             "pythonfmu"], capture_output=True,
                            text=True, cwd=elsewhere, timeout=600)
    assert result.returncode == 0, result.stderr
    built = {name: elsewhere / "out" / f"{name}.fmu" for name in FMU_NAMES}
    assert sorted(p.name for p in (elsewhere / "out").iterdir()) == sorted(p.name for p in built.values())
    for name, path in built.items():
        assert validate_fmu(str(path)) == [], name
        assert read_model_description(str(path)).guid == read_model_description(str(fmu_paths[name])).guid, name
    native = subprocess.run([str(root / "bin" / "hpdob-fmu"), "build", "--dest", "native", "--native"],
                            capture_output=True, text=True, cwd=elsewhere, timeout=600)
    assert native.returncode == 0, native.stderr
    assert sorted(p.name for p in (elsewhere / "native").iterdir()) == sorted(p.name for p in built.values())
    for name in FMU_NAMES:
        assert validate_fmu(str(elsewhere / "native" / f"{name}.fmu")) == [], name
