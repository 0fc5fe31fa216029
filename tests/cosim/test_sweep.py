"""Sweeps through the FMUs: a cell is the monolithic reference's run, reused FMU instances give the
rows of fresh ones, the serial and pool executors write the same table bit for bit (each row's
reason its own cell's FMU message, in any order of the cells), a resumed sweep skips what it has, a
worker that dies loses only its cell, failed cells are errors and not rows, and a worker that
cannot run the sweep stops it in one line.  The Dask executor on a cluster of separate processes:
``test_sweep_cluster.py``.

The session's PythonFMU FMUs (``fmu_dir``) run every cell; cells are short (0.02 s = 200 steps, the
refusing sweep 0.08 s) so that the whole module stays within a few seconds of FMU time.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import sys
import textwrap
import zipfile

import numpy as np
import pytest

from hpdob_fmu import cli
from hpdob_fmu.loop.configurations import BY_KEY, PLANT, loop_config
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.loop.monolithic import MASTER_COLUMNS, simulate
from hpdob_fmu.sweep import metrics, table
from hpdob_fmu.sweep.cells import cell_id, expand
from hpdob_fmu.sweep.driver import context_of, run_sweep
from hpdob_fmu.sweep.executors import run_cells
from hpdob_fmu.sweep.run import CRASH_ENV, CellRunner, WorkerMismatch
from hpdob_fmu.sweep.spec import load
from sweep_helpers import REFUSING, assert_own_messages, assert_same_table, same, sorted_rows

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


@pytest.fixture
def refusing_file(tmp_path):
    path = tmp_path / "refusing.toml"
    path.write_text(REFUSING)
    return path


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


def _run_in_order(context, cells, dest, **executor):
    """Run ``cells`` in the order given through ``run_cells``; the CSV table it wrote."""
    dest.mkdir()
    with table.TableWriter(dest / table.CSV_NAME) as writer:
        run_cells(context, cells, writer.append, lambda cell, reason: pytest.fail(reason), progress=False, **executor)
    return sorted_rows(dest)


def test_serial_and_pool_give_the_same_table_with_each_cells_own_reason(refusing_file, fmu_dir, tmp_path):
    """Reused FMU instances (a worker runs several cells, refused ones among them, in any order) do
    not carry one cell's FMU messages into another's row: the whole table, ``reason`` included,
    is the serial run's in the file's order, serially in the reverse order and on the pool in a
    shuffled one."""
    run_sweep(refusing_file, tmp_path / "serial", workers=0, fmu_dir=fmu_dir, log=lambda line: None)
    reference = sorted_rows(tmp_path / "serial")
    assert_own_messages(reference)
    for name in table.IDENTITY_COLUMNS:  # the sweep's, not the cells': run_cells alone does not write them
        del reference[name]
    spec = load(refusing_file)
    cells = expand(spec)
    shuffled = [cells[i] for i in np.random.default_rng(7).permutation(len(cells))]
    context = context_of(spec, tmp_path, fmu_dir, "pythonfmu")
    assert_same_table(reference, _run_in_order(context, cells[::-1], tmp_path / "reversed", workers=0))
    assert_same_table(reference, _run_in_order(context, shuffled, tmp_path / "shuffled", workers=2))


def test_a_resumed_sweep_runs_only_the_cells_the_table_lacks(spec_file, fmu_dir, tmp_path):
    lines = []
    full = run_sweep(spec_file, tmp_path / "full", workers=0, fmu_dir=fmu_dir, log=lines.append)
    csv = (tmp_path / "full" / table.CSV_NAME).read_text().splitlines(keepends=True)
    part = tmp_path / "part"
    part.mkdir()
    (part / table.CSV_NAME).write_text("".join(csv[:3]))  # header and two cells: an interrupted sweep
    before = len(lines)
    resumed = run_sweep(spec_file, part, workers=0, fmu_dir=fmu_dir, log=lines.append)
    assert (full.skipped, resumed.skipped, sum(resumed.statuses.values())) == (0, 2, 2)
    counted = [line for line in lines[before:] if " cells, " in line]  # the flavour line follows it
    assert len(counted) == 1 and "4 cells, 2 already in" in counted[0], lines[before:]
    assert_same_table(sorted_rows(tmp_path / "full"), sorted_rows(part))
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
    assert out.failures == ((always, "worker process died (exit code 70) (twice)"),)
    rows = {r["cell_id"]: r for r in table.read(out.csv).to_dicts()}
    assert always not in rows and len(rows) == 3  # a failure is not a result: no row
    failed = table.read(out.failed_csv).to_dicts()
    assert [(r["cell_id"], r["reason"]) for r in failed] == list(out.failures)
    assert failed[0]["gain"] == cells[1]["gain"]  # with the cell's values
    serial = {r["cell_id"]: r for r in table.read(tmp_path / "serial" / table.CSV_NAME).to_dicts()}
    for identity, row in rows.items():  # the other cells, the retried one included, as run serially
        assert all(same(row[k], serial[identity][k]) for k in row), identity


def test_failed_cells_make_the_command_fail_and_a_rerun_completes_the_table(spec_file, fmu_dir, tmp_path,
                                                                            monkeypatch, capsys):
    """Diverged and refused cells are results (exit 0, as the other tests show); a failed cell is an
    error: exit 1, its count and reason on stderr, and the table of what completed, which the same
    command then completes."""
    cells = expand(load(spec_file))
    broken = cell_id(cells[2])
    monkeypatch.setenv(CRASH_ENV, broken)
    command = ["sweep", str(spec_file), "--dest", str(tmp_path / "out"), "--workers", "1", "--fmu-dir", str(fmu_dir)]
    assert cli.main(command) == 1
    out, err = capsys.readouterr()
    assert "1 failed, 3 ok" in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hpdob-fmu sweep: error: 1 of 4 cells failed and have no row"), err
    assert "worker process died (exit code 70) (twice) [1 cell]" in lines[0] and "failed.csv" in lines[0]
    assert broken not in table.done_ids(tmp_path / "out" / table.CSV_NAME)
    assert len(table.done_ids(tmp_path / "out" / table.CSV_NAME)) == 3
    assert (tmp_path / "out" / table.PARQUET_NAME).is_file()
    monkeypatch.delenv(CRASH_ENV)
    assert cli.main(command[:-3] + ["0", *command[-2:]]) == 0  # the rerun (serially) runs the failed cell only
    out, err = capsys.readouterr()
    assert "4 cells, 3 already in" in out and "(3 skipped, 1 ok;" in out and not err
    assert not (tmp_path / "out" / "failed.csv").exists()
    run_sweep(spec_file, tmp_path / "serial", workers=0, fmu_dir=fmu_dir, log=lambda line: None)
    assert_same_table(sorted_rows(tmp_path / "serial"), sorted_rows(tmp_path / "out"))


def _without_binaries_for_this_platform(fmu_dir, dest, name):
    """A copy of ``fmu_dir`` whose FMU ``name`` keeps only the binaries of other platforms."""
    import fmpy

    shutil.copytree(fmu_dir, dest)
    source = zipfile.ZipFile(fmu_dir / name)
    with source, zipfile.ZipFile(dest / name, "w", zipfile.ZIP_DEFLATED) as target:
        for item in source.infolist():
            if not item.filename.startswith((f"binaries/{fmpy.platform}/", f"binaries/{fmpy.platform_tuple}/")):
                target.writestr(item, source.read(item))
    return dest


def test_fmus_without_a_binary_for_the_worker_stop_the_sweep_in_one_line(spec_file, fmu_dir, tmp_path, capsys):
    fmus = _without_binaries_for_this_platform(fmu_dir, tmp_path / "fmus", "ServoPlant.fmu")
    code = cli.main(["sweep", str(spec_file), "--dest", str(tmp_path / "out"), "--workers", "0",
                     "--fmu-dir", str(fmus)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1, err
    assert err[0].startswith("hpdob-fmu sweep: error: worker ") and f"(pid {os.getpid()})" in err[0]
    assert "and ServoPlant.fmu has binaries for " in err[0]
    assert "linux64" not in err[0].split("binaries for ")[1].split(" only")[0]
    assert "give FMUs built for" in err[0]
    assert table.done_ids(tmp_path / "out" / table.CSV_NAME) == set()  # stopped at its first cell


def test_a_worker_with_another_package_version_stops_the_sweep_in_one_line(spec_file, fmu_dir, tmp_path,
                                                                          monkeypatch):
    """The pool's workers are new processes with this package; the client claims another version."""
    from hpdob_fmu import __version__
    from hpdob_fmu.sweep import run

    monkeypatch.setattr(run, "__version__", "0.0.0.test")
    with pytest.raises(WorkerMismatch) as caught:
        run_sweep(spec_file, tmp_path / "out", workers=2, fmu_dir=fmu_dir, log=lambda line: None)
    message = str(caught.value)
    assert "\n" not in message and message.startswith("worker ") and " (pid " in message
    assert f"has hpdob-fmu {__version__}, the client 0.0.0.test: install hpdob-fmu 0.0.0.test on the workers" in message
    assert table.done_ids(tmp_path / "out" / table.CSV_NAME) == set()


def test_scheduler_without_dask_names_the_extra(spec_file, fmu_dir, tmp_path, monkeypatch, capsys):
    import hpdob_fmu.sweep

    for module in ("distributed", "hpdob_fmu.sweep.dask_cluster"):  # as if the extra were not installed
        monkeypatch.setitem(sys.modules, module, None)
    monkeypatch.delattr(hpdob_fmu.sweep, "dask_cluster", raising=False)  # imported by an earlier test
    code = cli.main(["sweep", str(spec_file), "--dest", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9",
                     "--fmu-dir", str(fmu_dir)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1, err
    assert "--scheduler needs Dask, the 'dask' extra of hpdob-fmu" in err[0]
    assert err[0].endswith("pip install 'hpdob-fmu[dask]'")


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
    from hpdob_fmu import toolchain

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
