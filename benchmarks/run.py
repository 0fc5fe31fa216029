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
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict, deque
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SYSTEM = ROOT / "models" / "hpdob2_g0.15.ssd"
JACOBI_STABLE = {"controller.Jn": 0.25, "observer.Jn": 0.25}  # Jn/J = 2: the Jacobi loop is stable there

FULL = dict(cosim_steps=100_000, repeats=5, offline_samples=1_000_000, per_sample_samples=200_000,
            fmu_samples=100_000, scaling=(10_000, 100_000, 1_000_000), importer_steps=20_000, c_samples=10_000_000,
            native_steps=200_000)
SMOKE = dict(cosim_steps=500, repeats=2, offline_samples=20_000, per_sample_samples=2_000,
             fmu_samples=500, scaling=(100, 1_000), importer_steps=200, c_samples=10_000,
             native_steps=2_000)
NATIVE = ("native2", "native3")  # the C flavours (hpdob_fmu.fmus.flavours), FMI 2.0 and 3.0
TARGETS = {"native_speedup": 10.0, "native_master_over_floor": 1.5, "c_observer_ns": 100.0}


# --------------------------------------------------------------------------------------------- #
# co-simulation throughput and the floor

def _master_run(system, schedule: str, n_steps: int, start_values, output_interval=None) -> float:
    from hpdob_fmu.cosim.master import Master

    master = Master(system, schedule=schedule, start_values=start_values)
    t0 = time.perf_counter()
    master.run(stop_time=n_steps * system.step_size, output_interval=output_interval, progress=False)
    return time.perf_counter() - t0


def _floor_run(system, schedule: str, n_steps: int, start_values, in_c: bool = False) -> float:
    """The same FMUs and the same FMI calls per macro step as the master, in a bare loop.

    Same instantiation, parameters and initialisation; per step and FMU one fmi2SetReal of its
    inputs, one fmi2DoStep and one fmi2GetReal of its outputs (fmi3SetFloat64, fmi3DoStep,
    fmi3GetFloat64 for FMI 3.0), with values moved between ctypes arrays by index; no checks of the
    returned status, no recording, no progress.  ``in_c``: the loop is the master's C loop
    (``hpdob_fmu/cosim/kernel.c``) called once for all steps, with nothing recorded: the floor of a
    master whose loop is in C (it tests each status, a compare per call).
    """
    from fmpy import extract
    from hpdob_fmu.cosim.fmi_calls import calls_for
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
            api = calls_for(cp.model)  # FMI 2.0 or 3.0: the master's call table
            fmu = api.open(cp.model, unzip[key], cp.component.name, None, defaultdict(deque))  # messages unread
            fmus.append(fmu)
            functions, c = fmu._functions, fmu.component

            def set_parameters(cp=cp, api=api, functions=functions, c=c):
                for _, vr, kind, value in cp.parameters:
                    function, ctype, convert = api.setter(kind)
                    functions[function](c, (ctypes.c_uint * 1)(vr), 1, (ctype * 1)(convert(value)), *api.set_tail(1))

            api.enter_initialization(lambda function, _t, *args: functions[function](c, *args), set_parameters,
                                     0.0, n_steps * system.step_size)
            functions[api.exit_initialization](c)
            n_in, n_out = len(cp.input_vrs), len(cp.output_vrs)
            calls.append((functions[api.set_real], functions[api.do_step], functions[api.get_real],
                          c, (ctypes.c_uint * n_in)(*cp.input_vrs), n_in, (ctypes.c_double * n_in)(),
                          tuple(cp.input_sources), (ctypes.c_uint * n_out)(*cp.output_vrs), n_out,
                          (ctypes.c_double * n_out)(), cp.output_offset,
                          api.set_tail(n_in), api.step_tail(fmu), api.set_tail(n_out), functions[api.terminate]))
        h = system.step_size
        for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset, st, dt, gt, _ in calls:
            gr(c, ovr, n_out, ov, *gt)
            out[offset:offset + n_out] = ov[:]
        gauss_seidel = schedule == "gauss-seidel"
        if in_c:
            _c_loop(plan, calls, out, schedule, n_steps, h)
        for k in range(0 if in_c else n_steps):
            t = k * h
            if gauss_seidel:
                for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset, st, dt, gt, _ in calls:
                    for i, s in enumerate(src):
                        iv[i] = out[s]
                    sr(c, ivr, n_in, iv, *st)
                    ds(c, t, h, 1, *dt)
                    gr(c, ovr, n_out, ov, *gt)
                    out[offset:offset + n_out] = ov[:]
            else:
                for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset, st, dt, gt, _ in calls:
                    for i, s in enumerate(src):
                        iv[i] = out[s]
                    sr(c, ivr, n_in, iv, *st)
                for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset, st, dt, gt, _ in calls:
                    ds(c, t, h, 1, *dt)
                for sr, ds, gr, c, ivr, n_in, iv, src, ovr, n_out, ov, offset, st, dt, gt, _ in calls:
                    gr(c, ovr, n_out, ov, *gt)
                    out[offset:offset + n_out] = ov[:]
        for call in calls:
            call[-1](call[3])  # terminate
    finally:
        for fmu in fmus:
            fmu.freeInstance()
        for d in unzip.values():
            shutil.rmtree(d, ignore_errors=True)
    return time.perf_counter() - t0


