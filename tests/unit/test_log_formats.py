"""``hpdob-fmu estimate`` on MATLAB and Parquet logs, column selection, scale factors, qd from q, and
several observers in one pass: each equals the per-sample core on the same samples, and bad files are
refused with one line naming file, row and column, leaving no output."""

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import scipy.io

from hpdob_fmu.cli import main
from test_estimate import N_ROWS, TS, _per_sample, _read, _simulated, _write

COUNTS_PER_RAD = 4096 / (2 * np.pi)
TORQUE_CONSTANT = 0.12  # N.m/A


def _log():
    return {k: v for k, v in _simulated(seed=21).items() if k != "tau_d"}


def _estimate(tmp_path, log_path, *arguments, name="out.csv"):
    out = tmp_path / name
    assert main(["estimate", str(log_path), *arguments, "--output-file", str(out)]) == 0
    return out


def _table(path):
    """Header names and values of an output table, CSV or Parquet, read without the code under test."""
    if path.suffix == ".parquet":
        table = pq.read_table(path)
        return table.column_names, np.column_stack([c.to_numpy() for c in table.columns])
    header, values = _read(path)
    return [n.strip('"') for n in header.split(",")], values


def _servo_matrix(log):
    """A lab servo's matrix: time, reference, position, velocity, input torque, measured torque, current."""
    n = log["time"].size
    return np.column_stack([log["time"], np.zeros(n), log["q"], log["qd"], log["u"], log["u"] + 0.01,
                            log["u"] / TORQUE_CONSTANT])


def _parquet(path, columns):
    pq.write_table(pa.table(columns), path, row_group_size=97)
    return path


SOURCES = {  # name: (write the log, estimate arguments)
    "mat_matrix": (lambda p, log: scipy.io.savemat(p / "log.mat", {"data": _servo_matrix(log)}) or p / "log.mat",
                   ["--time", "data:0", "--q", "data:2", "--qd", "data:3", "--u", "data:4"]),
    "mat_vectors": (lambda p, log: scipy.io.savemat(p / "log.mat", {k: v[:, None] for k, v in log.items()})
                    or p / "log.mat", []),
    "mat_row_vectors_renamed": (lambda p, log: scipy.io.savemat(
        p / "log.mat", {"t": log["time"], "pos": log["q"], "vel": log["qd"], "tau": log["u"]}) or p / "log.mat",
        ["--time", "t", "--q", "pos", "--qd", "vel", "--u", "tau"]),
    "parquet_names": (lambda p, log: _parquet(p / "log.parquet", log), []),
    "parquet_indices_float32_time": (lambda p, log: _parquet(p / "log.parquet", {
        "note": pa.array(["x"] * N_ROWS), "u": log["u"], "time": log["time"], "qd": log["qd"], "q": log["q"]}),
        ["--time", "2", "--q", "4", "--qd", "3", "--u", "1"]),
    "csv_indices": (lambda p, log: _write(p / "log.csv", {"a": log["time"], "b": log["u"], "c": log["q"],
                                                          "d": log["qd"]}),
                    ["--time", "0", "--q", "2", "--qd", "3", "--u", "1"]),
}


@pytest.mark.parametrize("source", list(SOURCES), ids=list(SOURCES))
def test_every_format_equals_the_per_sample_core(tmp_path, source):
    log = _log()
    write, arguments = SOURCES[source]
    path = write(tmp_path, log)
    out = _estimate(tmp_path, path, "--observer", "hpdob2", "--g-p", "0.25", "--g-o", "0.2", *arguments)
    names, got = _table(out)
    assert names == ["time", "tau_hat", "tau_hat_p", "delta_hat"]
    np.testing.assert_array_equal(got[:, 0], log["time"])
    expected = _per_sample(2, 0.2, 0.25, log, tau_hat_start=0.0)
    np.testing.assert_allclose(got[:, 1:].T, expected, rtol=0, atol=1e-12 * np.max(np.abs(expected)))


