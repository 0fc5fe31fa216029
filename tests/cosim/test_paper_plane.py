"""The paper report's reference plane (hpdob_fmu.paper.plane): the committed sweep files, a small plane
co-simulated on native FMUs through ``make_paper``, and the report without a C compiler.

Which cells are unstable is known from the critical ratios of docs/paper.md's analysis at the two
gains used here (DOb: 19.8 at g = 0.1, 3.99 at 0.5; HPDOb1: 10.5 / 2.5; HPDOb2: 7.22 / 1.92), so at
``Jn/J = 7`` only the gain 0.5 is unstable, for every observer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hpdob_fmu.core.errors import UsageError
from hpdob_fmu.fmus.native.fmu import build_native
from hpdob_fmu.paper import plane
from hpdob_fmu.paper.report import make_paper
from hpdob_fmu.sweep import maps, table

MODELS = Path(__file__).resolve().parents[2] / "models" / "sweeps"


@pytest.mark.parametrize("name", list(plane.SWEEPS))
def test_committed_sweep_files_equal_generated(name):
    assert (MODELS / f"{name}.toml").read_text() == plane.sweep_text(name), (
        f"models/sweeps/{name}.toml is stale: run python build_scripts/write_sweeps.py")


def test_paper_report_has_the_plane(tmp_path_factory, monkeypatch):
    native = tmp_path_factory.mktemp("native2")
    build_native(native, fmi_version=2)
    monkeypatch.setattr(plane, "GAINS", (0.1, 0.5, 2))
    monkeypatch.setattr(plane, "RATIOS", (1.0, 7.0, 2))
    dest = tmp_path_factory.mktemp("paper_plane")
    lines = []
    out = make_paper(dest, stop_time=0.3, fmu_dir=native, log=lines.append, plane_workers=0)
    figure = dest / "fig7_plane.png"
    assert figure in out.files and figure.read_bytes()[:4] == b"\x89PNG"
    assert not (dest / "sweeps" / "fmus_native").exists()  # the given native FMUs were used
    report = out.report.read_text()
    for label in ("conventional DOb", "HPDOb1", "HPDOb2"):
        assert f"| {label} | 4 | 3 | 1 | 0 | 0 | 100.0 % |" in report
    assert "(12 cells, native2 FMUs" in report and "![fig7_plane.png](fig7_plane.png)" in report
    columns = maps.columns_of(table.read(dest / "sweeps" / "dob"))
    unstable = maps.simulated_unstable(columns)
    gain, ratio = columns["gain"], columns["Jn/J"]
    np.testing.assert_array_equal(unstable, (gain == 0.5) & (ratio == 7.0))
    assert set(columns["flavour"]) == {"native2"} and set(columns["stop_time"]) == {0.3}


def test_plane_is_skipped_without_native_fmus(tmp_path, monkeypatch):
    from hpdob_fmu.fmus import flavours

    def cannot(flavour, dest):
        raise UsageError("cannot build the native2 FMUs here (no C compiler)")

    monkeypatch.setattr(flavours, "build", cannot)
    run = plane.run_plane(tmp_path, None, log=lambda line: None)
    assert run.tables == {} and "no C compiler" in run.skipped
    text = "\n".join(plane.plane_section(run, None, tmp_path))
    assert "Not run: no native FMUs (cannot build the native2 FMUs here (no C compiler))" in text
