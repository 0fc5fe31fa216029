"""Self-contained runtime (docs/design.md section 5, item 5): every FMU runs in a fresh virtual environment that
has fmpy but neither this package, nor scipy, nor pythonfmu, and gives the same outputs."""

import subprocess
import sys
import venv

import fmpy
import pytest

from fmu_helpers import simulate_all
from hpdob_fmu.build import FMU_NAMES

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