def _c_loop(plan, calls, out, schedule: str, n_steps: int, h: float) -> None:
    """All macro steps through the master's C loop, over the floor's bound functions and arrays."""
    from types import SimpleNamespace

    from hpdob_fmu.cosim import kernel
    from hpdob_fmu.cosim.fmi_calls import calls_for

    instances = [SimpleNamespace(plan=cp, api=calls_for(cp.model), c=call[3], _set_real=call[0], _do_step=call[1],
                                 _get_real=call[2], in_vrs=call[4], n_in=call[5], in_values=call[6], out_vrs=call[8],
                                 n_out=call[9]) for cp, call in zip(plan.components, calls)]
    loop = kernel.Loop(kernel.library(), instances, out, schedule == "jacobi")
    loop.run(0, n_steps, 0.0, h, None, None, np.zeros(0, dtype=np.int64), n_steps + 1, np.zeros((1, 0)),
             np.zeros(1), 0)


def cosim_throughput(fmu_dir: Path, sizes: dict, n: int = None, c_floor: bool = False) -> dict:
    """Master and floor (interleaved A/B) on the HPDOb2 loop, both schedules, ``n`` macro steps
    (default ``cosim_steps``); ``c_floor``: also the floor in C (:func:`_floor_run` ``in_c``)."""
    from hpdob_fmu.cosim.system import read_ssd
    from hpdob_fmu.core.schedules import SCHEDULES

    system = read_ssd(SYSTEM, fmu_dir=fmu_dir)
    n = n or sizes["cosim_steps"]
    results = {}
    for schedule in SCHEDULES:
        start_values = JACOBI_STABLE if schedule == "jacobi" else None
        master, floor, in_c = [], [], []
        for _ in range(sizes["repeats"]):  # interleaved A/B
            master.append(_master_run(system, schedule, n, start_values))
            floor.append(_floor_run(system, schedule, n, start_values))
            if c_floor:
                in_c.append(_floor_run(system, schedule, n, start_values, in_c=True))
        m, f = statistics.median(master), statistics.median(floor)
        results[schedule] = {
            "macro_steps": n, "master_s": m, "floor_s": f,
            "master_steps_per_s": n / m, "floor_steps_per_s": n / f,
            "real_time_factor": n * system.step_size / m,
            "overhead": m / f, "overhead_pairs_median": statistics.median(a / b for a, b in zip(master, floor)),
            "master_runs_s": master, "floor_runs_s": floor,
        }
        if c_floor:
            results[schedule].update({
                "c_floor_s": statistics.median(in_c), "c_floor_steps_per_s": n / statistics.median(in_c),
                "over_c_floor_pairs_median": statistics.median(a / b for a, b in zip(master, in_c)),
                "c_floor_runs_s": in_c})
    return results


# --------------------------------------------------------------------------------------------- #
# native flavours: the same closed loop, in the fmpy master, libcosim and ecos

def build_flavours(work: Path) -> tuple:
    """``({flavour: folder}, {flavour: why not})``: every flavour that builds here."""
    from hpdob_fmu.fmus import flavours
    from hpdob_fmu.core.errors import UsageError

    dirs, unbuilt = {}, {}
    for flavour in flavours.FLAVOURS:
        try:
            dirs[flavour] = flavours.build(flavour, work / flavour)
        except UsageError as error:
            unbuilt[flavour] = str(error)
    return dirs, unbuilt


def native_cosim(dirs: dict, pythonfmu: dict, sizes: dict) -> dict:
    """Master and floor on each native flavour, and the speed-up over the PythonFMU flavour's master
    (``pythonfmu``: :func:`cosim_throughput` of the PythonFMU FMUs, measured in the same run)."""
    out = {}
    for flavour in NATIVE:
        if flavour not in dirs:
            continue
        run = cosim_throughput(dirs[flavour], sizes, n=sizes["native_steps"], c_floor=True)
        for schedule, r in run.items():
            r["speedup_over_pythonfmu"] = r["master_steps_per_s"] / pythonfmu[schedule]["master_steps_per_s"]
        out[flavour] = run
    return out


