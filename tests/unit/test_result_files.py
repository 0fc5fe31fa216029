"""The result writer: FMPy's CSV bytes, Parquet and MATLAB files that read back to the same bits,
streamed chunks, unknown extensions refused, and the file of an interrupted run.

The oracles are other people's code: FMPy's own ``write_csv`` and ``read_csv`` for the CSV,
pyarrow's Parquet reader and scipy's ``loadmat`` for the others.
"""

from __future__ import annotations

import errno
import math
import os

import numpy as np
import pytest
from fmpy.util import read_csv, write_csv as fmpy_write_csv
from hypothesis import given, settings, strategies as st

from hpdob_fmu.core.errors import UsageError
from hpdob_fmu.cosim import result_formats
from hpdob_fmu.cosim.result_formats import EXTENSIONS, csv_header, csv_rows, format_of
from hpdob_fmu.cosim.results import ResultWriter, read_result, write_result

# values where text formats disagree: exponent switches of repr (1e-4, 1e16), tiny exponents,
# subnormals, the largest float, powers of two (asymmetric rounding intervals), signed zero
EDGES = [0.0, -0.0, 1e-4, -1e-4, math.nextafter(1e-4, 0), 1e-5, 1e-7, 1e16, math.nextafter(1e16, 0), 1e15,
         1e22, 1e-300, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 2.0 ** 53, 2.0 ** 60, 2.0 ** -20,
         0.1, 1 / 3, 123.0, 9999999999999998.0, 1234567890123456.0, math.inf, -math.inf, math.nan]
FLOATS = st.one_of(st.sampled_from(EDGES), st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(min_value=-1e-3, max_value=1e-3), st.integers(-10 ** 17, 10 ** 17).map(float))


def _structured(table: np.ndarray, names=None) -> np.ndarray:
    names = names or ["time"] + [f"c{j}.x" for j in range(table.shape[1] - 1)]
    out = np.zeros(len(table), dtype=[(n, float) for n in names])
    for j, n in enumerate(names):
        out[n] = table[:, j]
    return out


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(a.view(np.int64), np.ascontiguousarray(b).view(np.int64))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(FLOATS, min_size=3, max_size=3), min_size=1, max_size=40))
def test_csv_has_fmpys_bytes_and_reads_back_to_the_same_bits(tmp_path_factory, rows):
    table = np.array(rows, dtype=np.float64)
    folder = tmp_path_factory.mktemp("csv")
    fmpy_write_csv(folder / "fmpy.csv", _structured(table))
    ours = write_result(folder / "ours.csv", _structured(table))
    assert ours.read_bytes() == (folder / "fmpy.csv").read_bytes()
    back = read_csv(ours)
    for j, name in enumerate(back.dtype.names):
        assert _same_bits(back[name], table[:, j]) or np.isnan(table[:, j]).any(), name
        np.testing.assert_array_equal(back[name], table[:, j])  # nan == nan here


def test_csv_of_the_edge_values_equals_fmpys_line_by_line(tmp_path):
    table = np.column_stack([np.arange(len(EDGES), dtype=float), EDGES, -np.array(EDGES)])
    fmpy_write_csv(tmp_path / "fmpy.csv", _structured(table))
    ours = (csv_header(_structured(table).dtype.names) + csv_rows(table)).decode().splitlines()
    assert ours == (tmp_path / "fmpy.csv").read_text().splitlines()


def test_columns_that_are_not_float64_are_written_as_fmpy_writes_them(tmp_path):
    result = np.zeros(3, dtype=[("time", float), ("on", bool), ("n", np.int32)])
    result["time"], result["on"], result["n"] = [0, 1e-5, 2], [True, False, True], [1, -2, 3]
    fmpy_write_csv(tmp_path / "fmpy.csv", result)
    assert write_result(tmp_path / "ours.csv", result).read_bytes() == (tmp_path / "fmpy.csv").read_bytes()


@pytest.mark.parametrize("suffix", [".parquet", ".mat"], ids=["parquet", "mat"])
@settings(max_examples=15, deadline=None)
@given(rows=st.lists(st.lists(FLOATS, min_size=3, max_size=3), min_size=0, max_size=30))
def test_binary_formats_read_back_to_the_same_bits(tmp_path_factory, suffix, rows):
    table = np.array(rows, dtype=np.float64).reshape(-1, 3)
    path = write_result(tmp_path_factory.mktemp("bin") / f"r{suffix}", _structured(table))
    back = read_result(path)
    assert back.dtype.names == ("time", "c0.x", "c1.x")
    for j, name in enumerate(back.dtype.names):
        assert _same_bits(back[name], table[:, j]), name