def test_scale_factors_turn_counts_and_current_into_si(tmp_path):
    log = _log()
    si = _estimate(tmp_path, _write(tmp_path / "si.csv", log), "--observer", "dob", name="si_out.csv")
    raw = dict(log, q=log["q"] * COUNTS_PER_RAD, qd=log["qd"] * COUNTS_PER_RAD, u=log["u"] / TORQUE_CONSTANT)
    scaled = _estimate(tmp_path, _write(tmp_path / "raw.csv", raw), "--observer", "dob", "--scale",
                       f"q={1 / COUNTS_PER_RAD!r}", f"qd={1 / COUNTS_PER_RAD!r}", f"u={TORQUE_CONSTANT!r}",
                       name="scaled.csv")
    _, a = _table(si)
    _, b = _table(scaled)
    np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)


def test_time_scale_reads_a_millisecond_clock(tmp_path, capsys):
    log = _log()
    path = _write(tmp_path / "ms.csv", dict(log, time=np.arange(N_ROWS) * 1.0))  # 1 ms steps, in ms
    out = _estimate(tmp_path, path, "--observer", "hpdob1", "--scale", "time=1e-3")
    assert f"{N_ROWS} rows, Ts = 0.001 s" in capsys.readouterr().out
    _, got = _table(out)
    np.testing.assert_allclose(got[:, 1], _per_sample(1, 0.15, 0.15, log, 0.0)[0], rtol=0, atol=1e-12)


def test_qd_from_q_is_the_backward_difference(tmp_path):
    log = _log()
    q = log["q"]
    qd = np.empty_like(q)
    qd[1:] = (q[1:] - q[:-1]) / TS
    qd[0] = qd[1]  # the first difference, repeated
    with_qd = _estimate(tmp_path, _write(tmp_path / "a.csv", dict(log, qd=qd)), "--observer", "hpdob2", name="a_out.csv")
    without = {k: v for k, v in log.items() if k != "qd"}
    derived = _estimate(tmp_path, _write(tmp_path / "b.csv", without), "--observer", "hpdob2", "--qd-from-q",
                        "--chunk-rows", "7", name="b_out.csv")
    _, a = _table(with_qd)
    _, b = _table(derived)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-9)


def test_several_observers_and_gains_in_one_pass(tmp_path, capsys):
    log = _log()
    path = _write(tmp_path / "log.csv", log)
    out = _estimate(tmp_path, path, "--observer", "dob,hpdob1,hpdob2", "--g", "0.1,0.3", "--g-p", "0.25",
                    "--g-o", "0.2", name="all.parquet")
    assert "dob_g0.1,dob_g0.3,hpdob1_gp0.25_go0.2,hpdob2_gp0.25_go0.2 ->" in capsys.readouterr().out
    names, got = _table(out)
    assert names == ["time", "tau_hat_dob_g0.1", "tau_hat_dob_g0.3", "tau_hat_hpdob1_gp0.25_go0.2",
                     "tau_hat_hpdob2_gp0.25_go0.2"]
    for j, (order, g_o, g_p) in enumerate([(0, 0.1, 0.1), (0, 0.3, 0.3), (1, 0.2, 0.25), (2, 0.2, 0.25)], 1):
        expected = _per_sample(order, g_o, g_p, log, 0.0)[0]
        np.testing.assert_allclose(got[:, j], expected, rtol=0, atol=1e-12, err_msg=names[j])


def test_parquet_output_holds_the_csv_output(tmp_path):
    path = _write(tmp_path / "log.csv", _log())
    _, from_csv = _table(_estimate(tmp_path, path, "--observer", "hpdob1", name="a.csv"))
    _, from_parquet = _table(_estimate(tmp_path, path, "--observer", "hpdob1", "--chunk-rows", "64",
                                       name="a.parquet"))
    np.testing.assert_array_equal(from_parquet, from_csv)


