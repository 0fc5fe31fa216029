"""Sweeps through the FMUs: a cell is the monolithic reference's run, reused FMU instances give the
rows of fresh ones, the serial, pool and Dask executors write the same table bit for bit, a
resumed sweep skips what it has, and a worker that dies loses only its cell.

The session's PythonFMU FMUs (``fmu_dir``) run every cell; cells are short (0.02 s = 200 steps) so
that the whole module stays within a few seconds of FMU time.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import textwrap

import numpy as np
import pytest

from hpdob_fmu import cli
from hpdob_fmu.cosim.configurations import BY_KEY, PLANT, loop_config
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.reference import MASTER_COLUMNS, simulate
from hpdob_fmu.sweep import metrics, table
from hpdob_fmu.sweep.cells import cell_id, expand
from hpdob_fmu.sweep.driver import context_of, run_sweep
from hpdob_fmu.sweep.run import CRASH_ENV, CellRunner
from hpdob_fmu.sweep.spec import load

STOP = 0.02
PLANE = f"""
system = "hpdob2_g0.15"
stop_time = {STOP}

[[axis]]
name = "gain"
parameters = ["observer.g_p", "observer.g_o"]
values = [0.15, 0.3]

[[axis]]
name = "Jn/J"
parameters = ["observer.Jn", "controller.Jn"]
times = "plant.J"
values = [1.0, 4.5]
"""
UNSTABLE = (0.3, 4.5)  # gain, Jn/J: the loop diverges within a few ms (eigenvalues and simulation agree)


@pytest.fixture
def spec_file(tmp_path):
    path = tmp_path / "plane.toml"
    path.write_text(textwrap.dedent(PLANE))
    return path


def _sorted_rows(folder):
    columns = table.read_columns(folder / table.CSV_NAME)
    order = np.argsort(columns["cell_id"])
    return {name: [values[i] for i in order] for name, values in columns.items()}


def _same(a, b):
    """Equal values, NaN equal to NaN (the tables are compared bit for bit otherwise)."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _assert_same_table(first, second):
    assert list(first) == list(second)
    for name in first:
        assert all(_same(a, b) for a, b in zip(first[name], second[name])), name
        assert len(first[name]) == len(second[name])


def test_a_cell_is_the_monolithic_reference_run_of_its_parameters(spec_file, fmu_dir, tmp_path):
    spec = load(spec_file)
    runner = CellRunner(context_of(spec, tmp_path, fmu_dir, "pythonfmu"))
    try:
        for cell in expand(spec):
            result, status, reason, t_end = runner.simulate(cell)
            if (cell["gain"], cell["Jn/J"]) == UNSTABLE:
                continue  # its reference overflows as well; its row is checked below
            assert (status, reason, t_end) == ("ok", "", STOP)
            configuration = dataclasses.replace(BY_KEY["hpdob2_g0.15"],
                                                gains={"g_p": cell["gain"], "g_o": cell["gain"]})
            reference = simulate(loop_config(configuration, Jn=cell["Jn/J"] * PLANT["J"]), 200, "gauss-seidel")
            np.testing.assert_array_equal(result["time"], reference["time"])
            for column, field in MASTER_COLUMNS.items():
                np.testing.assert_array_equal(result[column], reference[field], err_msg=column)
    finally:
        runner.close()


def test_reused_instances_give_the_rows_of_fresh_ones_even_after_a_refused_cell(spec_file, fmu_dir, tmp_path):
    spec = load(spec_file)
    cells = {(c["gain"], c["Jn/J"]): c for c in expand(spec)}
    context = context_of(spec, tmp_path, fmu_dir, "pythonfmu")
    runner = CellRunner(context)
    try:
        for key in [(0.15, 1.0), (0.3, 1.0), UNSTABLE, (0.15, 1.0)]:
            cell = cells[key]
            reused, *_ = runner.simulate(cell)
            fresh = Master(runner.system, start_values={p: cell[p] for p in context.swept}).run(stop_time=STOP)
            assert reused.dtype == fresh.dtype and len(reused) == len(fresh), key
            for name in fresh.dtype.names:
                np.testing.assert_array_equal(reused[name], fresh[name], err_msg=f"{key} {name}")
    finally:
        runner.close()


