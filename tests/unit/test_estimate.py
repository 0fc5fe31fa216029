"""``hpdob-fmu estimate``: a recorded log through the vectorised observer equals the per-sample core;
bad logs and bad parameters are refused with one line naming the row/column, and no output file."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hpdob_fmu.cli import main
from hpdob_fmu.core.discretization import zoh_servo
from hpdob_fmu.core.observers import make_observer_params, start, step
from hpdob_fmu.atomic import PARTIAL_SUFFIX
from hpdob_fmu.estimation.logs import DEFAULT_CHUNK_ROWS, estimate_log, infer_sample_time

REPO = Path(__file__).resolve().parents[2]
J, B, TS, N_ROWS = 0.125, 0.045, 1e-3, 400

OBSERVERS = [  # (CLI arguments, order, g_o, g_p)
    (["--observer", "dob", "--g", "0.3"], 0, 0.3, None),
    (["--observer", "hpdob1", "--g-p", "0.25", "--g-o", "0.2"], 1, 0.2, 0.25),
    (["--observer", "hpdob2", "--g-p", "0.25", "--g-o", "0.2"], 2, 0.2, 0.25),
    (["--order", "3", "--g-p", "0.25", "--g-o", "0.2"], 3, 0.2, 0.25),
]
OBSERVER_IDS = ["dob", "hpdob1", "hpdob2", "order3"]


def _simulated(n=N_ROWS, seed=0):
    """Exact discrete servo x(k+1) = A x(k) + B (u(k) - tau(k)) driven by smooth random torques."""
    rng = np.random.default_rng(seed)
    m = zoh_servo(J, B, TS)
    t = np.arange(n) * TS
    smooth_noise = np.convolve(rng.standard_normal(n), np.ones(8) / 8, "same")
    u = 0.5 * np.sin(2 * np.pi * 3 * t + rng.uniform(0, 6)) + 0.05 * smooth_noise
    tau = 0.2 + 0.3 * np.sin(2 * np.pi * 5 * t) + 0.1 * (t >= 0.2)
    q, qd = np.zeros(n), np.zeros(n)
    q[0], qd[0] = 0.1, -0.2
    for k in range(n - 1):
        q[k + 1] = m.a11 * q[k] + m.a12 * qd[k] + m.b1 * (u[k] - tau[k])
        qd[k + 1] = m.a21 * q[k] + m.a22 * qd[k] + m.b2 * (u[k] - tau[k])
    return {"time": t, "q": q, "qd": qd, "u": u, "tau_d": tau}


def _lines(log):
    """Text rows of the columns ``log``, each value as its shortest round-trip repr."""
    return [",".join(repr(float(v)) for v in row) for row in zip(*log.values())]


def _write(path, log, lines=None):
    """CSV with FMPy's quoted header; ``lines`` (text rows) replaces the formatted data if given."""
    lines = _lines(log) if lines is None else lines
    path.write_text(",".join(f'"{name}"' for name in log) + "\n" + "".join(line + "\n" for line in lines))
    return path


def _per_sample(order, g_o, g_p, log, tau_hat_start):
    """The core's start/step with the alignment done here: the input at sample k is u[k-1]."""
    p = make_observer_params(0.125, 0.045, TS, g_o, g_p, order)
    q, qd, u = log["q"], log["qd"], log["u"]
    s = start(p, float(q[0]), float(qd[0]), tau_hat_start)
    rows = [(s.tau_hat, s.tau_hat_p, s.delta_hat)]
    for k in range(1, len(q)):
        s = step(p, s, float(q[k]), float(qd[k]), float(u[k - 1]))
        rows.append((s.tau_hat, s.tau_hat_p, s.delta_hat))
    return np.array(rows).T


def _read(path):
    header = path.read_text().splitlines()[0]
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _normwise(actual, expected):
    return np.linalg.norm(actual - expected) / np.linalg.norm(expected)


@pytest.mark.parametrize("arguments, order, g_o, g_p", OBSERVERS, ids=OBSERVER_IDS)
def test_estimate_equals_per_sample_core(tmp_path, capsys, arguments, order, g_o, g_p):
    log = _simulated(seed=order)
    path = _write(tmp_path / "log.csv", log)
    out = tmp_path / "out.csv"
    assert main(["estimate", str(path), *arguments, "--tau-hat-start", "0.05", "--output-file", str(out)]) == 0
    assert f"{N_ROWS} rows, Ts = 0.001 s" in capsys.readouterr().out
    header, got = _read(out)
    expected = _per_sample(order, g_o, g_p, log, tau_hat_start=0.05)
    names = ["time", "tau_hat"] + (["tau_hat_p", "delta_hat"] if order else [])
    assert header == ",".join(f'"{n}"' for n in names)
    np.testing.assert_array_equal(got[:, 0], log["time"])
    for j in range(1, len(names)):
        assert _normwise(got[:, j], expected[j - 1]) <= 1e-12, names[j]
    if order:  # the estimate is of the true disturbance: a sanity check of the alignment
        # 50 samples after the load step; with u[k] instead of u[k-1] this error is 0.028
        assert np.max(np.abs(got[250:, 1] - log["tau_d"][250:])) < 0.015


