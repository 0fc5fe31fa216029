"""Benchmarks of hpdob-fmu: co-simulation throughput, offline estimation, scaling.

Run from the repository root::

    python benchmarks/run.py                 # full sizes, writes benchmarks/RESULTS.md
    python benchmarks/run.py --smoke         # tiny sizes, no targets (CI), writes to a temp file

Every figure is the median of several runs made in this one process (scaling: one subprocess per
size, for its peak memory); ratios are taken between runs made side by side (interleaved A/B),
because timings on shared 2-core machines drift.  Targets are reported, not asserted.
"""

from __future__ import annotations

import argparse
import ctypes
import datetime
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SYSTEM = ROOT / "models" / "hpdob2_g0.15.ssd"
JACOBI_STABLE = {"controller.Jn": 0.25, "observer.Jn": 0.25}  # Jn/J = 2: the Jacobi loop is stable there

FULL = dict(cosim_steps=100_000, repeats=5, offline_samples=1_000_000, per_sample_samples=200_000,
            fmu_samples=100_000, scaling=(10_000, 100_000, 1_000_000))
SMOKE = dict(cosim_steps=500, repeats=2, offline_samples=20_000, per_sample_samples=2_000,
             fmu_samples=500, scaling=(100, 1_000))


# --------------------------------------------------------------------------------------------- #
# co-simulation throughput and the floor

def _master_run(system, schedule: str, n_steps: int, start_values, output_interval=None) -> float:
    from hpdob_fmu.cosim.master import Master

    master = Master(system, schedule=schedule, start_values=start_values)
    t0 = time.perf_counter()
    master.run(stop_time=n_steps * system.step_size, output_interval=output_interval, progress=False)
    return time.perf_counter() - t0


def _floor_run(system, schedule: str, n_steps: int, start_values) -> float:
    """The same FMUs and the same FMI calls per macro step as the master, in a bare loop.

    Same instantiation, parameters and initialisation; per step and FMU one fmi2SetReal of its
    inputs, one fmi2DoStep and one fmi2GetReal of its outputs, with values moved between ctypes
    arrays by index; no checks of the returned status, no recording, no progress.
    """
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from hpdob_fmu.cosim.plan import make_plan

    plan = make_plan(system, start_values=start_values)
    t0 = time.perf_counter()
    unzip = {}
    fmus, calls = [], []
    out = (ctypes.c_double * plan.n_outputs)()
    try:
        for cp in plan.components:
            key = str(cp.component.fmu)
            unzip.setdefault(key, extract(key))
            model = cp.model
            fmu = FMU2Slave(guid=model.guid, unzipDirectory=unzip[key],
                            modelIdentifier=model.coSimulation.modelIdentifier, instanceName=cp.component.name)
            fmu.instantiate()
            fmus.append(fmu)
            fmu.setupExperiment(startTime=0.0)
            for _, vr, kind, value in cp.parameters:
                {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean}[kind]([vr], [value])
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            n_in, n_out = len(cp.input_vrs), len(cp.output_vrs)
            functions = fmu._functions
            calls.append((functions["fmi2SetReal"], functions["fmi2DoStep"], functions["fmi2GetReal"],
                          fmu.component, (ctypes.c_uint * n_in)(*cp.input_vrs), n_in, (ctypes.c_double * n_in)(),
                          tuple(cp.input_sources), (ctypes.c_uint * n_out)(*cp.output_vrs), n_out,
                          (ctypes.c_double * n_out)(), cp.output_offset))
        h = system.step_size
        for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset in calls:
            gr(c, ovr, n_out, ov)
            out[offset:offset + n_out] = ov[:]
        gauss_seidel = schedule == "gauss-seidel"
        for k in range(n_steps):
            t = k * h
            if gauss_seidel:
                for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset in calls:
                    for i, s in enumerate(src):
                        iv[i] = out[s]
                    sr(c, ivr, n_in, iv)
                    ds(c, t, h, 1)
                    gr(c, ovr, n_out, ov)
                    out[offset:offset + n_out] = ov[:]
            else:
                for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset in calls:
                    for i, s in enumerate(src):
                        iv[i] = out[s]
                    sr(c, ivr, n_in, iv)
                for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset in calls:
                    ds(c, t, h, 1)
                for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset in calls:
                    gr(c, ovr, n_out, ov)
                    out[offset:offset + n_out] = ov[:]
        for fmu in fmus:
            fmu.terminate()
    finally:
        for fmu in fmus:
            fmu.freeInstance()
        for d in unzip.values():
            shutil.rmtree(d, ignore_errors=True)
    return time.perf_counter() - t0


