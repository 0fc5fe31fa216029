"""Rows streamed to a result file while the master runs: the same bits as the rows kept in memory,
from the C loop (native FMUs) and from the Python loop (PythonFMU FMUs), and every row of a run
that an FMU refused is in the file of the failed run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hpdob_fmu import cli
from hpdob_fmu.core.errors import CosimError
from hpdob_fmu.cosim import recorder
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.results import ResultWriter, read_result
from hpdob_fmu.cosim.system import read_ssd

MODELS = Path(__file__).resolve().parents[2] / "models"
REFUSED = ["plant.step_load", "1e308", "plant.step_time", "0.55"]  # the plant refuses the step at t = 0.55


def _bits_equal(a: np.ndarray, b: np.ndarray) -> None:
    assert a.dtype.names == b.dtype.names and len(a) == len(b)
    for name in a.dtype.names:
        assert np.array_equal(a[name].view(np.int64), b[name].view(np.int64)), name


@pytest.fixture
def small_blocks(monkeypatch):
    """Blocks of one C-loop chunk (4096 rows), so that a short run hands several to the writer."""
    monkeypatch.setattr(recorder, "BLOCK_ROWS", 1)


@pytest.mark.parametrize("flavour, interval", [("native2", None), ("native2", 0.0003), ("pythonfmu", None)],
                         ids=["native2-every-step", "native2-every-third", "pythonfmu-python-loop"])
@pytest.mark.parametrize("suffix", [".parquet", ".csv"], ids=["parquet", "csv"])
def test_streamed_rows_equal_the_rows_kept_in_memory(tmp_path, native_dirs, python_fmu_dir, small_blocks, flavour,
                                                     interval, suffix):
    fmu_dir = native_dirs[2] if flavour == "native2" else python_fmu_dir
    stop = 0.5 if flavour == "pythonfmu" else 1.0 if interval is None else 3.0  # 5 001 to 10 001 rows: 2-3 blocks
    system = read_ssd(MODELS / "hpdob2_g0.15.ssd", fmu_dir=fmu_dir)
    kept = Master(system).run(stop_time=stop, output_interval=interval)
    master = Master(system)
    writer = ResultWriter(tmp_path / f"run{suffix}", ["time"] + list(master.plan.output_names))
    left = master.run(stop_time=stop, output_interval=interval, sink=writer)
    writer.close()
    assert len(left) == 0 and writer.rows == len(kept) > recorder.CHUNK
    _bits_equal(read_result(tmp_path / f"run{suffix}"), kept)


def test_a_refused_step_leaves_every_row_before_it_in_the_failed_runs_file(tmp_path, native_dirs, small_blocks,
                                                                          capsys):
    system = read_ssd(MODELS / "pd.ssd", fmu_dir=native_dirs[2])
    start_values = dict(zip(REFUSED[::2], map(float, REFUSED[1::2])))
    with pytest.raises(CosimError) as info:
        Master(system, start_values=start_values).run(stop_time=1.0)
    in_memory = info.value.result
    out = tmp_path / "run.parquet"
    code = cli.main(["simulate", str(MODELS / "pd.ssd"), "--fmu-dir", str(native_dirs[2]), "--stop-time", "1.0",
                     "--output-file", str(out), "--start-values", *REFUSED])
    err = capsys.readouterr().err
    kept = tmp_path / "run_failed.parquet"
    assert code == 1 and f"{len(in_memory)} rows recorded before the failure are in {kept}" in err, err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["run_failed.parquet"]
    assert len(in_memory) > recorder.CHUNK  # the file holds blocks handed over before the failure, and the rest
    _bits_equal(read_result(kept), in_memory)
