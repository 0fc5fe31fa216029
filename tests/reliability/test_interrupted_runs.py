"""Ctrl-C at random points of ``simulate``, ``sweep`` and ``estimate`` (a real SIGINT to a real process).

Each run starts over an existing output; whenever the signal lands, the output afterwards is the old
file or the complete new one (byte-identical to an uninterrupted run), the rows kept are a valid
partial file that the command names, nothing is torn, no ``.partial`` file is left, there is no
traceback, and a result that was complete before the Ctrl-C is named in the message.  (A signal that
arrives before the interpreter has installed its handler, or after the command during the
interpreter's shutdown, ends the process by the signal, status -2, with nothing on stderr; the output
is then the old one or the complete one named on stdout, checked like the others.)  The signal
times are drawn (seeded) over the length of an uninterrupted run of the same command, measured
first; the CI run draws a few, ``-m slow`` many more.
"""

from __future__ import annotations

import subprocess
import time
from pathlib import Path
from typing import List, Tuple

import numpy as np
import pytest

from hpdob_fmu.sweep import table
from .reliability_helpers import MODELS, hpdob_fmu_command

OLD = b"an older result that must survive unless replaced whole\n"
CI_RUNS, SLOW_RUNS = 1, 10
KILLED = -subprocess.signal.SIGINT
"""Status of a process ended by the signal itself: when it lands before the interpreter has installed
its handler (nothing of the command ran: stderr empty, the old output left) or after the command ended,
during the interpreter's shutdown (the result complete, and named on stdout)."""


def _run(command: List[str], cwd: Path) -> Tuple[float, subprocess.CompletedProcess]:
    started = time.monotonic()
    done = subprocess.run(command, cwd=cwd, capture_output=True, timeout=600)
    assert done.returncode == 0, done.stderr.decode(errors="replace")
    return time.monotonic() - started, done


def _interrupted(command: List[str], cwd: Path, delay: float) -> Tuple[int, str]:
    """Start ``command``, send SIGINT after ``delay`` s (unless it ended first); exit status and the
    output (stderr, then stdout if the process was ended by the signal itself)."""
    process = subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        process.wait(timeout=delay)  # returns early if the command ends first
    except subprocess.TimeoutExpired:
        process.send_signal(subprocess.signal.SIGINT)
    try:
        out, err = process.communicate(timeout=600)
    finally:
        process.kill()
    if process.returncode == -subprocess.signal.SIGINT:
        assert err == b"", err  # never a traceback
        return process.returncode, out.decode(errors="replace")
    return process.returncode, err.decode(errors="replace")


def _check_messages(status: int, err: str) -> None:
    if status == KILLED:  # before Python installed its handler, or after the command, at shutdown
        return
    assert status in (0, 130), f"exit {status}: {err}"
    assert "Traceback" not in err and "internal error" not in err, err
    assert all(line.startswith("hpdob-fmu") for line in err.splitlines() if line.strip()), err


def _delays(seed: int, runs: int, length: float) -> List[float]:
    return list(np.random.default_rng(seed).uniform(0.05 * length, 1.1 * length, runs))


def _runs(request) -> int:
    return SLOW_RUNS if request.node.get_closest_marker("slow") else CI_RUNS


def _simulate(tmp_path, fmu_dir, runs, seed):
    command = hpdob_fmu_command("simulate", MODELS / "pd.ssd", "--fmu-dir", fmu_dir, "--stop-time", "0.5",
                                "--output-interval", "0.001", "--output-file", "out.csv", "--plot", "out.png")
    reference = tmp_path / "reference"
    reference.mkdir()
    length, _ = _run(command, reference)
    complete = (reference / "out.csv").read_bytes()
    rows = complete.splitlines(keepends=True)
    for i, delay in enumerate(_delays(seed, runs, length)):
        folder = tmp_path / f"run{i}"
        folder.mkdir()
        (folder / "out.csv").write_bytes(OLD)
        status, err = _interrupted(command, folder, delay)
        _check_messages(status, err)
        result = (folder / "out.csv").read_bytes()
        assert result in (OLD, complete), f"torn result after {delay:.2f} s: {err}"
        if status == 0:
            assert result == complete
        elif result == complete:  # finished before the Ctrl-C: said so (on stdout if killed at shutdown)
            assert "out.csv" in (err.splitlines()[-1] if status == 130 else err), err
        kept = folder / "out_interrupted.csv"
        if kept.exists():  # the rows up to the Ctrl-C, a prefix of the complete result, named
            lines = kept.read_bytes().splitlines(keepends=True)
            assert 1 < len(lines) <= len(rows) and lines == rows[:len(lines)], err
            assert "out_interrupted.csv" in err
        assert not list(folder.glob("*.partial")), err


