"""Sweep tables that cannot mix or corrupt, and Booleans with one spelling: the fixed behaviours (the
refusals are cases of ``test_bad_input_corpus.py``)."""

from __future__ import annotations

import contextlib
import io

import pytest

from hpdob_fmu import cli
from hpdob_fmu.sweep import table
from hpdob_fmu.sweep.driver import run_sweep
from .reliability_helpers import MODELS

SPEC = ('system = "hpdob2_g0.15"\nstop_time = 0.002\n[[axis]]\nname = "gain"\n'
        'parameters = ["observer.g_p", "observer.g_o"]\nvalues = [0.15, 0.3, 0.45]\n')


@pytest.fixture(scope="module")
def finished(tmp_path_factory, fmu_dir):
    """A finished sweep: its file, folder and table text."""
    folder = tmp_path_factory.mktemp("finished")
    spec = folder / "sweep.toml"
    spec.write_text(SPEC)
    run_sweep(spec, folder / "out", workers=0, fmu_dir=fmu_dir, log=lambda line: None)
    return spec, folder / "out", (folder / "out" / table.CSV_NAME).read_text()


def test_a_torn_last_row_is_dropped_and_its_cell_run_again(finished, fmu_dir, tmp_path):
    """A sweep stopped mid-row left ``...,ok,,0.00`` without a line end: resuming appended to it before
    (a row whose fields were shifted, ``status`` 0.5); now the torn row is cut off and its cell run again."""
    spec, _, text = finished
    lines = text.splitlines(keepends=True)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / table.CSV_NAME).write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])
    said = []
    out = run_sweep(spec, tmp_path / "out", workers=0, fmu_dir=fmu_dir, log=said.append)
    assert any("dropped the torn last row" in line for line in said), said
    assert (out.skipped, sum(out.statuses.values())) == (1, 2)
    resumed = table.rows(tmp_path / "out" / table.CSV_NAME)
    assert sorted(resumed[1:]) == sorted(table.rows(finished[1] / table.CSV_NAME)[1:])
    assert {row[resumed[0].index("status")] for row in resumed[1:]} == {"ok"}


def test_maps_read_a_table_without_its_torn_last_row(finished, tmp_path):
    _, folder, text = finished
    (tmp_path / table.CSV_NAME).write_text(text[:-7])
    assert len(table.read_columns(tmp_path / table.CSV_NAME)["cell_id"]) == 2  # of 3 rows, the torn one dropped


def test_new_table_sets_the_other_sweeps_table_aside(finished, fmu_dir, tmp_path):
    spec, folder, text = finished
    other = tmp_path / "other.toml"
    other.write_text(SPEC.replace("0.002", "0.003"))
    dest = tmp_path / "out"
    dest.mkdir()
    (dest / table.CSV_NAME).write_text(text)
    out = run_sweep(other, dest, workers=0, fmu_dir=fmu_dir, log=lambda line: None, new_table=True)
    assert (dest / "sweep.old1.csv").read_text() == text  # nothing lost
    assert out.skipped == 0 and len(table.rows(dest / table.CSV_NAME)) == 4


def _simulate(tmp_path, fmu_dir, *start_values) -> bytes:
    out = tmp_path / f"run_{'_'.join(start_values)}.csv"
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["simulate", str(MODELS / "hpdob2_g0.15.ssd"), "--fmu-dir", str(fmu_dir), "--stop-time", "0.01",
                         "--output-file", str(out), "--start-values", *start_values]) == 0
    return out.read_bytes()


def test_booleans_have_one_spelling_and_mean_what_they_say(tmp_path, fmu_dir):
    """``use_dob 0`` and ``false`` (any case) run the loop without the observer's feedback, ``1`` and
    ``true`` with it (before, any word but true/false, ``no`` included, switched it on)."""
    off = {_simulate(tmp_path, fmu_dir, "controller.use_dob", v) for v in ("0", "false", "FALSE")}
    on = {_simulate(tmp_path, fmu_dir, "controller.use_dob", v) for v in ("1", "true", "True")}
    assert len(off) == 1 and len(on) == 1 and off != on
    default = (MODELS / "hpdob2_g0.15.ssd").read_text()
    assert '<ssv:Parameter name="use_dob"><ssv:Boolean value="true"/>' in default
    assert on == {_simulate(tmp_path, fmu_dir, "plant.J", "0.125")}  # the system's own value is on