@pytest.mark.parametrize("chunk_rows", [2, 7, 64, 399, DEFAULT_CHUNK_ROWS], ids=lambda n: f"chunk{n}")
@pytest.mark.parametrize("order", [0, 2], ids=["dob", "hpdob2"])
def test_chunk_boundaries_do_not_matter(tmp_path, order, chunk_rows):
    path = _write(tmp_path / "log.csv", _simulated(seed=5))
    whole = estimate_log(path, tmp_path / "whole.csv", order=order)
    chunked = estimate_log(path, tmp_path / "chunked.csv", order=order, chunk_rows=chunk_rows)
    assert chunked.rows == whole.rows == N_ROWS and chunked.Ts == whole.Ts == TS
    assert (tmp_path / "chunked.csv").read_text() == (tmp_path / "whole.csv").read_text()


def test_hidden_chunk_rows_option_and_progress(tmp_path, capsys):
    path = _write(tmp_path / "log.csv", _simulated(seed=6))
    assert main(["estimate", str(path), "--observer", "hpdob1", "--output-file", str(tmp_path / "a.csv")]) == 0
    assert main(["estimate", str(path), "--observer", "hpdob1", "--chunk-rows", "5", "--progress",
                 "--output-file", str(tmp_path / "b.csv")]) == 0
    assert "estimate log.csv" in capsys.readouterr().err
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


@pytest.mark.parametrize("chunk_rows", ["7", str(DEFAULT_CHUNK_ROWS)], ids=["chunk7", "default"])
def test_applied_torque_column_is_used_unshifted(tmp_path, chunk_rows):
    """A co-simulation-like result: plant.u_applied at row k is u(k-1); extra columns, other names."""
    log = _simulated(seed=7)
    applied_u = np.concatenate(([0.0], log["u"][:-1]))
    cosim = {"time": log["time"], "controller.u": log["u"], "plant.qd": log["qd"], "plant.u_applied": applied_u,
             "plant.q": log["q"], "plant.tau_d": log["tau_d"]}
    plain, applied = tmp_path / "plain.csv", tmp_path / "applied.csv"
    log_path = _write(tmp_path / "log.csv", log)
    assert main(["estimate", str(log_path), "--observer", "hpdob2", "--output-file", str(plain)]) == 0
    assert main(["estimate", str(_write(tmp_path / "cosim.csv", cosim)), "--observer", "hpdob2",
                 "--columns", "q=plant.q", "qd=plant.qd", "u=plant.u_applied", "--u-is-applied",
                 "--chunk-rows", chunk_rows, "--output-file", str(applied)]) == 0
    assert applied.read_text() == plain.read_text()


FORMATS = {  # variant: (header line, line end, text of a non-numeric column, value format)
    "crlf": ('"time","q","qd","u"', "\r\n", "", "{}"),
    "bom_unquoted_header_blanks": ("\ufefftime, q , qd,u", "\n", "", "{}"),
    "quoted_values": ('"time","q","qd","u"', "\n", "", '"{}"'),
    "columns_reordered_with_text": ('"note","u","qd","time","q"', "\n", "text", "{}"),
}


@pytest.mark.parametrize("variant", list(FORMATS), ids=list(FORMATS))
def test_csv_variants_give_the_same_estimate(tmp_path, variant):
    log = {k: v for k, v in _simulated(seed=11).items() if k != "tau_d"}
    reference = estimate_log(_write(tmp_path / "log.csv", log), tmp_path / "reference.csv", order=1)
    header, newline, text, quoted = FORMATS[variant]
    names = [name.strip().strip('"').lstrip("\ufeff") for name in header.split(",")]
    rows = [[text if n == "note" else quoted.format(repr(float(log[n][k]))) for n in names] for k in range(N_ROWS)]
    path = tmp_path / "variant.csv"
    path.write_bytes((header + newline + "".join(",".join(r) + newline for r in rows)).encode())
    estimate_log(path, tmp_path / "variant_out.csv", order=1)
    assert (tmp_path / "variant_out.csv").read_text() == reference.output.read_text()


