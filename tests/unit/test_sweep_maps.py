"""Sweep maps (hpdob_fmu.sweep.maps): planes from a result table, the boundary, the disagreements.

The tables are written by hand, so every reduced value and every count is known.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hpdob_fmu.cli import main
from hpdob_fmu.core.errors import ParameterError
from hpdob_fmu.paper.plane import sweep_text
from hpdob_fmu.sweep import maps
from hpdob_fmu.sweep import table as sweep_table
from hpdob_fmu.sweep.cells import cell_id, expand
from hpdob_fmu.sweep.metrics import cell_metrics
from hpdob_fmu.sweep.spec import load

J = 0.125


def table(rows):
    """Columns of a result table from a list of row dicts (missing parameters: the paper's values)."""
    base = {"cell_id": "", "plant.J": J, "plant.b": 0.045, "observer.Jn": J, "observer.bn": 0.045,
            "controller.Jn": J, "controller.bn": 0.045, "controller.Ts": 1e-4, "controller.Kp": 100.0,
            "controller.Kd": 10.0, "observer.g": 0.2, "schedule": "gauss-seidel", "status": "ok",
            "t_divergence": math.nan, "eig_stable": True, "eig_spectral_radius": 0.9995,
            "rms_tracking_error": 1e-3}
    full = [dict(base, cell_id=f"c{i}", **row) for i, row in enumerate(rows)]
    return {k: np.array([r[k] for r in full]) for k in full[0]}


def test_plane_reduces_cells_at_one_point_to_the_worst():
    t = table([
        {"observer.g": 0.1, "rms_tracking_error": 2e-3},
        {"observer.g": 0.1, "rms_tracking_error": 5e-3, "t_divergence": 3.0, "status": "diverged"},
        {"observer.g": 0.1, "rms_tracking_error": 1e-3, "t_divergence": 2.0},
        {"observer.g": 0.3, "rms_tracking_error": 4e-3},
        {"observer.g": 0.3, "observer.Jn": 2 * J, "controller.Jn": 2 * J, "status": "failed",
         "rms_tracking_error": math.nan},
    ])
    pl = maps.plane(t, "gain", "Jn/J", "rms_tracking_error")
    assert pl.x_axis == "observer.g" and pl.y_axis == "observer.Jn/plant.J"
    np.testing.assert_array_equal(pl.x, [0.1, 0.3])
    np.testing.assert_array_equal(pl.y, [1.0, 2.0])
    np.testing.assert_array_equal(pl.values[0], [5e-3, 4e-3])  # the largest error at each point
    assert np.isnan(pl.values[1]).all()  # only a failed cell there
    np.testing.assert_array_equal(pl.unstable, [[True, False], [False, False]])
    np.testing.assert_array_equal(pl.empty, [[False, False], [True, True]])
    t_div = maps.plane(t, "gain", "Jn/J", "t_divergence")
    assert t_div.values[0, 0] == 2.0 and np.isnan(t_div.values[0, 1])  # the earliest; none is NaN


def test_axis_errors_name_the_axis_and_the_columns():
    t = table([{}])
    with pytest.raises(ParameterError, match=r"axis = 'plant\.mass'.*plant\.J"):
        maps.plane(t, "plant.mass", "Jn/J", "rms_tracking_error")
    with pytest.raises(ParameterError, match="metric = 'rms_speed'"):
        maps.plane(t, "gain", "Jn/J", "rms_speed")
    name, values = maps.axis_values(t, "controller.Jn/plant.J")
    assert name == "controller.Jn/plant.J" and values[0] == 1.0


def test_disagreement_counts_and_lists_the_differing_cells():
    t = table([
        {"status": "ok", "eig_stable": True},  # both stable
        {"status": "ok", "eig_stable": True},
        {"status": "diverged", "t_divergence": 0.5, "eig_stable": False},  # both unstable
        {"status": "refused", "eig_stable": True},  # only the simulation
        {"status": "ok", "eig_stable": False},  # only the eigenvalues
        {"status": "ok", "t_divergence": 7.5, "eig_stable": False},  # crossed a bound: unstable
        {"status": "failed", "eig_stable": False},
    ])
    t["eig_stable"] = t["eig_stable"].astype(str)  # as a CSV table holds it
    d = maps.disagreement(t)
    assert (d.both_stable, d.both_unstable, d.only_simulation_unstable, d.only_eigen_unstable, d.failed) == \
        (2, 2, 1, 1, 1)
    assert d.cells == [3, 4] and d.agreement == pytest.approx(4 / 6)
    text = maps.disagreement_markdown(t, axes=("gain",))
    assert "| co-simulation stable | 2 | 1 |" in text
    assert "| co-simulation diverged or refused | 1 | 2 |" in text
    assert "6 cells with a result, 1 failed" in text
    assert "| c3 | 0.2 | refused |" in text and "| c4 |" in text and "| c0 |" not in text


def test_boundary_over_the_gain_ratio_plane_passes_the_documented_point():
    """HPDOb2 at g = 0.15 becomes unstable at Jn/J = 5.0 (docs/paper.md): the curve g_crit(Jn/J) there."""
    rows = [{"observer.g_p": g, "observer.g_o": g, "observer.Jn": r * J, "controller.Jn": r * J}
            for g in (0.1, 0.2) for r in (4.0, 6.0)]
    t = table(rows)
    del t["observer.g"]
    pl = maps.plane(t, "gain", "Jn/J", "eig_spectral_radius")
    g, r = maps.eigen_boundary(t, pl, "HPDOb2")
    assert r[0] == 4.0 and r[-1] == 6.0
    assert np.interp(5.0, r, g) == pytest.approx(0.15, rel=0.02)
    transposed = maps.plane(t, "Jn/J", "gain", "eig_spectral_radius")
    r2, g2 = maps.eigen_boundary(t, transposed, "HPDOb2")
    np.testing.assert_array_equal(g2, g)
    t["observer.g_p"] = t["observer.g_p"] / 2  # g_p != g_o: not the analytic curve's case
    assert maps.eigen_boundary(t, pl, "HPDOb2") is None
    assert maps.eigen_boundary(t, maps.plane(t, "gain", "controller.Kp", "eig_spectral_radius"), "HPDOb2") is None


def test_write_maps_writes_one_figure_per_metric_and_the_summary(tmp_path):
    rows = [{"observer.g": g, "observer.Jn": r * J, "controller.Jn": r * J, "rms_tracking_error": g * r,
             "status": "ok" if g * r < 1.0 else "diverged", "eig_stable": g * r < 1.2}
            for g in (0.1, 0.2, 0.4) for r in (1.0, 3.0, 5.0)]
    t = table(rows)
    written = maps.write_maps(t, tmp_path / "maps", ["gain", "Jn/J"], observer_fmu="ConventionalDOb")
    assert [p.name for p in written] == ["map_rms_tracking_error.png", "map_t_divergence.png", "disagreement.md"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in written[:-1])
    assert "| co-simulation stable | 6 | 0 |" in written[-1].read_text()
    with pytest.raises(ParameterError, match="exactly two"):
        maps.write_maps(t, tmp_path, ["gain"])


def test_sweep_maps_command_on_a_written_table(tmp_path, capsys):
    """HPDOb2 becomes unstable at Jn/J = 5.0 for g = 0.15 and 2.8 for g = 0.3 (docs/paper.md): of this
    plane only (0.3, 4.5) is; the table says the co-simulation diverged there alone."""
    spec_path = tmp_path / "plane.toml"  # gains 0.15, 0.3 x ratios 1.0, 4.5
    spec_path.write_text(sweep_text("hpdob2", stop_time=0.01, gains=(0.15, 0.3, 2), ratios=(1.0, 4.5, 2)))
    dest = tmp_path / "sweep"
    dest.mkdir()
    with sweep_table.TableWriter(dest / sweep_table.CSV_NAME) as writer:
        for cell in expand(load(spec_path)):
            diverged = (cell["gain"], cell["Jn/J"]) == (0.3, 4.5)
            row = {"cell_id": cell_id(cell), **cell, "flavour": "native2", "status": "diverged" if diverged else "ok",
                   "reason": "", "t_end": 0.004 if diverged else 0.01}
            row.update(cell_metrics(None, row, "HPDOb2"))
            row["rms_tracking_error"] = 1e-5 * cell["Jn/J"]
            writer.append(row)
    assert main(["sweep-maps", str(spec_path), "--dest", str(dest), "--metrics", "rms_tracking_error"]) == 0
    written = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[-1] for p in written] == ["map_rms_tracking_error.png", "disagreement.md"]
    summary = (dest / "maps" / "disagreement.md").read_text()
    assert "| co-simulation stable | 3 | 0 |" in summary and "| co-simulation diverged or refused | 0 | 1 |" in summary
    assert main(["sweep-maps", str(spec_path), "--dest", str(dest), "--axes", "gain,nope"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "axis = 'nope'" in err[0]


def test_tables_of_polars_and_pyarrow_give_the_same_counts():
    import polars as pl
    import pyarrow as pa

    t = table([{"status": "ok"}, {"status": "diverged", "t_divergence": 0.1, "eig_stable": False},
               {"status": "refused", "eig_stable": True}])
    expected = maps.disagreement(t)
    assert (expected.both_stable, expected.both_unstable, expected.only_simulation_unstable) == (1, 1, 1)
    for other in (pl.DataFrame({k: list(v) for k, v in t.items()}), pa.table({k: list(v) for k, v in t.items()})):
        columns = maps.columns_of(other)
        assert maps.disagreement(columns) == expected
        np.testing.assert_array_equal(columns["observer.g"], t["observer.g"])
