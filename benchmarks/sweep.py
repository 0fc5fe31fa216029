"""Sweep throughput: cells/s on 1 and 2 local workers, one cell against one plain ``Master.run``,
reused FMU instances against loading per cell, and Dask against the local pool on the same sweep.

The sweep is the HPDOb2 loop of the paper's scenario over a stable part of the (gain x Jn/J) plane,
every cell of the full stop time, through the native FMI 2.0 FMUs (built into a temporary folder
unless ``--fmu-dir`` is given).  Results go to their own section of ``benchmarks/RESULTS.md``
(between the markers below) and to ``benchmarks/sweep.json``.

    python benchmarks/sweep.py              # 80 cells of 8 s (about 2 min on 2 quiet cores)
    python benchmarks/sweep.py --smoke      # 4 cells of 0.1 s, results printed only (CI)
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import resource
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from estimate_io import update_results  # noqa: E402

START, END = "<!-- sweep: start -->", "<!-- sweep: end -->"
TARGETS = {"speedup_2_workers": 1.7, "cell_over_master_run": 1.1}
FULL = dict(stop_time=8.0, gains=8, ratios=10, repeats=3)
SMOKE = dict(stop_time=0.1, gains=2, ratios=2, repeats=1)


def spec_text(stop_time: float, gains: int, ratios: int) -> str:
    return textwrap.dedent(f"""
        system = "hpdob2_g0.15"
        stop_time = {stop_time!r}
        [[axis]]
        name = "gain"
        parameters = ["observer.g_p", "observer.g_o"]
        linspace = [0.05, 0.15, {gains}]
        [[axis]]
        name = "Jn/J"
        parameters = ["observer.Jn", "controller.Jn"]
        times = "plant.J"
        linspace = [1.0, 4.0, {ratios}]
    """)


def timed_sweep(spec: Path, dest: Path, fmu_dir: Path, **executor) -> dict:
    """Wall time of one whole sweep (workers started, every cell run, table written)."""
    from hpdob_fmu.sweep.driver import run_sweep

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = run_sweep(spec, dest, fmu_dir=fmu_dir, progress=False, log=lambda line: None, **executor)
    seconds = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the pool's workers, ended with the sweep
    if out.statuses != {"ok": out.cells}:
        raise SystemExit(f"benchmark sweep: expected every cell ok, got {out.statuses}")
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return {"seconds": seconds, "cells": out.cells, "cells_per_s": out.cells / seconds, "worker_cpu_seconds": cpu}


def executors(spec: Path, work: Path, fmu_dir: Path, repeats: int) -> dict:
    """1 and 2 pool workers and Dask (2 workers), interleaved, ``repeats`` times each; medians."""
    from dask.distributed import LocalCluster

    runs = {"pool_1": [], "pool_2": [], "dask_2": []}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        for i in range(repeats):
            runs["pool_1"].append(timed_sweep(spec, work / f"p1_{i}", fmu_dir, workers=1))
            runs["pool_2"].append(timed_sweep(spec, work / f"p2_{i}", fmu_dir, workers=2))
            runs["dask_2"].append(timed_sweep(spec, work / f"d2_{i}", fmu_dir, scheduler=cluster.scheduler_address))
    out = {name: {"seconds": statistics.median(r["seconds"] for r in rs), "cells": rs[0]["cells"],
                  "worker_cpu_seconds": statistics.median(r["worker_cpu_seconds"] for r in rs),
                  "runs_seconds": [r["seconds"] for r in rs]}
           for name, rs in runs.items()}
    for r in out.values():
        r["cells_per_s"] = r["cells"] / r["seconds"]
    out["speedup_2_workers"] = out["pool_1"]["seconds"] / out["pool_2"]["seconds"]
    # what the speed-up would be with a core per worker: the work of each run over two cores
    out["cpu_bound_speedup_2_workers"] = 2 * out["pool_1"]["worker_cpu_seconds"] / out["pool_2"]["worker_cpu_seconds"]
    out["dask_over_pool"] = out["dask_2"]["seconds"] / out["pool_2"]["seconds"]
    out["dask_overhead_per_cell_ms"] = 1e3 * (out["dask_2"]["seconds"] - out["pool_2"]["seconds"]) / out["pool_2"]["cells"]
    return out


def one_cell(spec_path: Path, work: Path, fmu_dir: Path, repeats: int) -> dict:
    """One cell in a warm worker (reused instances; simulation alone and the whole row with the
    metrics), loading per cell, and one plain ``Master.run`` of the same cell: interleaved, medians
    of this process's CPU time (the wall times, also kept, move with the other jobs' load)."""
    from hpdob_fmu.cosim.master import Master
    from hpdob_fmu.sweep.cells import expand
    from hpdob_fmu.sweep.driver import context_of
    from hpdob_fmu.sweep.run import CellRunner
    from hpdob_fmu.sweep.spec import load

    spec = load(spec_path)
    cell = expand(spec)[0]
    context = context_of(spec, work, fmu_dir, "native2")
    reused, reloading = CellRunner(context), CellRunner(context, reuse=False)
    start_values = {p: cell[p] for p in context.swept}
    cases = {"master_run": lambda: Master(reused.system, start_values=start_values).run(stop_time=spec.stop_time,
                                                                                      progress=False),
             "cell_simulate": lambda: reused.simulate(cell), "cell_row": lambda: reused.run(cell),
             "cell_reloading": lambda: reloading.simulate(cell)}
    cpu = {name: [] for name in cases}
    wall = {name: [] for name in cases}
    try:
        reused.run(cell)  # warm: the worker's first cell loads the FMUs
        for _ in range(repeats):
            for name, case in cases.items():
                c0, t0 = time.process_time(), time.perf_counter()
                case()
                cpu[name].append(time.process_time() - c0)
                wall[name].append(time.perf_counter() - t0)
    finally:
        reused.close()
        reloading.close()
    out = {name: statistics.median(ts) for name, ts in cpu.items()}
    out["wall"] = {name: statistics.median(ts) for name, ts in wall.items()}
    out["steps"] = spec.n_steps
    out["repeats"] = repeats
    out["cell_over_master_run"] = out["cell_simulate"] / out["master_run"]
    out["row_over_master_run"] = out["cell_row"] / out["master_run"]
    out["reuse_speedup"] = out["cell_reloading"] / out["cell_simulate"]
    return out


def markdown(results: dict, command: str) -> str:
    e, c = results["executors"], results["cell"]
    verdict = lambda value, target, at_least: ("met" if (value >= target if at_least else value <= target)  # noqa: E731
                                               else "NOT met")
    lines = [START, "## Sweeps (`hpdob-fmu sweep`)", "",
             f"Measured {results['date']} with `{command}`: {e['pool_1']['cells']} cells of {results['stop_time']:g} s "
             f"({c['steps']} steps) of the HPDOb2 loop over a stable part of the (gain x Jn/J) plane, native FMI 2.0 "
             f"FMUs, {os.cpu_count()} cores; medians of {results['repeats']} interleaved runs.  Whole sweeps: workers "
             "started, every cell run, the table written (CSV as cells finish, Parquet at the end).", "",
             "| executor | time [s] | cells/s | worker CPU [s] |", "|---|---|---|---|"]
    for name, label in (("pool_1", "local pool, 1 worker"), ("pool_2", "local pool, 2 workers"),
                        ("dask_2", "Dask LocalCluster, 2 worker processes")):
        cpu = f"{e[name]['worker_cpu_seconds']:.2f}" if name != "dask_2" else "-"
        lines.append(f"| {label} | {e[name]['seconds']:.2f} | {e[name]['cells_per_s']:.2f} | {cpu} |")
    lines += ["",
              f"- 1 -> 2 workers: {e['speedup_2_workers']:.2f}x (target >= {TARGETS['speedup_2_workers']}: "
              f"{verdict(e['speedup_2_workers'], TARGETS['speedup_2_workers'], True)}); from the workers' CPU "
              f"time, with a free core per worker: {e['cpu_bound_speedup_2_workers']:.2f}x (2 x CPU of 1 worker / "
              "CPU of 2 workers: the second worker's start-up is the only extra work).",
              f"- Dask over the pool (2 workers each): {e['dask_over_pool']:.2f}x, "
              f"{e['dask_overhead_per_cell_ms']:+.0f} ms per cell.",
              "", "Single cells (CPU time of this process, medians; the wall times move with the load):", "",
              f"- One cell in a warm worker (FMU instances reset, not reloaded): {1e3 * c['cell_simulate']:.0f} ms "
              f"against {1e3 * c['master_run']:.0f} ms for a plain `Master.run` of the same cell (which extracts and "
              f"loads the FMUs): {c['cell_over_master_run']:.2f}x (target <= {TARGETS['cell_over_master_run']}: "
              f"{verdict(c['cell_over_master_run'], TARGETS['cell_over_master_run'], False)}); the whole row, metrics "
              f"and eigenvalues included, {1e3 * c['cell_row']:.0f} ms ({c['row_over_master_run']:.2f}x).",
              f"- Loading the FMUs per cell instead of resetting them: {1e3 * c['cell_reloading']:.0f} ms per cell, "
              f"{c['reuse_speedup']:.2f}x the reused cell.", "",
              f"Load average (1, 5, 15 min) at the start: {results['load_start']}, at the end: {results['load']}.  "
              f"Linux autogroup scheduling: {results['autogroup']}; with it on, the CPU is shared between sessions, "
              "not processes, so while other sessions keep the cores busy this benchmark's session (its parent and "
              "all its workers, the Dask ones included) gets its share whatever the number of workers, and the "
              "wall-time speed-up measures the other jobs; the CPU-time figure does not.  "
              "Worker CPU: user + system time of the pool's worker processes (Dask's are not children of the "
              "benchmark).  Raw numbers: `benchmarks/sweep.json`.", END]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="a tiny sweep, nothing written (CI)")
    parser.add_argument("--fmu-dir", type=Path, help="native FMI 2.0 FMUs to use (default: built into a temp folder)")
    args = parser.parse_args(argv)
    sizes = SMOKE if args.smoke else FULL
    with tempfile.TemporaryDirectory(prefix="hpdob-bench-sweep-") as folder:
        work = Path(folder)
        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            from hpdob_fmu.fmus.flavours import build

            fmu_dir = build("native2", work / "fmus")
        spec = work / "bench.toml"
        spec.write_text(spec_text(sizes["stop_time"], sizes["gains"], sizes["ratios"]))
        load_start = ", ".join(f"{v:.1f}" for v in os.getloadavg())
        results = {"load_start": load_start, "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                   "stop_time": sizes["stop_time"], "repeats": sizes["repeats"], "targets": TARGETS,
                   "cell": one_cell(spec, work, Path(fmu_dir).resolve(), max(sizes["repeats"], 7)),
                   "executors": executors(spec, work, Path(fmu_dir).resolve(), sizes["repeats"])}
    results["load"] = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    try:
        results["autogroup"] = "on" if Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1" else "off"
    except OSError:
        results["autogroup"] = "unknown"
    command = "python benchmarks/sweep.py" + (" --smoke" if args.smoke else "")
    section = markdown(results, command)
    if not args.smoke:
        update_results(ROOT / "benchmarks" / "RESULTS.md", section, START, END)
        (ROOT / "benchmarks" / "sweep.json").write_text(json.dumps(results, indent=1) + "\n")
    print(section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
