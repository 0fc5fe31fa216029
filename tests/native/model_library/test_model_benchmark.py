"""The observer micro-benchmark builds warning-free and prints one parsable line per order."""

from __future__ import annotations

import re
import subprocess

import pytest

from . import model_lib as cm

BENCHMARK = cm.REPO / "benchmarks" / "native" / "observer_step.c"
LINE = re.compile(r"order=(\d) ns_per_sample=(\S+) min=(\S+) max=(\S+) cpu_ns_per_sample=(\S+) calls=(\d+) runs=(\d+)")


def test_benchmark_runs_every_order_and_reports_its_medians(tmp_path):
    cc = cm.system_cc()
    if cc is None:
        pytest.skip("no system C compiler (cc) on PATH")
    exe = tmp_path / "observer_step"
    build = subprocess.run([cc, *cm.CFLAGS, "-I", str(cm.MODEL_LIBRARY_DIR), str(BENCHMARK), *map(str, cm.model_sources()),
                            "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert build.returncode == 0 and build.stderr == "", build.stderr
    run = subprocess.run([str(exe), "20000", "3"], capture_output=True, text=True, check=True)
    rows = [LINE.fullmatch(line) for line in run.stdout.splitlines()]
    assert all(rows) and [int(m.group(1)) for m in rows] == list(range(cm.MAX_ORDER + 1)), run.stdout
    for m in rows:
        median, low, high, cpu = map(float, m.group(2, 3, 4, 5))
        assert 0.0 < low <= median <= high and cpu > 0.0
        assert (int(m.group(6)), int(m.group(7))) == (20000, 3)
    assert subprocess.run([str(exe), "0"], capture_output=True).returncode == 2  # refuses a bad count