def test_a_diverging_cell_is_a_row_with_its_divergence_time_not_an_error(spec_file, fmu_dir, tmp_path):
    out = run_sweep(spec_file, tmp_path / "out", workers=0, fmu_dir=fmu_dir, log=lambda line: None)
    rows = table.read(out.csv).to_dicts()
    assert out.cells == len(rows) == 4 and out.executor == "serial"
    unstable = [r for r in rows if (r["gain"], r["Jn/J"]) == UNSTABLE]
    assert len(unstable) == 1
    row = unstable[0]
    assert row["eig_stable"] is False and 0 < row["t_divergence"] < STOP
    assert row["status"] in ("ok", "refused", "diverged")
    stable = [r for r in rows if r is not row]
    assert all(r["status"] == "ok" and math.isnan(r["t_divergence"]) and r["eig_stable"] for r in stable)
    assert {r["flavour"] for r in rows} == {"pythonfmu"}


def test_a_run_stops_at_a_divergence_bound(spec_file, fmu_dir, tmp_path, monkeypatch):
    monkeypatch.setattr(metrics, "TRACKING_BOUND", 0.0)  # every sample is past it
    spec = dataclasses.replace(load(spec_file), stop_time=0.5)
    runner = CellRunner(context_of(spec, tmp_path, fmu_dir, "pythonfmu"))
    try:
        result, status, reason, t_end = runner.simulate(expand(spec)[0])
    finally:
        runner.close()
    assert status == "diverged" and "divergence bound" in reason
    assert t_end == pytest.approx(0.4096, abs=1e-12)  # the first check, after 4096 steps
    assert len(result) == 4097


