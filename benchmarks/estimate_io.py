"""Throughput and peak memory of ``hpdob-fmu estimate`` end to end on large CSV and Parquet logs.

Writes generated logs (time, q, qd, u at Ts = 0.1 ms, full-precision values) of ``--rows`` rows and
a tenth of that, runs the command on each in a fresh subprocess (one observer, and three in one
pass), and records wall time, rows/s and the subprocess's peak RSS in its own section of
``benchmarks/RESULTS.md`` (between the markers below) and in ``benchmarks/estimate_io.json``.
Peak memory is flat when the two sizes give the same RSS.

    python benchmarks/estimate_io.py               # 10^7 and 10^6 rows (about 5 min on 2 cores)
    python benchmarks/estimate_io.py --smoke       # 10^5 rows, results printed only
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- estimate_io: start -->", "<!-- estimate_io: end -->"
TS = 1e-4
BLOCK = 1 << 20
CASES = [  # (log format, output format, observers)
    ("csv", "csv", "hpdob2"),
    ("csv", "csv", "dob,hpdob1,hpdob2"),
    ("parquet", "parquet", "hpdob2"),
    ("parquet", "parquet", "dob,hpdob1,hpdob2"),
    ("csv", "parquet", "hpdob2"),
]


def write_logs(folder: Path, rows: int) -> dict:
    """A CSV and a Parquet log of ``rows`` rows: a servo wandering under random torques, with noise."""
    rng = np.random.default_rng(0)
    paths = {"csv": folder / f"log_{rows}.csv", "parquet": folder / f"log_{rows}.parquet"}
    schema = pa.schema([(name, pa.float64()) for name in ("time", "q", "qd", "u")])
    with open(paths["csv"], "wb") as csv_file, pq.ParquetWriter(str(paths["parquet"]), schema) as parquet:
        csv_file.write(b'"time","q","qd","u"\n')
        q0 = 0.0
        for first in range(0, rows, BLOCK):
            n = min(BLOCK, rows - first)
            qd = np.sin(2 * np.pi * 0.5 * (first + np.arange(n)) * TS) + 3e-4 * rng.standard_normal(n)
            q = q0 + np.cumsum(qd) * TS
            q0 = float(q[-1])
            u = 0.2 + 0.05 * rng.standard_normal(n)
            table = pa.table([(first + np.arange(n)) * TS, q, qd, u], schema=schema)
            pa_csv.write_csv(table, csv_file, pa_csv.WriteOptions(include_header=False))
            parquet.write_table(table)
    return paths


def run_estimate(log: Path, output: Path, observers: str) -> dict:
    """One ``hpdob-fmu estimate`` in a subprocess: wall time and peak RSS (``wait4``)."""
    command = [sys.executable, "-m", "hpdob_fmu", "estimate", str(log), "--observer", observers,
               "--output-file", str(output), "--no-progress"]
    started = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    seconds = time.perf_counter() - started
    _, err = process.communicate()
    if status:
        raise RuntimeError(f"{' '.join(command)} failed: {err.decode()}")
    return {"seconds": seconds, "cpu_seconds": usage.ru_utime + usage.ru_stime, "peak_rss_mb": usage.ru_maxrss / 1024}


def measure(folder: Path, sizes) -> list:
    results = []
    for rows in sizes:
        logs = write_logs(folder, rows)
        for log_format, output_format, observers in CASES:
            output = folder / f"out.{output_format}"
            r = run_estimate(logs[log_format], output, observers)
            r.update(rows=rows, log=log_format, output=output_format, observers=observers,
                     rows_per_s=rows / r["seconds"], rows_per_cpu_s=rows / r["cpu_seconds"], log_mb=logs[log_format].stat().st_size / 2**20,
                     output_mb=output.stat().st_size / 2**20)
            output.unlink()
            print(f"{rows:>9} {log_format:>7} -> {output_format:<7} {observers:<18} {r['seconds']:7.2f} s "
                  f"{r['rows_per_s']:.3g} rows/s  {r['rows_per_cpu_s']:.3g} rows/CPU-s  {r['peak_rss_mb']:.0f} MB", flush=True)
            results.append(r)
        for path in logs.values():
            path.unlink()
    return results


def stages(folder: Path, rows: int) -> list:
    """In one process: reading the checked columns, and writing a 4-column table, per format."""
    from hpdob_fmu.estimation.log_formats import TableWriter
    from hpdob_fmu.estimation.logs import read_log

    logs = write_logs(folder, rows)
    out = []
    for log_format, path in logs.items():
        started = time.perf_counter()
        chunks = [c for c in read_log(path)][:4]  # keep a few chunks to write below
        out.append({"stage": f"read {log_format}", "rows_per_s": rows / (time.perf_counter() - started)})
        written, started = 0, time.perf_counter()
        writer = TableWriter(folder / f"w.{log_format}", ("time", "a", "b", "c"), log_format == "parquet")
        while written < rows:
            for c in chunks:
                writer.write((c.time, c.q, c.qd, c.u))
                written += c.time.size
        writer.close()
        out.append({"stage": f"write {log_format} (4 columns)", "rows_per_s": written / (time.perf_counter() - started)})
        (folder / f"w.{log_format}").unlink()
        path.unlink()
    for r in out:
        print(f"{r['stage']:<28} {r['rows_per_s']:.3g} rows/s", flush=True)
    return out


def markdown(results: list, info: dict, command: str) -> str:
    lines = [START, "## `estimate` end to end (log file to result file)", "",
             f"Measured {info['date']} with `{command}`. {info['machine']}; pyarrow {info['pyarrow']}, polars {info['polars']}. "
             "One run each in a fresh subprocess (wall time including Python start-up and imports); "
             "CPU: user + system time of that subprocess (all its threads), less sensitive than the wall time to "
             "other jobs on a shared machine; peak RSS of that subprocess. Logs: time, q, qd, u, full-precision values, Ts = 0.1 ms.", "",
             "| rows | log | output | observers | time [s] | rows/s | CPU [s] | rows/CPU-s | peak RSS [MB] | log [MB] | output [MB] |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['rows']} | {r['log']} | {r['output']} | {r['observers']} | {r['seconds']:.2f} | "
                     f"{r['rows_per_s']:.3g} | {r['cpu_seconds']:.2f} | {r['rows_per_cpu_s']:.3g} | {r['peak_rss_mb']:.0f} | {r['log_mb']:.0f} | {r['output_mb']:.0f} |")
    lines += ["", f"Stages alone ({info['stage_rows']} rows, in one process):", "",
              "| stage | rows/s |", "|---|---|"]
    lines += [f"| {r['stage']} | {r['rows_per_s']:.3g} |" for r in info["stages"]]
    lines += ["", f"Load average during the run (1, 5, 15 min, at its end): {info['load']}.", "",
              "Raw numbers: `benchmarks/estimate_io.json`.", END]
    return "\n".join(lines)


def update_results(path: Path, section: str, start: str = START, end: str = END) -> None:
    """Replace this benchmark's section of ``path`` (or append it), leaving the rest as it is
    (``start``, ``end``: the markers of the section, another benchmark script's for its own)."""
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    if start in text and end in text:
        before, _, rest = text.partition(start)
        _, _, after = rest.partition(end)
        text = before + section + after
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    path.write_text(text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=10**7, help="rows of the large logs (default: 10^7)")
    parser.add_argument("--smoke", action="store_true", help="10^5 rows, nothing written")
    parser.add_argument("--dir", type=Path, help="scratch folder for the logs (default: a temporary one)")
    args = parser.parse_args(argv)
    rows = 10**5 if args.smoke else args.rows
    sizes = [rows] if args.smoke else [rows, rows // 10]
    with tempfile.TemporaryDirectory(prefix="hpdob-estimate-io-", dir=args.dir) as folder:
        results = measure(Path(folder), sizes)
        stage_rows = sizes[-1]
        stage_results = stages(Path(folder), stage_rows)
    import numpy
    import polars
    import scipy

    info = {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; Python "
                       f"{platform.python_version()}, numpy {numpy.__version__}, scipy {scipy.__version__}",
            "pyarrow": pa.__version__, "polars": polars.__version__, "stages": stage_results, "stage_rows": stage_rows,
            "load": ", ".join(f"{v:.1f}" for v in os.getloadavg())}
    command = "python benchmarks/estimate_io.py" + ("" if args.rows == 10**7 else f" --rows {args.rows}")
    section = markdown(results, info, command)
    if not args.smoke:
        update_results(ROOT / "benchmarks" / "RESULTS.md", section)
        (ROOT / "benchmarks" / "estimate_io.json").write_text(json.dumps(dict(info, results=results), indent=1) + "\n")
    print(section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
