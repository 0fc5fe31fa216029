"""No command leaves anything in the temporary folder, whether it succeeds or fails, and the systems
run from any folder.

Each command runs as a user runs it (a subprocess) with ``TMPDIR`` pointing at a fresh folder, which
is listed after the run: an ``.ssp`` is unpacked there, fmpy extracts each FMU there, a failed load
left its copy there.  The compiled master kernel is a cache kept there on purpose and is allowed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import MODELS
from hpdob_fmu.loop.configurations import BY_KEY
from hpdob_fmu.cosim.ssd_writer import ssd_text

KERNEL_CACHE = "hpdob-fmu-kernel-"


def _run(tmpdir: Path, cwd: Path, *args) -> subprocess.CompletedProcess:
    env = dict(os.environ, TMPDIR=str(tmpdir))
    return subprocess.run([sys.executable, "-m", "hpdob_fmu", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


def _left(tmpdir: Path) -> list:
    return sorted(p.name for p in tmpdir.iterdir() if not p.name.startswith(KERNEL_CACHE))


@pytest.fixture(scope="module")
def ssp(fmu_dir, tmp_path_factory) -> Path:
    """The PD loop as an SSP package: the system file at its root, the FMUs in resources/."""
    path = tmp_path_factory.mktemp("ssp") / "pd.ssp"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("SystemStructure.ssd", ssd_text(BY_KEY["pd"], "resources"))
        for name in ("ServoPlant", "PDController"):
            archive.write(fmu_dir / f"{name}.fmu", f"resources/{name}.fmu")
    return path


@pytest.fixture(scope="module")
def no_binaries(fmu_dir, tmp_path_factory) -> Path:
    """An FMU without its binaries/ folder."""
    path = tmp_path_factory.mktemp("nobin") / "HPDOb1.fmu"
    with zipfile.ZipFile(fmu_dir / "HPDOb1.fmu") as source, zipfile.ZipFile(path, "w") as target:
        for item in source.infolist():
            if not item.filename.startswith("binaries/"):
                target.writestr(item, source.read(item))
    return path


CASES = {
    "simulate-ssd": (0, lambda f: ["simulate", MODELS / "pd.ssd", "--fmu-dir", f["fmus"], "--stop-time", "0.01",
                                   "--no-progress", "--output-file", "out.csv"]),
    "simulate-ssd-fails": (1, lambda f: ["simulate", MODELS / "pd.ssd", "--fmu-dir", f["fmus"], "--no-progress",
                                         "--stop-time", "0.01", "--start-values", "plant.step_load", "1e308",
                                         "plant.step_time", "0.001", "--output-file", "out.csv"]),
    "simulate-ssp": (0, lambda f: ["simulate", f["ssp"], "--stop-time", "0.01", "--no-progress",
                                   "--output-file", "out.csv", "--plot", "out.png"]),
    "simulate-ssp-fails": (1, lambda f: ["simulate", f["ssp"], "--stop-time", "0.01", "--no-progress",
                                         "--start-values", "plant.J", "-1", "--output-file", "out.csv"]),
    "check": (0, lambda f: ["check", f["fmus"] / "HPDOb1.fmu"]),
    "check-without-binaries": (1, lambda f: ["check", f["no_binaries"]]),
    "paper-without-the-fmus": (1, lambda f: ["paper", "--dest", "report", "--fmu-dir", "nowhere", "--no-plane"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_nothing_is_left_in_the_temporary_folder(case, tmp_path, fmu_dir, ssp, no_binaries):
    tmpdir, cwd = tmp_path / "tmp", tmp_path / "work"
    tmpdir.mkdir()
    cwd.mkdir()
    code, arguments = CASES[case]
    done = _run(tmpdir, cwd, *arguments({"fmus": fmu_dir, "ssp": ssp, "no_binaries": no_binaries}))
    assert done.returncode == code, done.stderr
    assert _left(tmpdir) == []
    if case.startswith("paper"):
        assert not (cwd / "report").exists()  # nothing written before the FMUs were found
        assert "hpdob-fmu build --dest nowhere" in done.stderr


def test_a_system_file_runs_from_any_folder(tmp_path, fmu_dir):
    """The sources are resolved against the system file; without the FMUs, the hint names both ways."""
    models, elsewhere = tmp_path / "repo" / "models", tmp_path / "elsewhere"
    models.mkdir(parents=True)
    elsewhere.mkdir()
    shutil.copy(MODELS / "pd.ssd", models)
    missing = _run(tmp_path, elsewhere, "simulate", models / "pd.ssd", "--stop-time", "0.01", "--no-progress")
    assert missing.returncode == 1
    assert "--fmu-dir" in missing.stderr and "hpdob-fmu build --dest" in missing.stderr
    shutil.copytree(fmu_dir, tmp_path / "repo" / "fmus")  # where the file points: ../fmus
    done = _run(tmp_path, elsewhere, "simulate", models / "pd.ssd", "--stop-time", "0.01", "--no-progress",
                "--output-file", "out.csv")
    assert done.returncode == 0, done.stderr
    assert (elsewhere / "out.csv").is_file()