def _bad(log, row, column, text):
    """The log's text rows with the value of ``column`` at 1-based data ``row`` replaced by ``text``."""
    lines = _lines(log)
    fields = lines[row - 1].split(",")
    fields[list(log).index(column)] = text
    lines[row - 1] = ",".join(fields)
    return lines


def _shifted(time, row, by=0.3 * TS):
    time = time.copy()
    time[row - 1] += by
    return time


def _replaced_line(log, row, text):
    lines = _lines(log)
    lines[row - 1] = text(lines[row - 1])
    return lines


def _bad_case(name):
    """``(log columns or None for an empty file, text rows or None, extra CLI arguments)``."""
    log = {k: v for k, v in _simulated(seed=9).items() if k != "tau_d"}
    cases = {
        "missing_column": lambda: ({k: log[k] for k in ("time", "q", "u")}, None, []),
        "time_jump": lambda: (dict(log, time=_shifted(log["time"], 37)), None, []),
        "time_jump_late": lambda: (dict(log, time=_shifted(log["time"], 150)), None, []),
        "time_not_increasing": lambda: (dict(log, time=np.concatenate(([0.0], log["time"][:-1]))), None, []),
        "ts_mismatch": lambda: (log, None, ["--Ts", "0.002"]),
        "drift_against_given_ts": lambda: (dict(log, time=np.arange(N_ROWS) * (TS * (1 + 1.5e-8))), None,
                                           ["--Ts", "0.001"]),
        "nan_value": lambda: (log, _bad(log, 12, "qd", "nan"), []),
        "inf_time": lambda: (log, _bad(log, 200, "time", "inf"), []),
        "unparsable": lambda: (log, _bad(log, 20, "u", "abc"), []),
        "blank_line": lambda: (log, _replaced_line(log, 30, lambda line: ""), []),
        "short_row": lambda: (log, _replaced_line(log, 25, lambda line: line.rsplit(",", 1)[0]), []),
        "nan_after_time_jump": lambda: (log, _bad(dict(log, time=_shifted(log["time"], 40)), 50, "q", "nan"), []),
        "unparsable_after_time_jump": lambda: (log, _bad(dict(log, time=_shifted(log["time"], 45)), 60, "u", "x1"), []),
        "single_row": lambda: ({k: v[:1] for k, v in log.items()}, None, []),
        "header_only": lambda: ({k: v[:0] for k, v in log.items()}, None, []),
        "empty_file": lambda: (None, None, []),
    }
    return cases[name]()


BAD_LOGS = {  # case: what the one-line error must contain
    "missing_column": ["column 'qd' (qd) is missing", "columns found (line 1): time, q, u"],
    "time_jump": ["row 37 (line 38)", "time = 0.0363"],
    "time_jump_late": ["row 150 (line 151)", "uniform"],
    "time_not_increasing": ["row 2 (line 3)", "does not increase"],
    "ts_mismatch": ["Ts = 0.002 s was given", "sample time is 0.001 s"],
    "drift_against_given_ts": ["row 68 (line 69)", "t_0 + k Ts = 0.067", "Ts = 0.001 s"],
    "nan_value": ["row 12 (line 13), column 'qd': nan is not finite"],
    "inf_time": ["row 200 (line 201), column 'time': inf is not finite"],
    "unparsable": ["row 20 (line 21), column 'u': cannot read 'abc' as a number"],
    "blank_line": ["row 30 (line 31) is empty"],
    "short_row": ["row 25 (line 26) has 3 fields", "column 'u' (field 4) is missing"],
    "nan_after_time_jump": ["row 40 (line 41)", "time ="],
    "unparsable_after_time_jump": ["row 45 (line 46)", "time ="],
    "single_row": ["a single data row"],
    "header_only": ["no data rows"],
    "empty_file": ["the file is empty"],
}


