"""``hpdob-fmu cross-check --dest DIR``: the bundle follows the FMI cross-check rules (FMI-CROSS-CHECK-RULES.md
4.1: sections 9.1.4 files, 9.1.5 layout, appendix B CSV rules), checked here on the written files with the
standard library and with FMPy's own checker of a vendor repository."""

import csv
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from hpdob_fmu import __version__
from hpdob_fmu.core.fmu_variables import FMU_NAMES

RULE_PLATFORMS = {"c-code", "darwin64", "linux32", "linux64", "win32", "win64"}


@pytest.fixture(scope="module")
def bundle(fmu_dir, tmp_path_factory):
    dest = tmp_path_factory.mktemp("cross_check")
    done = subprocess.run([sys.executable, "-m", "hpdob_fmu", "cross-check", "--dest", str(dest), "--fmu-dir",
                           str(fmu_dir)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return dest, [Path(line) for line in done.stdout.split()]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_layout_is_fmi_version_type_platform_tool_version_model(bundle, fmu_dir):
    dest, folders = bundle
    with zipfile.ZipFile(fmu_dir / "HPDOb2.fmu") as fmu:
        platforms = sorted({n.split("/")[1] for n in fmu.namelist() if n.startswith("binaries/")} & RULE_PLATFORMS)
    expected = sorted(dest / "fmus" / "2.0" / "cs" / p / "hpdob-fmu" / __version__ / name
                      for p in platforms for name in FMU_NAMES)
    assert platforms and sorted(folders) == expected
    assert sorted(p for p in dest.rglob("*") if p.is_dir() and len(p.relative_to(dest).parts) == 7) == expected
    for folder in folders:
        name = folder.name
        files = sorted(os.listdir(folder))
        assert files == sorted([f"{name}.fmu", f"{name}_in.csv", f"{name}_ref.csv", f"{name}_ref.opt", "ReadMe.md"])
        assert (folder / f"{name}.fmu").read_bytes() == (fmu_dir / f"{name}.fmu").read_bytes()


def test_csv_files_follow_appendix_b(bundle):
    _, folders = bundle
    for folder in folders:
        name = folder.name
        md = read_model_description(str(folder / f"{name}.fmu"))
        variables = {v.name: v.causality for v in md.modelVariables}
        for suffix, causality in (("_in.csv", "input"), ("_ref.csv", "output")):
            path = folder / f"{name}{suffix}"
            assert path.stat().st_size < 1_000_000  # a CSV file must not be larger than 1 MB
            header_line = path.read_text().splitlines()[0]
            names = header_line.split(",")
            assert all(n.startswith('"') and n.endswith('"') for n in names), header_line  # quoted names
            rows = _rows(path)
            header = rows[0]
            assert header[0] == "time" and all(variables.get(n) == causality for n in header[1:]), header
            assert len(header) - 1 <= 10  # at most 10 reference variables
            values = [[float(cell) for cell in row] for row in rows[1:]]  # unquoted C float literals only
            assert all(len(row) == len(header) and all(math.isfinite(x) for x in row) for row in values)
            times = [row[0] for row in values]
            assert all(b >= a for a, b in zip(times, times[1:]))  # monotonically increasing time
        assert {n for n, c in variables.items() if c == "input"} == set(_rows(folder / f"{name}_in.csv")[0][1:])


def test_ref_opt_gives_the_default_experiment_and_the_reference_spans_it(bundle):
    _, folders = bundle
    for folder in folders:
        name = folder.name
        options = dict(line.split(", ") for line in (folder / f"{name}_ref.opt").read_text().splitlines())
        assert set(options) >= {"StartTime", "StopTime", "StepSize", "RelTol"}
        experiment = read_model_description(str(folder / f"{name}.fmu")).defaultExperiment
        assert float(options["StopTime"]) == float(experiment.stopTime)
        assert float(options["StepSize"]) == float(experiment.stepSize)
        times = [float(row[0]) for row in _rows(folder / f"{name}_ref.csv")[1:]]
        assert times[0] == float(options["StartTime"]) == 0.0
        assert times[-1] == pytest.approx(float(options["StopTime"]), rel=1e-12)


def test_fmpys_vendor_repository_checker_finds_no_problem(bundle):
    from fmpy.cross_check.validate_vendor_repo import validate_test_fmu

    _, folders = bundle
    assert {str(f): validate_test_fmu(str(f)) for f in folders} == {str(f): [] for f in folders}
