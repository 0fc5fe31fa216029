"""The shared-``sys.modules`` hazard: every PythonFMU FMU of a process runs in one interpreter.

An installed or already imported ``hpdob_fmu`` (or ``pythonfmu``) must not be picked up by the
FMUs' code, an FMU of another version must not pick up this one's bundle, and loading an FMU must
not shadow the host's ``hpdob_fmu``."""

import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from fmu_helpers import FMI_OK, TS, Instance, core_observer, recorded_sequence, simulate_all
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES, bundle_name

ROOT = Path(__file__).resolve().parents[2]

FAKE_MODULE = textwrap.dedent("""
    def __getattr__(name):
        if name.startswith("__"):
            raise AttributeError(name)
        raise RuntimeError(f"fake {__name__}.{name} used by an FMU")
""")
FAKE_FILES = ["hpdob_fmu/core/__init__.py", "hpdob_fmu/core/observers.py", "hpdob_fmu/core/fmu_variables.py",
              "hpdob_fmu/core/plant.py", "hpdob_fmu/core/controller.py", "hpdob_fmu/core/errors.py",
              "pythonfmu/__init__.py", "pythonfmu/enums.py", "pythonfmu/fmi2slave.py"]


def _fake_packages(root: Path) -> Path:
    """A poisoned ``hpdob_fmu`` of another version and ``pythonfmu``: using any attribute raises."""
    for name in FAKE_FILES:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(FAKE_MODULE)
    (root / "hpdob_fmu" / "__init__.py").write_text('__version__ = "0.0.0-fake"\n')
    return root


def test_fmus_ignore_an_imported_foreign_hpdob_fmu_and_pythonfmu(fmu_paths, tmp_path):
    plain = simulate_all(sys.executable, fmu_paths, tmp_path)
    poisoned = simulate_all(sys.executable, fmu_paths, tmp_path, fake=_fake_packages(tmp_path / "fake"))
    assert poisoned["untouched"], "loading the FMUs replaced the host's hpdob_fmu/pythonfmu modules"
    assert poisoned["outputs"] == plain["outputs"]
    assert poisoned["bundles"] == plain["bundles"] == sorted(bundle_name(n) for n in FMU_NAMES)
    assert set(plain["outputs"]) == set(FMU_NAMES)
    assert any(np.ptp(plain["outputs"][n]["tau_hat"]) > 0 for n in ("ConventionalDOb", "HPDOb1", "HPDOb2"))


def test_loading_fmus_does_not_shadow_the_host_packages(fmu_paths, tmp_path):
    report = simulate_all(sys.executable, fmu_paths, ROOT)  # cwd = repo root, so the host imports this hpdob_fmu
    assert Path(report["host_hpdob_fmu"]).resolve() == ROOT / "hpdob_fmu" / "core" / "observers.py"
    assert "site-packages" in report["host_pythonfmu"]
    assert report["bundle_files"] and all("site-packages" not in f and str(ROOT) not in f
                                          for f in report["bundle_files"])


@pytest.fixture(scope="module")
def other_version(tmp_path_factory):
    """ConventionalDOb of version 9.9.9 whose core adds 1.0 to tau_hat, built from a copied tree."""
    src = tmp_path_factory.mktemp("other_version")
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(ROOT / "hpdob_fmu", src / "hpdob_fmu", ignore=ignore)
    shutil.copytree(ROOT / "fmu_src", src / "fmu_src", ignore=ignore)
    init = src / "hpdob_fmu" / "__init__.py"
    text, n = re.subn(r'__version__ = "[^"]+"', '__version__ = "9.9.9"', init.read_text())
    assert n == 1
    init.write_text(text)
    observers = src / "hpdob_fmu" / "core" / "observers.py"
    text = observers.read_text()
    line = "tau_hat = z - o.l1 * q - o.l2 * qd  # eq. (8)"
    assert line in text
    observers.write_text(text.replace(line, line.replace("# eq. (8)", "+ 1.0")))
    result = subprocess.run([sys.executable, "-m", "hpdob_fmu.fmus.pythonfmu", "--dest", str(src / "fmus"), "ConventionalDOb"],
                            cwd=src, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    path = src / "fmus" / "ConventionalDOb.fmu"
    return {"ConventionalDOb": (read_model_description(str(path)), extract(str(path), unzipdir=str(src / "x")))}


def test_two_versions_of_an_fmu_in_one_process(other_version, open_fmu):
    seq = recorded_sequence(n=60)
    expected = core_observer("ConventionalDOb", seq)["tau_hat"]
    new = Instance("ConventionalDOb", other_version, "v9")
    try:
        old = open_fmu("ConventionalDOb", "v0")
        for fmu in (old, new):
            assert fmu.initialize() == FMI_OK
        got_old, got_new = [], []
        for k in range(len(seq["q"])):
            for fmu, got in ((old, got_old), (new, got_new)):
                assert fmu.step(k * TS, TS, q=seq["q"][k], qd=seq["qd"][k], u=seq["u"][k]) == FMI_OK
                got.append(fmu.get("tau_hat")[0])
        assert new.description.version == "9.9.9" and old.description.version != "9.9.9"
    finally:
        new.free()
    np.testing.assert_allclose(got_old, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.array(got_new[1:]) - expected[1:], 1.0, rtol=1e-9)
    loaded = {name.split(".")[0] for name in sys.modules if name.startswith("_hpdob_fmu_")}
    assert any(name.startswith("_hpdob_fmu_9_9_9_") for name in loaded)
    assert bundle_name("ConventionalDOb") in loaded