def test_parquet_carries_names_and_units(tmp_path):
    import json

    import pyarrow.parquet as pq

    table = np.arange(12.0).reshape(4, 3)
    write_result(tmp_path / "r.parquet", _structured(table, ["time", "plant.q", "plant.qd"]), units=["s", "rad", "rad/s"])
    schema = pq.read_schema(tmp_path / "r.parquet")
    assert schema.names == ["time", "plant.q", "plant.qd"]
    assert [schema.field(n).metadata[b"unit"].decode() for n in schema.names] == ["s", "rad", "rad/s"]
    assert json.loads(schema.metadata[b"hpdob_fmu"]) == {"columns": schema.names, "units": ["s", "rad", "rad/s"]}


def test_mat_file_is_a_matrix_with_names_and_units_as_cell_arrays(tmp_path):
    from scipy.io import loadmat

    table = np.arange(12.0).reshape(4, 3)
    write_result(tmp_path / "r.mat", _structured(table, ["time", "plant.q", "plant.qd"]), units=["s", "rad", "rad/s"])
    mat = loadmat(tmp_path / "r.mat")
    assert mat["data"].shape == (4, 3) and _same_bits(mat["data"], table)
    assert [str(n[0]) for n in mat["names"][0]] == ["time", "plant.q", "plant.qd"]
    assert [str(u[0]) for u in mat["units"][0]] == ["s", "rad", "rad/s"]


@pytest.mark.parametrize("suffix", list(EXTENSIONS), ids=[s.lstrip(".") for s in EXTENSIONS])
def test_chunks_streamed_on_the_writer_thread_give_the_file_of_one_write(tmp_path, suffix):
    rng = np.random.default_rng(7)
    table = rng.standard_normal((1000, 4)) * 10.0 ** rng.integers(-8, 8, (1000, 4))
    whole = write_result(tmp_path / f"whole{suffix}", _structured(table))
    writer = ResultWriter(tmp_path / f"chunks{suffix}", _structured(table).dtype.names)
    for start in range(0, 1000, 137):
        block = table[start:start + 137]
        writer.append(block[:, 0].copy(), block[:, 1:].copy())
    streamed = writer.close()
    assert writer.rows == 1000 and not list(tmp_path.glob("*.partial"))
    if suffix == ".csv":
        assert streamed.read_bytes() == whole.read_bytes()
    for name in _structured(table).dtype.names:
        assert _same_bits(read_result(streamed)[name], read_result(whole)[name])


@pytest.mark.parametrize("name", ["run.txt", "run", "run.csv.gz", "run.h5"], ids=["txt", "none", "gz", "hdf5"])
def test_an_unknown_extension_is_refused_with_the_known_ones_and_nothing_is_written(tmp_path, name):
    with pytest.raises(UsageError) as info:
        ResultWriter(tmp_path / name, ["time", "a"])
    message = str(info.value)
    assert str(tmp_path / name) in message and all(e in message for e in EXTENSIONS)
    assert list(tmp_path.iterdir()) == []


def test_format_is_case_blind_and_a_pipe_takes_csv(tmp_path):
    assert format_of(tmp_path / "R.PARQUET") == ".parquet"
    os.mkfifo(tmp_path / "pipe")
    assert format_of(tmp_path / "pipe") == ".csv"


@pytest.mark.parametrize("suffix", list(EXTENSIONS), ids=[s.lstrip(".") for s in EXTENSIONS])
def test_the_rows_of_an_interrupted_run_get_a_name_of_their_own_and_the_target_is_left(tmp_path, suffix):
    target = tmp_path / f"run{suffix}"
    target.write_bytes(b"the previous result")
    writer = ResultWriter(target, ["time", "a"])
    writer.append(np.array([0.0, 0.1]), np.array([[1.0], [2.0]]))
    kept = writer.close(kept=tmp_path / f"run_interrupted{suffix}")
    assert target.read_bytes() == b"the previous result"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([target.name, kept.name])
    np.testing.assert_array_equal(read_result(kept)["a"], [1.0, 2.0])


def test_a_write_that_fails_on_the_writer_thread_is_raised_and_leaves_no_partial(tmp_path, monkeypatch):
    def full_disk(self, times, values):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(result_formats.CsvEncoder, "write", full_disk)
    writer = ResultWriter(tmp_path / "run.csv", ["time", "a"])
    for _ in range(10):  # never blocks, although the thread drops every chunk
        try:
            writer.append(np.zeros(2), np.zeros((2, 1)))
        except OSError:
            break
    with pytest.raises(OSError) as info:
        writer.close()
    assert "No space left on device" in str(info.value) and "run.csv was left as it was" in str(info.value)
    assert list(tmp_path.iterdir()) == []