@pytest.mark.parametrize("chunk_rows", ["7", str(DEFAULT_CHUNK_ROWS)], ids=["chunk7", "default"])
@pytest.mark.parametrize("case", list(BAD_LOGS), ids=list(BAD_LOGS))
def test_bad_log_is_refused(tmp_path, capsys, case, chunk_rows):
    data, lines, arguments = _bad_case(case)
    path = tmp_path / "log.csv"
    if data is None:
        path.write_text("")
    else:
        _write(path, data, lines)
    out = tmp_path / "out.csv"
    code = main(["estimate", str(path), "--observer", "hpdob2", "--chunk-rows", chunk_rows, *arguments,
                 "--output-file", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith(f"hpdob-fmu estimate: error: {path}: ") and err.count("\n") == 1, err
    for piece in BAD_LOGS[case]:
        assert piece in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


BAD_PARAMETERS = {  # case: (arguments, what the error must contain)
    "gain_out_of_range": (["--observer", "dob", "--g", "2.5"], "g = 2.5 must satisfy 0 < g < 2"),
    "predictor_gain": (["--observer", "hpdob1", "--g-p", "0"], "g_p = 0.0 must satisfy"),
    "dob_given_hpdob_gain": (["--observer", "dob", "--g-o", "0.2"], "the DOb takes --g"),
    "hpdob_given_dob_gain": (["--observer", "hpdob2", "--g", "0.2"], "an HPDOb takes --g-p and --g-o"),
    "no_observer": ([], "give --observer dob|hpdob1|hpdob2"),
    "observer_order_conflict": (["--observer", "hpdob1", "--order", "2"],
                                "--observer hpdob1 is order 1 but --order = 2"),
    "order_too_high": (["--order", "99"], "order = 99 must be an integer"),
    "negative_inertia": (["--observer", "dob", "--Jn", "-1"], "-1.0 must be > 0"),
    "bad_ts": (["--observer", "dob", "--Ts", "0"], "Ts = 0.0 must be > 0"),
    "column_mapping": (["--observer", "dob", "--columns", "x=plant.x"], "column mapping 'x=plant.x' must be KEY=NAME"),
    "time_tolerance": (["--observer", "dob", "--time-tolerance", "-1"], "time_tolerance = -1.0 must be > 0"),
    "gain_of_a_list_out_of_range": (["--observer", "dob,hpdob1", "--g", "0.1,2.5"], "g = 2.5 must satisfy"),
    "gains_of_an_absent_observer": (["--observer", "hpdob1,hpdob2", "--g", "0.1"], "the DOb's gain"),
    "scale_zero": (["--observer", "dob", "--scale", "q=0"], "scale q = 0.0 must be finite and non-zero"),
    "scale_key": (["--observer", "dob", "--scale", "w=2"], "scale factor 'w=2' must be KEY=FACTOR"),
    "steady_without_report": (["--observer", "dob", "--steady", "0:1"], "give --report DIR too"),
}


@pytest.mark.parametrize("case", list(BAD_PARAMETERS), ids=list(BAD_PARAMETERS))
def test_bad_parameters_are_refused(tmp_path, capsys, case):
    arguments, message = BAD_PARAMETERS[case]
    path = _write(tmp_path / "log.csv", _simulated(seed=3))
    code = main(["estimate", str(path), *arguments, "--output-file", str(tmp_path / "out.csv")])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


def test_output_that_is_the_log_is_refused(tmp_path, capsys):
    path = _write(tmp_path / "log.csv", _simulated(seed=3))
    before = path.read_text()
    assert main(["estimate", str(path), "--observer", "dob", "--output-file", str(path)]) == 1
    assert "is the log itself" in capsys.readouterr().err
    assert path.read_text() == before


def test_failure_late_leaves_an_existing_output_untouched(tmp_path, capsys):
    log = _simulated(seed=4)
    path = _write(tmp_path / "log.csv", log, _bad(log, 390, "q", "nan"))
    out = tmp_path / "out.csv"
    out.write_text("previous result\n")
    assert main(["estimate", str(path), "--observer", "dob", "--chunk-rows", "7", "--output-file", str(out)]) == 1
    assert "row 390 (line 391), column 'q'" in capsys.readouterr().err
    assert out.read_text() == "previous result\n"
    assert not out.with_name(out.name + PARTIAL_SUFFIX).exists()


def test_command_line_error_is_one_line_without_traceback(tmp_path):
    log = _simulated(seed=8)
    path = _write(tmp_path / "log.csv", log, _bad(log, 12, "qd", "nan"))
    out = tmp_path / "out.csv"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    done = subprocess.run([sys.executable, "-m", "hpdob_fmu", "estimate", str(path), "--observer", "hpdob1",
                           "--output-file", str(out)], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 1
    expected = f"hpdob-fmu estimate: error: {path}: row 12 (line 13), column 'qd': nan is not finite"
    assert done.stderr.splitlines() == [expected]
    assert "Traceback" not in done.stderr and done.stdout == ""
    assert not out.exists()


@pytest.mark.parametrize(
    "t0, Ts, n", [(0.0, 1e-4, 1000), (0.1, 1e-4, 1000), (1000.0, 1e-4, 1 << 18), (0.0, 1 / 3000, 500), (0.0, 0.125, 3)],
    ids=["1e-4", "t0=0.1", "t0=1000", "1/3000", "three_rows"],
)
def test_inferred_sample_time_is_the_intended_value(t0, Ts, n):
    time = t0 + np.arange(n) * Ts
    assert infer_sample_time(time) == pytest.approx(Ts, rel=1e-15, abs=0)
    if Ts != 1 / 3000:
        assert infer_sample_time(time) == Ts