def _mat_with_nan(p, log):
    data = _servo_matrix(log)
    data[11, 3] = np.nan
    scipy.io.savemat(p / "log.mat", {"data": data})
    return p / "log.mat"


def _parquet_with_null(p, log):
    qd = pa.array(log["qd"], mask=np.arange(N_ROWS) == 49)
    return _parquet(p / "log.parquet", dict(log, qd=qd))


def _v73(p, log):
    path = p / "log.mat"
    path.write_bytes(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2026 HDF5 schema 1.00 ."
                     .ljust(512, b" ") + b"\x89HDF\r\n\x1a\n" + bytes(64))
    return path


BAD_FILES = {  # case: (write the bad file, extra arguments, what the one-line error must contain)
    "mat_missing_variable": (lambda p, log: scipy.io.savemat(p / "log.mat", {"data": _servo_matrix(log)})
                             or p / "log.mat", ["--time", "data:0", "--q", "pos"],
                             ["variable 'pos' (q) is missing; variables found: data"]),
    "mat_column_out_of_range": (lambda p, log: scipy.io.savemat(p / "log.mat", {"data": _servo_matrix(log)})
                                or p / "log.mat", ["--time", "data:0", "--q", "data:2", "--qd", "data:9",
                                                   "--u", "data:4"],
                                ["column 'data:9' (qd)", "index 9 is not a column (0-6)"]),
    "mat_matrix_without_index": (lambda p, log: scipy.io.savemat(p / "log.mat", {"time": _servo_matrix(log)})
                                 or p / "log.mat", [], ["variable 'time' (time) has shape (400, 7)", "time:INDEX"]),
    "mat_nan": (_mat_with_nan, ["--time", "data:0", "--q", "data:2", "--qd", "data:3", "--u", "data:4"],
                ["row 12, column 'data:3': nan is not finite"]),
    "mat_non_uniform_time": (lambda p, log: scipy.io.savemat(p / "log.mat", dict(
        log, time=np.concatenate((log["time"][:30], log["time"][30:] + 0.4 * TS)))) or p / "log.mat", [],
        ["row 31: time = ", "uniform"]),
    "mat_lengths_differ": (lambda p, log: scipy.io.savemat(p / "log.mat", dict(log, u=log["u"][:-3]))
                           or p / "log.mat", [], ["different lengths", "u 397"]),
    "mat_v73": (_v73, [], ["MATLAB v7.3 (HDF5) file", "'-v7'"]),
    "mat_empty": (lambda p, log: (p / "log.mat").write_bytes(b"") and p / "log.mat" or p / "log.mat", [],
                  ["the file is empty"]),
    "mat_not_matlab": (lambda p, log: (p / "log.mat").write_text("time,q\n0,1\n") and p / "log.mat", [],
                       ["cannot read it as a MATLAB file"]),
    "parquet_missing_column": (lambda p, log: _parquet(p / "log.parquet", {k: v for k, v in log.items() if k != "u"}),
                               [], ["column 'u' (u) is missing; columns found: time, q, qd"]),
    "parquet_null": (_parquet_with_null, [], ["row 50, column 'qd': nan is not finite"]),
    "parquet_text_column": (lambda p, log: _parquet(p / "log.parquet", dict(log, q=pa.array(["1"] * N_ROWS))),
                            [], ["column 'q' (q) has the type string, not a number"]),
    "parquet_time_jump": (lambda p, log: _parquet(p / "log.parquet", dict(
        log, time=np.where(np.arange(N_ROWS) == 200, log["time"] + 0.3 * TS, log["time"]))), [],
        ["row 201: time = 0.2003", "uniform"]),
    "parquet_single_row": (lambda p, log: _parquet(p / "log.parquet", {k: v[:1] for k, v in log.items()}), [],
                           ["a single data row"]),
    "parquet_not_parquet": (lambda p, log: (p / "log.parquet").write_text("time,q\n") and p / "log.parquet", [],
                            ["cannot read it as a Parquet file"]),
    "csv_index_out_of_range": (lambda p, log: _write(p / "log.csv", log), ["--u", "7"],
                               ["column index 7 (u) is out of range", "4 columns, indices 0-3"]),
    "csv_empty_field": (lambda p, log: (p / "log.csv").write_text('"time","q","qd","u"\n0,1,2,3\n0.001,1,,3\n')
                        and p / "log.csv", [], ["row 2 (line 3), column 'qd': cannot read '' as a number"]),
}


