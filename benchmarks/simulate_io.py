"""``hpdob-fmu simulate`` end to end as a user runs it, against the master's loop alone, per flavour
and result format, and the peak memory of a long run streamed to Parquet.

Every figure comes from a fresh subprocess, measured with ``wait4`` (wall time, user + system CPU
time of all its threads, peak RSS); the cases are interleaved over ``--repeats`` rounds and the
medians are compared, all in one run of this script:

- the HPDOb2 loop (``models/hpdob2_g0.15.ssd``) for 30 s (300 001 rows of 13 outputs recorded every
  step) on native FMI 2.0 FMUs: ``simulate`` to CSV and to Parquet, and the master's ``run`` alone
  (timed inside the subprocess, no file);
- the same loop for 3 s to CSV on native FMI 2.0 and on PythonFMU FMUs;
- 10^6 and 10^7 macro steps (100 s and 1000 s) recorded every step to Parquet: the peak RSS.

Results go to their own section of ``benchmarks/RESULTS.md`` (between the markers below) and to
``benchmarks/simulate_io.json``.  ``--stages`` measures the writers alone instead (their own
section and ``benchmarks/simulate_io_stages.json``): the CPU time of writing the 300 001 rows of
the 30 s run, in one process, with FMPy's ``write_csv`` (what ``simulate`` used before) and with
this package's writer in each format.

    python benchmarks/simulate_io.py              # about 10 min on 2 idle cores
    python benchmarks/simulate_io.py --stages     # about 1 min
    python benchmarks/simulate_io.py --smoke      # 1 round, short runs, results printed only
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from estimate_io import update_results  # noqa: E402 - the shared RESULTS.md section writer

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- simulate_io: start -->", "<!-- simulate_io: end -->"
STAGES_START, STAGES_END = "<!-- simulate_io stages: start -->", "<!-- simulate_io stages: end -->"
MODEL = ROOT / "models" / "hpdob2_g0.15.ssd"
LOOP_ALONE = """
import sys, time
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.system import read_ssd
master = Master(read_ssd(sys.argv[1], fmu_dir=sys.argv[2]))
started, cpu = time.perf_counter(), time.process_time()
rows = master.run(stop_time=float(sys.argv[3]), progress=False)
print(time.perf_counter() - started, time.process_time() - cpu, len(rows))
"""


def run_child(command) -> dict:
    """A subprocess measured by ``wait4``: wall time, CPU (user + system), peak RSS in MB."""
    started = time.perf_counter()
    process = subprocess.Popen([str(c) for c in command], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(process.pid, 0)
    seconds = time.perf_counter() - started
    out = process.stdout.read().decode()
    process.stdout.close()
    if status:
        raise RuntimeError(f"{' '.join(map(str, command))} failed (status {status})")
    return {"seconds": seconds, "cpu_seconds": usage.ru_utime + usage.ru_stime, "peak_rss_mb": usage.ru_maxrss / 1024,
            "stdout": out}


def simulate(fmu_dir: Path, stop: float, output: Path) -> list:
    return [sys.executable, "-m", "hpdob_fmu", "simulate", MODEL, "--fmu-dir", fmu_dir, "--stop-time", stop,
            "--output-file", output, "--no-progress"]


def build(flavour: str, dest: Path) -> Path:
    subprocess.run([sys.executable, "-m", "hpdob_fmu", "build", "--dest", str(dest), "--flavour", flavour],
                   check=True, capture_output=True)
    return dest


def cases(dirs: dict, folder: Path, long_stop: float, short_stop: float) -> dict:
    """name -> command of every interleaved case."""
    native, python = dirs["native2"], dirs["pythonfmu"]
    return {
        "loop alone, native2, 30 s": [sys.executable, "-c", LOOP_ALONE, MODEL, native, long_stop],
        "simulate, native2, 30 s, CSV": simulate(native, long_stop, folder / "long.csv"),
        "simulate, native2, 30 s, Parquet": simulate(native, long_stop, folder / "long.parquet"),
        "simulate, native2, 30 s, MAT": simulate(native, long_stop, folder / "long.mat"),
        "simulate, native2, 3 s, CSV": simulate(native, short_stop, folder / "short_native.csv"),
        "simulate, pythonfmu, 3 s, CSV": simulate(python, short_stop, folder / "short_python.csv"),
    }


def machine_info(repeats: int, load_start: str) -> dict:
    import numpy
    import polars
    import pyarrow

    return {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; Python "
                       f"{platform.python_version()}, numpy {numpy.__version__}, polars {polars.__version__}, "
                       f"pyarrow {pyarrow.__version__}",
            "repeats": repeats, "load_start": load_start, "load_end": ", ".join(f"{v:.1f}" for v in os.getloadavg())}


def ratios(medians: dict) -> list:
    """(figure, value, target) rows of the issue's targets table."""
    m = medians
    rows = []
    for what in ("seconds", "cpu_seconds"):
        label = "wall" if what == "seconds" else "CPU"
        loop = m["loop alone, native2, 30 s"]["loop_seconds" if what == "seconds" else "loop_cpu_seconds"]
        rows += [
            (f"whole simulate / the master's loop alone, native2, 300 001 rows CSV ({label})",
             m["simulate, native2, 30 s, CSV"][what] / loop, "<= 3x"),
            (f"whole process, PythonFMU / native2, 3 s loop CSV ({label})",
             m["simulate, pythonfmu, 3 s, CSV"][what] / m["simulate, native2, 3 s, CSV"][what], ">= 10x faster"),
            (f"CSV / Parquet end to end, 30 s native2 ({label})",
             m["simulate, native2, 30 s, CSV"][what] / m["simulate, native2, 30 s, Parquet"][what], ">= 2x faster"),
        ]
    rows.append(("whole simulate / the loop alone's whole process, native2, 30 s CSV (wall)",
                 m["simulate, native2, 30 s, CSV"]["seconds"] / m["loop alone, native2, 30 s"]["seconds"], ""))
    return rows


