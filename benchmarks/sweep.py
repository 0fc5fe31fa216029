"""Sweep throughput: cells/s on 1 and 2 local workers and on 1 and 2 workers of a Dask cluster of
separate processes, one cell against one plain ``Master.run``, reused FMU instances against loading
per cell, and the client's peak memory over 500 and 5 000 short cells on the cluster.

The sweep is the HPDOb2 loop of the paper's scenario over a stable part of the (gain x Jn/J) plane,
every cell of the full stop time, through the native FMI 2.0 FMUs (built into a temporary folder
unless ``--fmu-dir`` is given).  The cluster is :class:`hpdob_fmu.sweep.process_cluster.ProcessCluster`:
``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, each in a folder of its own, the
FMUs sent to them as bytes; the workers' CPU time is read from ``/proc`` (they are not children of
the client).  The memory runs are ``hpdob-fmu sweep --scheduler`` in a subprocess each, whose peak
RSS ``wait4`` reports.  Results go to their own section of ``benchmarks/RESULTS.md`` (between the
markers below) and to ``benchmarks/sweep.json``.

    python benchmarks/sweep.py              # 80 cells of 8 s, then 500 and 5 000 cells of 1 ms (10 to 15 min)
    python benchmarks/sweep.py --smoke      # 4 cells of 0.1 s, 20 and 200 of 1 ms, results printed only
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from estimate_io import update_results  # noqa: E402

START, END = "<!-- sweep: start -->", "<!-- sweep: end -->"
TARGETS = {"speedup_2_workers": 1.7, "cell_over_master_run": 1.1, "rss_growth_10x_cells": 1.2}
FULL = dict(stop_time=8.0, gains=8, ratios=10, repeats=3, scale=(500, 5000))
SMOKE = dict(stop_time=0.1, gains=2, ratios=2, repeats=1, scale=(20, 200))
SHORT_STOP = 0.001
"""Stop time of the cells of the memory runs (10 steps): the client's work per cell dominates."""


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


def worker_cpu_seconds(cluster) -> float:
    """User + system CPU time so far of the cluster's live worker processes (``/proc/PID/stat``)."""
    ticks = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for process in cluster.workers:
        fields = Path(f"/proc/{process.pid}/stat").read_text().rpartition(")")[2].split()
        total += (int(fields[11]) + int(fields[12])) / ticks  # utime, stime (fields 14, 15 of proc(5))
    return total


def executors(spec: Path, work: Path, fmu_dir: Path, repeats: int) -> dict:
    """1 and 2 pool workers, and clusters of 1 and 2 separate worker processes, interleaved,
    ``repeats`` times each; medians."""
    from hpdob_fmu.sweep.process_cluster import ProcessCluster

    runs = {"pool_1": [], "pool_2": [], "cluster_1": [], "cluster_2": []}
    with ProcessCluster(work / "cluster1", workers=1) as one, ProcessCluster(work / "cluster2", workers=2) as two:
        clusters = {"cluster_1": one, "cluster_2": two}
        for i in range(repeats):
            runs["pool_1"].append(timed_sweep(spec, work / f"p1_{i}", fmu_dir, workers=1))
            runs["pool_2"].append(timed_sweep(spec, work / f"p2_{i}", fmu_dir, workers=2))
            for name, cluster in clusters.items():
                before = worker_cpu_seconds(cluster)
                run = timed_sweep(spec, work / f"{name}_{i}", fmu_dir, scheduler=str(cluster.scheduler_file))
                run["worker_cpu_seconds"] = worker_cpu_seconds(cluster) - before
                runs[name].append(run)
    out = {name: {"seconds": statistics.median(r["seconds"] for r in rs), "cells": rs[0]["cells"],
                  "worker_cpu_seconds": statistics.median(r["worker_cpu_seconds"] for r in rs),
                  "runs_seconds": [r["seconds"] for r in rs]}
           for name, rs in runs.items()}
    for r in out.values():
        r["cells_per_s"] = r["cells"] / r["seconds"]
    for kind in ("pool", "cluster"):
        one, two = out[f"{kind}_1"], out[f"{kind}_2"]
        out[f"{kind}_speedup_2_workers"] = one["seconds"] / two["seconds"]
        # what the speed-up would be with a core per worker: the work of each run over two cores
        out[f"{kind}_cpu_bound_speedup_2_workers"] = 2 * one["worker_cpu_seconds"] / two["worker_cpu_seconds"]
    out["cluster_over_pool"] = out["cluster_2"]["seconds"] / out["pool_2"]["seconds"]
    out["cluster_overhead_per_cell_ms"] = (1e3 * (out["cluster_2"]["seconds"] - out["pool_2"]["seconds"])
                                           / out["pool_2"]["cells"])
    return out