def cosim_throughput(fmu_dir: Path, sizes: dict) -> dict:
    from hpdob_fmu.cosim.system import read_ssd
    from hpdob_fmu.reference import SCHEDULES

    system = read_ssd(SYSTEM, fmu_dir=fmu_dir)
    n = sizes["cosim_steps"]
    results = {}
    for schedule in SCHEDULES:
        start_values = JACOBI_STABLE if schedule == "jacobi" else None
        master, floor = [], []
        for _ in range(sizes["repeats"]):  # interleaved A/B
            master.append(_master_run(system, schedule, n, start_values))
            floor.append(_floor_run(system, schedule, n, start_values))
        m, f = statistics.median(master), statistics.median(floor)
        results[schedule] = {
            "macro_steps": n, "master_s": m, "floor_s": f,
            "master_steps_per_s": n / m, "floor_steps_per_s": n / f,
            "real_time_factor": n * system.step_size / m,
            "overhead": m / f, "overhead_pairs_median": statistics.median(a / b for a, b in zip(master, floor)),
            "master_runs_s": master, "floor_runs_s": floor,
        }
    return results


# --------------------------------------------------------------------------------------------- #
# offline estimation

def _signals(n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-4
    q = np.sin(3 * t) + 1e-3 * rng.standard_normal(n)
    qd = 3 * np.cos(3 * t) + 1e-2 * rng.standard_normal(n)
    u = 0.5 * np.sin(7 * t) + 0.1 * rng.standard_normal(n)
    return q, qd, u


def _fmu_replay(fmu_path: Path, q, qd, u) -> float:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    model = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in model.modelVariables}
    unzip = extract(str(fmu_path))
    fmu = FMU2Slave(guid=model.guid, unzipDirectory=unzip, modelIdentifier=model.coSimulation.modelIdentifier,
                    instanceName="replay")
    t0 = time.perf_counter()
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        functions = fmu._functions
        sr, ds, gr, c = functions["fmi2SetReal"], functions["fmi2DoStep"], functions["fmi2GetReal"], fmu.component
        ivr = (ctypes.c_uint * 3)(vr["q"], vr["qd"], vr["u"])
        ovr = (ctypes.c_uint * 1)(vr["tau_hat"])
        iv, ov = (ctypes.c_double * 3)(), (ctypes.c_double * 1)()
        h = 1e-4
        for k in range(len(q)):
            iv[0], iv[1], iv[2] = q[k], qd[k], u[k]
            sr(c, ivr, 3, iv)
            if ds(c, k * h, h, 1) > 1:
                raise RuntimeError(f"replay refused at sample {k}")
            gr(c, ovr, 1, ov)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)
    return time.perf_counter() - t0