def importer_throughput(dirs: dict, sizes: dict) -> dict:
    """The closed loop (Jacobi, ``Jn/J = 2``) in libcosim and ecos, per flavour: steps/s of
    :func:`hpdob_fmu.importers.osp.run_ssp` (load, initialise, run, collect every output)."""
    from hpdob_fmu.importers import osp

    n = sizes["importer_steps"]
    out = {}
    for tool in osp.TOOLS:
        for flavour, fmu_dir in dirs.items():
            reason = osp.unavailable(tool, fmu_dir / "HPDOb2.fmu")
            key = f"{tool} {flavour}"
            if reason:
                out[key] = {"skipped": reason}
                continue
            runs = []
            for _ in range(sizes["repeats"]):
                t0 = time.perf_counter()
                osp.run_ssp(SYSTEM, n, fmu_dir=fmu_dir, start_values=JACOBI_STABLE, tool=tool)
                runs.append(time.perf_counter() - t0)
            out[key] = {"tool": tool, "flavour": flavour, "macro_steps": n, "seconds": statistics.median(runs),
                        "steps_per_s": n / statistics.median(runs), "runs_s": runs}
    return out


C_BENCH = ROOT / "benchmarks" / "native"


C_MODEL_LIBRARY = ROOT / "fmu_src" / "native" / "model_library"


def c_observer(sizes: dict) -> dict:
    """One observer sample in C: ``benchmarks/native/observer_step.c`` (the model library's
    micro-benchmark), compiled with the library's flags by the native flavour's compiler; its
    median ns per sample for every order (HPDOb2 is order 2)."""
    source = C_BENCH / "observer_step.c"
    if not source.is_file() or not C_MODEL_LIBRARY.is_dir():
        return {"skipped": "no C micro-benchmark (benchmarks/native/observer_step.c) in this checkout"}
    try:
        from hpdob_fmu.toolchain import CFLAGS, find_cc

        cc = find_cc()
    except Exception as error:  # noqa: BLE001 - no compiler here: reported, not fatal
        return {"skipped": f"no C compiler: {error}"}
    with tempfile.TemporaryDirectory(prefix="hpdob-cbench-") as tmp:
        exe = Path(tmp) / "observer_step"
        build = [*cc, *CFLAGS, f"-I{C_MODEL_LIBRARY}", str(source), *map(str, sorted(C_MODEL_LIBRARY.glob("hpdob_*.c"))),
                 "-o", str(exe), "-lm"]
        subprocess.run(build, check=True, capture_output=True, text=True)
        run = [str(exe), str(sizes["c_samples"]), str(sizes["repeats"])]
        out = subprocess.run(run, check=True, capture_output=True, text=True).stdout
    orders = {}
    for line in out.splitlines():
        fields = dict(f.split("=", 1) for f in line.split() if "=" in f)
        if "order" in fields:
            orders[int(fields["order"])] = float(fields["ns_per_sample"])
    command = " ".join([Path(cc[-1]).name if len(cc) == 1 else " ".join(cc[-3:]), *CFLAGS, "-I fmu_src/native/model_library",
                        "benchmarks/native/observer_step.c fmu_src/native/model_library/hpdob_*.c -o observer_step -lm && "
                        f"./observer_step {sizes['c_samples']} {sizes['repeats']}"])
    return {"command": command, "ns_per_sample": orders[2], "ns_per_sample_by_order": orders,
            "samples": sizes["c_samples"], "repeats": sizes["repeats"]}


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
    from hpdob_fmu.estimation.offline import estimate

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
    lines += native_markdown(results)
    lines += ["", "Raw numbers: `benchmarks/results.json`.", ""]
    return "\n".join(lines)


def _verdict(value: float, target: float, at_least: bool) -> str:
    ok = value >= target if at_least else value <= target
    return f"{'met' if ok else 'NOT met'} ({'>=' if at_least else '<='} {target:g})"