def markdown(medians: dict, memory: list, info: dict, command: str) -> str:
    lines = [START, "## `simulate` end to end (the HPDOb2 loop to a result file)", "",
             f"Measured {info['date']} with `{command}`. {info['machine']}; load average {info['load_start']} at "
             f"the start, {info['load_end']} at the end (1, 5, 15 min). Each case in a fresh subprocess, "
             f"{info['repeats']} interleaved rounds, medians; CPU: user + system time of the subprocess (all its "
             "threads, the result writer's included); the loop alone is `Master.run` timed inside its process "
             "(no file written).", "",
             "| case | wall [s] | CPU [s] | peak RSS [MB] | loop alone: wall, CPU [s] |", "|---|---|---|---|---|"]
    for name, r in medians.items():
        loop = f"{r['loop_seconds']:.3f}, {r['loop_cpu_seconds']:.3f}" if "loop_seconds" in r else ""
        lines.append(f"| {name} | {r['seconds']:.2f} | {r['cpu_seconds']:.2f} | {r['peak_rss_mb']:.0f} | {loop} |")
    lines += ["", "| figure | measured | target |", "|---|---|---|"]
    lines += [f"| {name} | {value:.2f}x | {target} |" for name, value, target in ratios(medians)]
    lines += ["", "Peak RSS, macro steps recorded every step to Parquet (native2, one run each):", "",
              "| macro steps | rows | wall [s] | CPU [s] | peak RSS [MB] | file [MB] |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['steps']:.0e} | {r['steps'] + 1} | {r['seconds']:.1f} | {r['cpu_seconds']:.1f} | "
              f"{r['peak_rss_mb']:.0f} | {r['file_mb']:.0f} |" for r in memory]
    lines += ["", "Raw numbers: `benchmarks/simulate_io.json`.", END]
    return "\n".join(lines)


def stages(folder: Path, native: Path, repeats: int) -> list:
    """CPU seconds (this process, all threads) of writing the 30 s run's rows, per writer; medians."""
    from fmpy.util import write_csv

    from hpdob_fmu.cosim.master import Master
    from hpdob_fmu.cosim.results import write_result
    from hpdob_fmu.cosim.system import read_ssd

    result = Master(read_ssd(MODEL, fmu_dir=native)).run(stop_time=30.0, progress=False)
    writers = {"fmpy.util.write_csv (before)": lambda: write_csv(folder / "fmpy.csv", result)}
    writers.update({f"write_result {suffix}": (lambda suffix=suffix: write_result(folder / f"ours{suffix}", result))
                    for suffix in (".csv", ".parquet", ".mat")})
    for write in writers.values():  # load the libraries before timing
        write()
    times = {name: [] for name in writers}
    for _ in range(repeats):
        for name, write in writers.items():
            started = time.process_time()
            write()
            times[name].append(time.process_time() - started)
    if (folder / "fmpy.csv").read_bytes() != (folder / "ours.csv").read_bytes():
        raise RuntimeError("the CSV writer's bytes differ from fmpy.util.write_csv's")
    out = [{"writer": name, "rows": len(result), "cpu_seconds": statistics.median(t), "rows_per_cpu_s":
            len(result) / statistics.median(t)} for name, t in times.items()]
    for r in out:
        print(f"{r['writer']:<32} {r['cpu_seconds']:6.3f} s CPU {r['rows_per_cpu_s']:.3g} rows/CPU-s", flush=True)
    return out