def _sweep(tmp_path, fmu_dir, runs, seed):
    spec = tmp_path / "sweep.toml"
    spec.write_text('system = "hpdob2_g0.15"\nstop_time = 0.01\n[[axis]]\nname = "gain"\n'
                    'parameters = ["observer.g_p", "observer.g_o"]\nvalues = [0.1, 0.2, 0.3, 0.4]\n')
    command = hpdob_fmu_command("sweep", spec, "--dest", "out", "--workers", "0", "--fmu-dir", fmu_dir)
    reference = tmp_path / "reference"
    reference.mkdir()
    length, _ = _run(command, reference)
    complete = {row[0]: row for row in table.rows(reference / "out" / table.CSV_NAME)}
    for i, delay in enumerate(_delays(seed, runs, length)):
        folder = tmp_path / f"run{i}"
        folder.mkdir()
        status, err = _interrupted(command, folder, delay)
        _check_messages(status, err)
        csv = folder / "out" / table.CSV_NAME
        if csv.exists():
            assert not table.has_torn_row(csv), err
            rows = table.rows(csv)  # refuses a row of another width
            assert all(complete[row[0]] == row for row in rows), err  # every row is the finished cell's
            if status == 130:
                assert f"{len(rows) - 1} finished cells are rows of" in err, err
        assert not list(folder.rglob("*.partial")), err
        _run(command, folder)  # the same command resumes: the table is then the uninterrupted one's
        assert sorted(table.rows(csv)[1:]) == sorted(list(complete.values())[1:])


def _estimate(tmp_path, runs, seed):
    n = 200_000
    rng = np.random.default_rng(5)
    t = np.arange(n) * 1e-3
    log = tmp_path / "log.csv"
    import polars as pl

    pl.DataFrame({"time": t, "q": np.sin(t) + 1e-4 * rng.standard_normal(n), "qd": np.cos(t),
                  "u": rng.standard_normal(n)}).write_csv(log)
    command = hpdob_fmu_command("estimate", log, "--observer", "dob,hpdob1,hpdob2", "--output-file", "est.csv",
                                "--chunk-rows", "20000")
    reference = tmp_path / "reference"
    reference.mkdir()
    length, _ = _run(command, reference)
    complete = (reference / "est.csv").read_bytes()
    for i, delay in enumerate(_delays(seed, runs, length)):
        folder = tmp_path / f"run{i}"
        folder.mkdir()
        (folder / "est.csv").write_bytes(OLD)
        status, err = _interrupted(command, folder, delay)
        _check_messages(status, err)
        result = (folder / "est.csv").read_bytes()
        assert result in (OLD, complete), f"torn estimate after {delay:.2f} s: {err}"
        if status == 0 or result == complete:
            assert result == complete and (status == 0 or "est.csv" in err), err
        assert not list(folder.glob("*.partial")), err


@pytest.mark.parametrize("command", ["simulate", "sweep", "estimate"])
def test_ctrl_c_at_random_points(command, tmp_path, fmu_dir, request):
    runs = _runs(request)
    if command == "simulate":
        _simulate(tmp_path, fmu_dir, runs, seed=1)
    elif command == "sweep":
        _sweep(tmp_path, fmu_dir, runs, seed=2)
    else:
        _estimate(tmp_path, runs, seed=3)


@pytest.mark.slow
@pytest.mark.parametrize("command", ["simulate", "sweep", "estimate"])
def test_ctrl_c_at_many_random_points(command, tmp_path, fmu_dir, request):
    test_ctrl_c_at_random_points(command, tmp_path, fmu_dir, request)