@pytest.mark.parametrize("case", list(BAD_FILES), ids=list(BAD_FILES))
def test_bad_file_is_refused(tmp_path, capsys, case):
    write, arguments, pieces = BAD_FILES[case]
    path = write(tmp_path, _log())
    out = tmp_path / "out.csv"
    code = main(["estimate", str(path), "--observer", "hpdob1", *arguments, "--output-file", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith(f"hpdob-fmu estimate: error: {path}: ") and err.count("\n") == 1, err
    for piece in pieces:
        assert piece in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


@pytest.mark.parametrize("arguments, message", [
    (["--observer", "dob,hpdob9"], "observer 'hpdob9' must be one of dob, hpdob1, hpdob2"),
    (["--observer", "dob", "--g", "0.1,x"], "'0.1,x' must be a number or a comma-separated list of numbers"),
], ids=["unknown_observer", "gain_list"])
def test_bad_lists_are_usage_errors(tmp_path, capsys, arguments, message):
    path = _write(tmp_path / "log.csv", _log())
    with pytest.raises(SystemExit) as exit_:
        main(["estimate", str(path), *arguments, "--output-file", str(tmp_path / "out.csv")])
    assert exit_.value.code == 2 and message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


@pytest.mark.parametrize("block_bytes", [256, 4096, 1 << 22], ids=["block256", "block4k", "default"])
def test_csv_fault_in_a_later_block_is_named_by_its_row(tmp_path, capsys, monkeypatch, block_bytes):
    """pyarrow reads blocks of text; the exact reader takes over at the refused block's first row."""
    monkeypatch.setattr("hpdob_fmu.estimation.log_formats.CSV_BLOCK_BYTES", block_bytes)
    log = _log()
    lines = [",".join(repr(float(log[k][i])) for k in log) for i in range(N_ROWS)]
    lines[336] = lines[336].replace(lines[336].split(",")[2], "1.0e", 1)
    path = tmp_path / "log.csv"
    path.write_text('"time","q","qd","u"\n' + "\n".join(lines) + "\n")
    assert main(["estimate", str(path), "--observer", "dob", "--output-file", str(tmp_path / "out.csv")]) == 1
    assert "row 337 (line 338), column 'qd': cannot read '1.0e' as a number" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


def test_numbers_pyarrow_refuses_are_read_by_the_exact_reader(tmp_path, monkeypatch):
    """pyarrow refuses ``1_0`` where float() reads 10: from that block on the file is read the slow way, the same."""
    monkeypatch.setattr("hpdob_fmu.estimation.log_formats.CSV_BLOCK_BYTES", 1024)
    log = dict(_log(), u=np.round(_simulated(seed=21)["u"] * 1e4))  # whole numbers, to be written as 1_234
    plain = _estimate(tmp_path, _write(tmp_path / "plain.csv", log), "--observer", "hpdob1", name="a.csv")
    lines = _write(tmp_path / "x.csv", log).read_text().splitlines()[1:]
    lines = [line if i < 100 else line.rpartition(",")[0] + "," + f"{int(log['u'][i]):_d}" for i, line in enumerate(lines)]
    assert sum("_" in line for line in lines) > 100  # the exact reader is needed
    spaced = _estimate(tmp_path, _write(tmp_path / "underscores.csv", log, lines), "--observer", "hpdob1", name="b.csv")
    assert spaced.read_text() == plain.read_text()
