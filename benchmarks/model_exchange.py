"""Model Exchange against Co-Simulation in the master: the speed of the paper's loop and of the plant alone.

All in one process, the cases interleaved over ``--repeats`` rounds, medians compared (wall time and
CPU time of ``Master.run``, FMUs extracted and instantiated inside it):

- the HPDOb2 loop (``models/hpdob2_g0.15.ssd``, Gauss-Seidel, recorded every step) on the native FMI 2.0
  and FMI 3.0 FMUs: every component Co-Simulation in the C loop and in the Python loop; the plant
  Model Exchange (RK4 at its ``n_substeps``, and CVode at rtol 1e-10); the observer and the
  controller Model Exchange; all three Model Exchange.  A system with a Model Exchange component runs
  the master's Python loop, so its cost is against the Python loop's, and the C loop's figure says
  what the choice of interface costs a user;
- the plant alone (constant torque, every disturbance term on): Co-Simulation ``doStep`` against the
  master's RK4 and CVode.

Results go to their own section of ``benchmarks/RESULTS.md`` and to ``benchmarks/model_exchange.json``.

    python benchmarks/model_exchange.py             # about 5 min on 2 idle cores
    python benchmarks/model_exchange.py --smoke     # 1 round, short runs, results printed only
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from estimate_io import update_results  # noqa: E402 - the shared RESULTS.md section writer
from simulate_io import machine_info  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- model_exchange: start -->", "<!-- model_exchange: end -->"
MODEL = ROOT / "models" / "hpdob2_g0.15.ssd"
LOOP_CASES = {  # name: (interfaces, integrator, C loop allowed)
    "CS, C loop": ({}, "rk4", True),
    "CS, Python loop": ({}, "rk4", False),
    "plant ME (RK4)": ({"plant": "me"}, "rk4", True),
    "observer + controller ME": ({"observer": "me", "controller": "me"}, "rk4", True),
    "all three ME (RK4)": ({"observer": "me", "controller": "me", "plant": "me"}, "rk4", True),
    "plant ME (CVode, rtol 1e-10)": ({"plant": "me"}, "cvode", True),
}
PLANT_CASES = {"CS doStep": ("cs", "rk4"), "ME, master's RK4": ("me", "rk4"), "ME, CVode rtol 1e-10": ("me", "cvode")}
PLANT = dict(J=0.125, b=0.045, coulomb=0.5, coulomb_velocity=0.01, gravity=1.0, periodic_amplitude=0.3,
             periodic_frequency=2.0, step_load=0.5, step_time=0.5, u=0.3, tau_in=0.0)


def build(flavour: str, dest: Path) -> Path:
    subprocess.run([sys.executable, "-m", "hpdob_fmu", "build", "--dest", str(dest), "--flavour", flavour],
                   check=True, capture_output=True)
    return dest


def timed(master, stop_time: float, c_loop_allowed: bool) -> dict:
    """Wall and CPU time of one ``master.run`` (the C loop off when not allowed)."""
    from hpdob_fmu.cosim import c_loop

    saved = list(c_loop._LIBRARY)
    if not c_loop_allowed:
        c_loop._LIBRARY[:] = [None]
    try:
        started, cpu = time.perf_counter(), time.process_time()
        rows = master.run(stop_time=stop_time, progress=False)
        return {"seconds": time.perf_counter() - started, "cpu_seconds": time.process_time() - cpu, "rows": len(rows)}
    finally:
        c_loop._LIBRARY[:] = saved


def cases(dirs: dict, loop_stop: float, plant_stop: float) -> dict:
    """``{name: (master, stop time, C loop allowed)}`` of every case."""
    from hpdob_fmu.cosim.master import Master
    from hpdob_fmu.cosim.system import Component, System, read_ssd
    from hpdob_fmu.loop.configurations import TS

    made = {}
    for flavour, folder in dirs.items():
        system = read_ssd(MODEL, fmu_dir=folder)
        for name, (interfaces, integrator, c_allowed) in LOOP_CASES.items():
            made[f"{flavour}: loop, {name}"] = (Master(system, interfaces=interfaces, integrator=integrator),
                                                loop_stop, c_allowed)
        plant = System("plant", (Component("plant", folder / "ServoPlant.fmu", PLANT),), (), TS)
        for name, (interface, integrator) in PLANT_CASES.items():
            made[f"{flavour}: plant alone, {name}"] = (Master(plant, interfaces={"plant": interface},
                                                              integrator=integrator), plant_stop, True)
    return made


def markdown(medians: dict, info: dict, command: str, loop_stop: float, plant_stop: float) -> str:
    lines = [START, "## Model Exchange against Co-Simulation (master)", "",
             f"Measured {info['date']} with `{command}`. {info['machine']}; load average {info['load_start']} at "
             f"the start, {info['load_end']} at the end. Medians of {info['repeats']} interleaved rounds of "
             f"`Master.run` in one process (extraction and instantiation included): the HPDOb2 loop for "
             f"{loop_stop:g} s ({round(loop_stop / 1e-4):,} steps, Gauss-Seidel), the plant alone for "
             f"{plant_stop:g} s. A system with a Model Exchange component runs the Python loop.", "",
             "| case | wall [s] | CPU [s] | µs per step | wall / CS in C | wall / CS in Python |", "|---|---|---|---|---|---|"]
    for name, m in medians.items():
        flavour = name.partition(": ")[0]
        base = f"{flavour}: loop, " if ": loop, " in name else f"{flavour}: plant alone, "
        c_ref = medians.get(base + ("CS, C loop" if "loop, " in name else "CS doStep"), m)["seconds"]
        py_ref = medians.get(base + "CS, Python loop", {}).get("seconds")
        steps = m["rows"] - 1
        over_python = "" if py_ref is None else f"{m['seconds'] / py_ref:.2f}"
        lines.append(f"| {name} | {m['seconds']:.3f} | {m['cpu_seconds']:.3f} | {1e6 * m['seconds'] / steps:.1f} | "
                     f"{m['seconds'] / c_ref:.2f} | {over_python} |")
    lines += ["", "Raw numbers: `benchmarks/model_exchange.json`.", END]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds (default: 3)")
    parser.add_argument("--smoke", action="store_true", help="1 round, 0.05 s runs; nothing written")
    args = parser.parse_args(argv)
    repeats = 1 if args.smoke else args.repeats
    loop_stop, plant_stop = (0.05, 0.05) if args.smoke else (2.0, 2.0)
    load_start = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    runs: dict = {}
    with tempfile.TemporaryDirectory(prefix="hpdob-model-exchange-") as tmp:
        dirs = {flavour: build(flavour, Path(tmp) / flavour) for flavour in ("native2", "native3")}
        made = cases(dirs, loop_stop, plant_stop)
        for round_ in range(repeats):
            for name, (master, stop, c_allowed) in made.items():
                r = timed(master, stop, c_allowed)
                runs.setdefault(name, []).append(r)
                print(f"round {round_ + 1}: {name:<48} {r['seconds']:7.3f} s wall {r['cpu_seconds']:7.3f} s CPU",
                      flush=True)
    medians = {name: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for name, rs in runs.items()}
    info = machine_info(repeats, load_start)
    command = "python benchmarks/model_exchange.py" + ("" if repeats == 3 else f" --repeats {repeats}")
    section = markdown(medians, info, command, loop_stop, plant_stop)
    if not args.smoke:
        update_results(ROOT / "benchmarks" / "RESULTS.md", section, START, END)
        (ROOT / "benchmarks" / "model_exchange.json").write_text(json.dumps(dict(info, medians=medians, runs=runs),
                                                                            indent=1) + "\n")
    print(section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