def stages_markdown(results: list, info: dict, command: str) -> str:
    before = results[0]["cpu_seconds"]
    lines = [STAGES_START, "## The result writers alone (300 001 rows x 13 outputs of the 30 s HPDOb2 run)", "",
             f"Measured {info['date']} with `{command}`. {info['machine']}; load average {info['load_start']} at "
             f"the start, {info['load_end']} at the end. CPU time of this process (all threads: polars formats in "
             f"parallel), medians of {info['repeats']}; the CSV files of both writers are checked to be the same "
             "bytes.", "", "| writer | CPU [s] | rows/CPU-s | speed-up over fmpy.util.write_csv |", "|---|---|---|---|"]
    lines += [f"| {r['writer']} | {r['cpu_seconds']:.3f} | {r['rows_per_cpu_s']:.3g} | {before / r['cpu_seconds']:.1f}x |"
              for r in results]
    lines += ["", "Raw numbers: `benchmarks/simulate_io_stages.json`.", STAGES_END]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds (default: 3)")
    parser.add_argument("--smoke", action="store_true", help="1 round, 1 s and 0.1 s runs, 10^5 steps; nothing written")
    parser.add_argument("--dir", type=Path, help="scratch folder (default: a temporary one)")
    parser.add_argument("--stages", action="store_true", help="the writers alone, in this process (module docstring)")
    args = parser.parse_args(argv)
    repeats = 1 if args.smoke else args.repeats
    if args.stages:
        load_start = ", ".join(f"{v:.1f}" for v in os.getloadavg())
        with tempfile.TemporaryDirectory(prefix="hpdob-simulate-io-", dir=args.dir) as tmp:
            results = stages(Path(tmp), build("native2", Path(tmp) / "native2"), repeats)
        info = machine_info(repeats, load_start)
        section = stages_markdown(results, info, "python benchmarks/simulate_io.py --stages"
                                  + ("" if repeats == 3 else f" --repeats {repeats}"))
        if not args.smoke:
            update_results(ROOT / "benchmarks" / "RESULTS.md", section, STAGES_START, STAGES_END)
            (ROOT / "benchmarks" / "simulate_io_stages.json").write_text(json.dumps(dict(info, results=results),
                                                                                   indent=1) + "\n")
        print(section)
        return 0
    long_stop, short_stop = (1.0, 0.1) if args.smoke else (30.0, 3.0)
    memory_steps = [10**5] if args.smoke else [10**6, 10**7]
    load_start = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    with tempfile.TemporaryDirectory(prefix="hpdob-simulate-io-", dir=args.dir) as tmp:
        folder = Path(tmp)
        dirs = {f: build(f, folder / f) for f in ("native2", "pythonfmu")}
        runs: dict = {}
        for round_ in range(repeats):
            for name, command in cases(dirs, folder, long_stop, short_stop).items():
                r = run_child(command)
                if name.startswith("loop alone"):
                    r["loop_seconds"], r["loop_cpu_seconds"] = map(float, r["stdout"].split()[:2])
                runs.setdefault(name, []).append(r)
                print(f"round {round_ + 1}: {name:<36} {r['seconds']:6.2f} s wall {r['cpu_seconds']:6.2f} s CPU "
                      f"{r['peak_rss_mb']:5.0f} MB", flush=True)
        memory = []
        for steps in memory_steps:
            out = folder / f"m{steps}.parquet"
            r = run_child(simulate(dirs["native2"], steps * 1e-4, out))
            r.update(steps=steps, file_mb=out.stat().st_size / 2**20)
            out.unlink()
            memory.append(r)
            print(f"{steps:.0e} steps to Parquet: {r['seconds']:.1f} s, peak RSS {r['peak_rss_mb']:.0f} MB", flush=True)
    keys = ("seconds", "cpu_seconds", "peak_rss_mb", "loop_seconds", "loop_cpu_seconds")
    medians = {name: {k: statistics.median(r[k] for r in rs) for k in keys if k in rs[0]} for name, rs in runs.items()}
    info = machine_info(repeats, load_start)
    command = "python benchmarks/simulate_io.py" + ("" if repeats == 3 else f" --repeats {repeats}")
    section = markdown(medians, memory, info, command)
    if not args.smoke:
        update_results(ROOT / "benchmarks" / "RESULTS.md", section, START, END)
        raw = {name: [{k: v for k, v in r.items() if k != "stdout"} for r in rs] for name, rs in runs.items()}
        (ROOT / "benchmarks" / "simulate_io.json").write_text(
            json.dumps(dict(info, medians=medians, runs=raw, memory=[{k: v for k, v in r.items() if k != "stdout"}
                                                                        for r in memory]), indent=1) + "\n")
    print(section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