def offline(fmu_dir: Path, sizes: dict) -> dict:
    from hpdob_fmu.core.fmu_records import params_from_values
    from hpdob_fmu.core.observers import start, step
    from hpdob_fmu.offline import estimate

    p = params_from_values("HPDOb2", {})  # the paper's defaults
    n = sizes["offline_samples"]
    q, qd, u = _signals(n)
    vec = []
    for _ in range(sizes["repeats"]):
        t0 = time.perf_counter()
        estimate(p, q, qd, u)
        vec.append(time.perf_counter() - t0)
    m = sizes["per_sample_samples"]
    ql, qdl, ul = q[:m].tolist(), qd[:m].tolist(), u[:m].tolist()
    per = []
    for _ in range(max(1, sizes["repeats"] // 2)):
        t0 = time.perf_counter()
        s = start(p, ql[0], qdl[0])
        for k in range(1, m):
            s = step(p, s, ql[k], qdl[k], ul[k])
        per.append(time.perf_counter() - t0)
    f = sizes["fmu_samples"]
    fmu = [_fmu_replay(fmu_dir / "HPDOb2.fmu", ql[:f], qdl[:f], ul[:f]) for _ in range(max(1, sizes["repeats"] // 2))]
    rates = {"vectorised": n / statistics.median(vec), "per_sample_core": m / statistics.median(per),
             "fmu_replay": f / statistics.median(fmu)}
    return {"samples": {"vectorised": n, "per_sample_core": m, "fmu_replay": f}, "samples_per_s": rates,
            "vectorised_over_per_sample": rates["vectorised"] / rates["per_sample_core"],
            "vectorised_over_fmu": rates["vectorised"] / rates["fmu_replay"]}


# --------------------------------------------------------------------------------------------- #
# scaling (one subprocess per size: its own peak RSS)

CHILD = """
import json, resource, sys, time
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.system import read_ssd
n, fmu_dir = int(sys.argv[1]), sys.argv[2]
system = read_ssd(sys.argv[3], fmu_dir=fmu_dir)
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
rows = Master(system).run(stop_time=n * system.step_size, output_interval=0.01, progress=False)
dt = time.perf_counter() - t0
print(json.dumps({"steps": n, "seconds": dt, "rows": len(rows), "rss_before_kb": rss0,
                  "peak_rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def scaling(fmu_dir: Path, sizes: dict) -> list:
    out = []
    for n in sizes["scaling"]:
        result = subprocess.run([sys.executable, "-c", CHILD, str(n), str(fmu_dir), str(SYSTEM)],
                                capture_output=True, text=True, check=True)
        row = json.loads(result.stdout.strip().splitlines()[-1])
        row["us_per_step"] = 1e6 * row["seconds"] / n
        out.append(row)
    return out


# --------------------------------------------------------------------------------------------- #
# report

def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import fmpy
    import scipy

    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "fmpy": fmpy.__version__, "platform": platform.platform()}


def markdown(results: dict, command: str) -> str:
    m, c, o, s = results["machine"], results["cosim"], results["offline"], results["scaling"]
    lines = [
        "# Benchmarks", "",
        f"Measured {results['date']} with `{command}` (all figures from that one run).", "",
        f"Machine: {m['cpu']}, {m['cores']} cores; Python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, "
        f"fmpy {m['fmpy']}; {m['platform']}. Shared machine: medians of {results['sizes']['repeats']} runs, "
        "master and floor interleaved.", "",
        "## Co-simulation throughput (HPDOb2 closed loop, 3 PythonFMU FMUs, Ts = 0.1 ms, full recording)", "",
        "| schedule | macro steps | master [steps/s] | real-time factor | floor [steps/s] | master / floor (median of medians) "
        "| master / floor (median of pairs) |",
        "|---|---|---|---|---|---|---|",
    ]
    for schedule, r in c.items():
        lines.append(f"| {schedule} | {r['macro_steps']} | {r['master_steps_per_s']:.0f} | {r['real_time_factor']:.2f} "
                     f"| {r['floor_steps_per_s']:.0f} | {r['overhead']:.3f} | {r['overhead_pairs_median']:.3f} |")
    lines += [
        "", "Floor: the same FMUs, instantiated and initialised the same way, and per macro step the same FMI calls "
        "(fmi2SetReal of the inputs, fmi2DoStep, fmi2GetReal of the outputs) in a bare Python loop without "
        "status checks or recording. Jacobi runs use Jn/J = 2 (the scenario's Jn/J is unstable under Jacobi).", "",
        "## Offline estimation (HPDOb2)", "",
        "| path | samples | samples/s |", "|---|---|---|",
    ]
    for name, rate in o["samples_per_s"].items():
        lines.append(f"| {name} | {o['samples'][name]} | {rate:.3g} |")
    lines += [
        "", f"Vectorised / per-sample core: {o['vectorised_over_per_sample']:.0f}x; vectorised / FMU replay: "
        f"{o['vectorised_over_fmu']:.0f}x.", "",
        "## Scaling (Gauss-Seidel, recording every 10 ms; one subprocess per size)", "",
        "| macro steps | time [s] | us/step | rows | peak RSS [MB] |", "|---|---|---|---|---|",
    ]
    for r in s:
        lines.append(f"| {r['steps']} | {r['seconds']:.2f} | {r['us_per_step']:.1f} | {r['rows']} | "
                     f"{r['peak_rss_kb'] / 1024:.1f} |")
    lines += ["", "Raw numbers: `benchmarks/results.json`.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes (CI): checks the script runs")
    parser.add_argument("--output", type=Path, help="RESULTS.md to write (default: benchmarks/RESULTS.md; "
                        "with --smoke a temporary file)")
    args = parser.parse_args(argv)
    sizes = SMOKE if args.smoke else FULL
    from hpdob_fmu.build import build_all

    work = Path(tempfile.mkdtemp(prefix="hpdob-bench-"))
    try:
        fmu_dir = work / "fmus"
        build_all(fmu_dir)
        results = {"date": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"), "machine": machine(), "sizes": sizes}
        results["cosim"] = cosim_throughput(fmu_dir, sizes)
        results["offline"] = offline(fmu_dir, sizes)
        results["scaling"] = scaling(fmu_dir, sizes)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    command = "python benchmarks/run.py" + (" --smoke" if args.smoke else "")
    output = args.output or (work.with_suffix(".md") if args.smoke else ROOT / "benchmarks" / "RESULTS.md")
    output.write_text(markdown(results, command))
    if not args.smoke or args.output:
        output.with_name("results.json").write_text(json.dumps(results, indent=1))
    print(output.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