def native_markdown(results: dict) -> list:
    """The native flavours' sections of RESULTS.md."""
    t, native, importers, c = results["targets"], results["native"], results["importers"], results["c_observer"]
    lines = ["", "## Native FMUs (C) against the PythonFMU flavour, same closed loop, same run", ""]
    for flavour, why in results["unbuilt"].items():
        lines.append(f"- {flavour}: not measured: {why}")
    if native:
        lines += ["| flavour | schedule | macro steps | master [steps/s] | real-time factor | floor in C [steps/s] "
                  "| master / floor in C (median of pairs) | floor in Python [steps/s] | master speed-up over PythonFMU |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for flavour, run in native.items():
            for schedule, r in run.items():
                lines.append(f"| {flavour} | {schedule} | {r['macro_steps']} | {r['master_steps_per_s']:.0f} "
                             f"| {r['real_time_factor']:.1f} | {r['c_floor_steps_per_s']:.0f} "
                             f"| {r['over_c_floor_pairs_median']:.3f} | {r['floor_steps_per_s']:.0f} "
                             f"| {r['speedup_over_pythonfmu']:.1f}x |")
        worst_speedup = min(r["speedup_over_pythonfmu"] for run in native.values() for r in run.values())
        worst_overhead = max(r["over_c_floor_pairs_median"] for run in native.values() for r in run.values())
        lines += ["", "With native FMUs the master runs its macro-step loop in C (`hpdob_fmu/cosim/kernel.c`: the same "
                  "calls, bit for bit); the floor in C is that loop called once for all steps with nothing recorded, "
                  "the floor in Python the bare ctypes calls of the table above. The speed-up divides the master's "
                  "steps/s by the PythonFMU flavour's master steps/s of the same schedule, measured above in this run.",
                  "", f"Targets: speed-up of the master with native FMUs over PythonFMU FMUs, worst case "
                  f"{worst_speedup:.1f}x: {_verdict(worst_speedup, t['native_speedup'], True)}; master / bare-call "
                  f"floor on native FMUs, worst case {worst_overhead:.3f}: "
                  f"{_verdict(worst_overhead, t['native_master_over_floor'], False)}."]
    lines += ["", "## The closed loop in libcosim and ecos (Jacobi, Jn/J = 2, every output collected)", "",
              "| importer | flavour | macro steps | steps/s |", "|---|---|---|---|"]
    for key, r in importers.items():
        if "skipped" in r:
            tool, flavour = key.split(" ", 1)
            lines.append(f"| {tool} | {flavour} | - | skipped: {r['skipped']} |")
        else:
            lines.append(f"| {r['tool']} | {r['flavour']} | {r['macro_steps']} | {r['steps_per_s']:.0f} |")
    lines += ["", "## One observer sample in C", ""]
    if "skipped" in c:
        lines.append(f"Not measured: {c['skipped']}")
    else:
        lines.append(f"`{c['command']}`: {c['ns_per_sample']:.1f} ns per HPDOb2 sample (median of {c['repeats']} runs "
                     f"of {c['samples']} samples): {_verdict(c['ns_per_sample'], t['c_observer_ns'], False)}.")
    return lines


def kept_sections(path: Path) -> str:
    """The sections other benchmark scripts keep in ``path`` between ``<!-- NAME: start -->`` and
    ``<!-- NAME: end -->`` markers (``benchmarks/estimate_io.py``), so that this run does not delete them."""
    if not path.exists():
        return ""
    found = re.findall(r"(<!-- ([\w-]+): start -->.*?<!-- \2: end -->)", path.read_text(), re.S)
    return "".join("\n" + section + "\n" for section, _ in found)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes (CI): checks the script runs")
    parser.add_argument("--output", type=Path, help="RESULTS.md to write (default: benchmarks/RESULTS.md; "
                        "with --smoke a temporary file)")
    args = parser.parse_args(argv)
    sizes = SMOKE if args.smoke else FULL
    work = Path(tempfile.mkdtemp(prefix="hpdob-bench-"))
    try:
        dirs, unbuilt = build_flavours(work)
        if "pythonfmu" not in dirs:
            raise SystemExit(f"benchmarks: {unbuilt['pythonfmu']}")
        fmu_dir = dirs["pythonfmu"]
        results = {"date": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"), "machine": machine(), "sizes": sizes,
                   "targets": TARGETS, "unbuilt": unbuilt}
        results["cosim"] = cosim_throughput(fmu_dir, sizes)
        results["native"] = native_cosim(dirs, results["cosim"], sizes)
        results["importers"] = importer_throughput(dirs, sizes)
        results["c_observer"] = c_observer(sizes)
        results["offline"] = offline(fmu_dir, sizes)
        results["scaling"] = scaling(fmu_dir, sizes)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    command = "python benchmarks/run.py" + (" --smoke" if args.smoke else "")
    output = args.output or (work.with_suffix(".md") if args.smoke else ROOT / "benchmarks" / "RESULTS.md")
    output.write_text(markdown(results, command) + kept_sections(output))
    if not args.smoke or args.output:
        output.with_name("results.json").write_text(json.dumps(results, indent=1))
    print(output.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