def scale(work: Path, fmu_dir: Path, sizes) -> dict:
    """``hpdob-fmu sweep --scheduler`` (a subprocess each) over ``sizes`` cells of :data:`SHORT_STOP`
    s on a 2-worker cluster: wall time, cells/s, the client's CPU time and peak RSS."""
    from hpdob_fmu.sweep import table
    from hpdob_fmu.sweep.process_cluster import ProcessCluster

    out = {}
    with ProcessCluster(work / "cluster_scale", workers=2) as cluster:
        for cells in sizes:
            spec = work / f"scale_{cells}.toml"
            spec.write_text(spec_text(SHORT_STOP, 10, cells // 10))
            dest = work / f"scale_{cells}"
            command = [sys.executable, "-m", "hpdob_fmu", "sweep", str(spec), "--dest", str(dest), "--scheduler",
                       str(cluster.scheduler_file), "--fmu-dir", str(fmu_dir), "--no-progress"]
            started = time.perf_counter()
            process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            _, status, usage = os.wait4(process.pid, 0)
            seconds = time.perf_counter() - started
            if status:
                raise SystemExit(f"{' '.join(command)} failed: {process.stderr.read().decode()[-2000:]}")
            rows = len(table.done_ids(dest / table.CSV_NAME))
            if rows != cells:
                raise SystemExit(f"benchmark sweep of {cells} cells wrote {rows} rows")
            out[str(cells)] = {"cells": cells, "seconds": seconds, "cells_per_s": cells / seconds,
                               "client_cpu_seconds": usage.ru_utime + usage.ru_stime,
                               "client_peak_rss_mb": usage.ru_maxrss / 1024}
    small, large = (out[str(n)] for n in sizes)
    out["rss_growth_10x_cells"] = large["client_peak_rss_mb"] / small["client_peak_rss_mb"]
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
                        ("cluster_1", "Dask cluster of separate processes, 1 worker"),
                        ("cluster_2", "Dask cluster of separate processes, 2 workers")):
        lines.append(f"| {label} | {e[name]['seconds']:.2f} | {e[name]['cells_per_s']:.2f} | "
                     f"{e[name]['worker_cpu_seconds']:.2f} |")
    lines += [""]
    for kind, label in (("pool", "local pool"), ("cluster", "Dask cluster")):
        speedup, cpu = e[f"{kind}_speedup_2_workers"], e[f"{kind}_cpu_bound_speedup_2_workers"]
        lines.append(f"- {label}, 1 -> 2 workers: {speedup:.2f}x in wall time (target >= "
                     f"{TARGETS['speedup_2_workers']}: {verdict(speedup, TARGETS['speedup_2_workers'], True)}); from "
                     f"the workers' CPU time, with a free core per worker: {cpu:.2f}x (2 x CPU of 1 worker / CPU of 2 "
                     "workers).")
    k = results["scale"]
    small, large = (k[str(n)] for n in results["scale_sizes"])
    lines += [f"- The cluster over the pool (2 workers each): {e['cluster_over_pool']:.2f}x, "
              f"{e['cluster_overhead_per_cell_ms']:+.0f} ms per cell (the FMUs sent to each worker, a task and a "
              "row over TCP per cell).", "",
              f"Many short cells on the 2-worker cluster (cells of {SHORT_STOP * 1e3:g} ms, `hpdob-fmu sweep "
              "--scheduler` in a subprocess, its peak RSS from `wait4`): the client keeps a bounded number of cells "
              "in flight and writes each row as it arrives.", "",
              "| cells | time [s] | cells/s | client CPU [s] | client peak RSS [MB] |", "|---|---|---|---|---|"]
    for run in (small, large):
        lines.append(f"| {run['cells']} | {run['seconds']:.1f} | {run['cells_per_s']:.1f} | "
                     f"{run['client_cpu_seconds']:.1f} | {run['client_peak_rss_mb']:.0f} |")
    lines += ["", f"- Peak RSS at {large['cells']} cells / at {small['cells']}: {k['rss_growth_10x_cells']:.3f}x "
              f"(target <= {TARGETS['rss_growth_10x_cells']}: "
              f"{verdict(k['rss_growth_10x_cells'], TARGETS['rss_growth_10x_cells'], False)}).",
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
              "the pool's workers) gets its share whatever the number of workers, and the wall-time speed-up "
              "measures the other jobs; the CPU-time figure does not.  Each process of the cluster is a session of "
              "its own (as on a real cluster), so on a loaded machine each cluster worker gets a share of its own "
              "(and escapes a `nice` of the benchmark): there, compare the cluster and the pool by CPU time.  "
              "Worker CPU: user + system time of the worker processes (the pool's from `getrusage`, the "
              "cluster's from `/proc`).  Raw numbers: `benchmarks/sweep.json`.", END]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sweeps, nothing written")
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
                   "executors": executors(spec, work, Path(fmu_dir).resolve(), sizes["repeats"]),
                   "scale_sizes": list(sizes["scale"]),
                   "scale": scale(work, Path(fmu_dir).resolve(), sizes["scale"])}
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