def test_serial_pool_and_dask_write_the_same_table_bit_for_bit(spec_file, fmu_dir, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    quiet = lambda line: None  # noqa: E731
    run_sweep(spec_file, tmp_path / "serial", workers=0, fmu_dir=fmu_dir, log=quiet)
    pool = run_sweep(spec_file, tmp_path / "pool", workers=2, fmu_dir=fmu_dir, log=quiet)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dask = run_sweep(spec_file, tmp_path / "dask", scheduler=cluster.scheduler_address, fmu_dir=fmu_dir, log=quiet)
    assert (pool.executor, dask.executor) == ("pool", "dask")
    serial = _sorted_rows(tmp_path / "serial")
    assert len(serial["cell_id"]) == 4
    _assert_same_table(serial, _sorted_rows(tmp_path / "pool"))
    _assert_same_table(serial, _sorted_rows(tmp_path / "dask"))
    parquet = table.read(tmp_path / "dask" / table.PARQUET_NAME).sort("cell_id")
    assert parquet.columns == list(serial)
    assert parquet["rms_tracking_error"].to_list() == serial["rms_tracking_error"]


def test_a_resumed_sweep_runs_only_the_cells_the_table_lacks(spec_file, fmu_dir, tmp_path):
    lines = []
    full = run_sweep(spec_file, tmp_path / "full", workers=0, fmu_dir=fmu_dir, log=lines.append)
    csv = (tmp_path / "full" / table.CSV_NAME).read_text().splitlines(keepends=True)
    part = tmp_path / "part"
    part.mkdir()
    (part / table.CSV_NAME).write_text("".join(csv[:3]))  # header and two cells: an interrupted sweep
    resumed = run_sweep(spec_file, part, workers=0, fmu_dir=fmu_dir, log=lines.append)
    assert (full.skipped, resumed.skipped, sum(resumed.statuses.values())) == (0, 2, 2)
    assert "4 cells, 2 already in" in lines[-1]
    _assert_same_table(_sorted_rows(tmp_path / "full"), _sorted_rows(part))
    again = run_sweep(spec_file, part, workers=0, fmu_dir=fmu_dir, log=lines.append)
    assert (again.skipped, again.statuses, again.executor) == (4, {}, "none")
    assert len(table.read(part).rows()) == 4


def test_a_dying_worker_loses_only_its_cell_which_is_retried_once(spec_file, fmu_dir, tmp_path, monkeypatch):
    cells = expand(load(spec_file))
    once, always = cell_id(cells[0]), cell_id(cells[1])
    run_sweep(spec_file, tmp_path / "serial", workers=0, fmu_dir=fmu_dir, log=lambda line: None)
    # the first attempt at one cell kills its worker, and every attempt at another
    monkeypatch.setenv(CRASH_ENV, f"{once}:1,{always}")
    monkeypatch.setenv(CRASH_ENV + "_DIR", str(tmp_path))
    out = run_sweep(spec_file, tmp_path / "crash", workers=2, fmu_dir=fmu_dir, log=lambda line: None)
    assert out.statuses.get("failed") == 1 and sum(out.statuses.values()) == 4, out.statuses
    assert len(list(tmp_path.glob(f"{once}.*"))) == 1  # it crashed once, then ran
    rows = {r["cell_id"]: r for r in table.read(out.csv).to_dicts()}
    assert rows[always]["status"] == "failed" and rows[always]["t_end"] != rows[always]["t_end"]  # NaN
    assert "worker process died (exit code 70) (twice" in rows[always]["reason"]
    assert math.isnan(rows[always]["rms_tracking_error"]) and isinstance(rows[always]["eig_stable"], bool)
    serial = {r["cell_id"]: r for r in table.read(tmp_path / "serial" / table.CSV_NAME).to_dicts()}
    for identity, row in rows.items():  # the other cells, the retried one included, as run serially
        if identity != always:
            assert all(_same(row[k], serial[identity][k]) for k in row), identity


def test_the_command_runs_a_sweep_and_says_where_the_table_is(spec_file, fmu_dir, tmp_path, capsys):
    code = cli.main(["sweep", str(spec_file), "--dest", str(tmp_path / "cli"), "--workers", "0",
                     "--fmu-dir", str(fmu_dir)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "4 cells (0 skipped" in out and "serial, pythonfmu FMUs" in out
    assert (tmp_path / "cli" / table.CSV_NAME).is_file() and (tmp_path / "cli" / table.PARQUET_NAME).is_file()


def test_without_fmus_and_without_a_compiler_the_pythonfmu_ones_are_built_and_the_log_says_why(
        spec_file, fmu_dir, tmp_path, monkeypatch):
    from hpdob_fmu.core.errors import UsageError
    from hpdob_fmu.fmus import flavours
    from hpdob_fmu.fmus.native import toolchain

    asked = []

    def build(flavour, dest):  # PythonFMU is copied
        asked.append(flavour)
        return shutil.copytree(fmu_dir, dest)

    def no_compiler(cc=None):
        raise UsageError("no C compiler in this test")

    monkeypatch.setattr(flavours, "build", build)
    monkeypatch.setattr(toolchain, "find_cc", no_compiler)
    lines = []
    out = run_sweep(spec_file, tmp_path / "out", workers=0, log=lines.append)
    assert asked == ["pythonfmu"] and out.flavour == "pythonfmu"
    assert "flavour: pythonfmu (the default without a C compiler (no C compiler in this test); native2 needs one)" \
        in lines, lines
    assert {r["flavour"] for r in table.read(out.csv).to_dicts()} == {"pythonfmu"}
    (tmp_path / "out" / table.CSV_NAME).unlink()
    again = run_sweep(spec_file, tmp_path / "out", workers=0, log=lines.append)  # the folder's FMUs, not rebuilt
    assert asked == ["pythonfmu"] and again.flavour == "pythonfmu"
