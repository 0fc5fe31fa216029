"""The verification matrix of docs/design.md section 5, as a library: every check returns rows of a table.

Each :class:`Check` row names the matrix item, what was compared, the tool, the measured maximum
deviation and its bound.  Deviations are relative to the signals' size: for every compared
column ``max_k |a(k) - b(k)| / s``, with ``s`` the peak of the compared columns of the same
component and unit (see :func:`max_deviation`), and the row reports the largest over its
columns.  A bound of 0 means bit-identical.

1. ``fmpy.validation.validate_fmu`` of every FMU: no problem.
2. Open-loop replay of each observer FMU through fmpy (``FMU2Slave``), libcosim and ecos vs the
   core (:func:`hpdob_fmu.core.observers.start`/``step``): ``tau_hat``, ``tau_hat_p`` and
   ``delta_hat``, <= 1e-12.  Alignment: input row ``k`` = ``q(k), qd(k), u(k-1)`` is set before
   the ``doStep`` from ``t_k`` (libcosim: override before ``step()`` #k; ecos: ``set_real`` before
   its (k+1)-th ``step()``), and the outputs read after it are sample ``k`` of the core.
3. Closed loop, Gauss-Seidel: the fmpy master on ``models/<key>.ssd`` = the monolithic loop
   (:mod:`hpdob_fmu.loop.monolithic`), every output at every point, bit for bit.  The group
   ``clocked`` is the same check for the FMI 3.0 clocked FMUs (``native3-clocked``) under the
   master's ``clocked`` and ``scheduled`` schedules (docs/clocks.md); on a folder of clocked FMUs only ``validate``
   and ``clocked`` apply (the other groups drive FMUs without Event Mode), on any other folder
   ``clocked`` is one skipped row.
   The group ``model-exchange`` runs the same loops with Model Exchange components (native FMUs):
   the plant integrated by the master's RK4 at its ``n_substeps``, and separately the observer and
   the controller as sampled Model Exchange FMUs, each = the Co-Simulation loop bit for bit; the
   plant integrated by CVode (relative tolerance :data:`CVODE_RTOL`): the torques within
   :data:`CVODE_TORQUE_BOUND` (relative) and the plant's positions and velocities within
   :data:`CVODE_STATE_BOUND` (absolute), for one configuration, the last of the run.  On PythonFMU FMUs (no Model Exchange) it is one
   skipped row.
4. Closed loop, Jacobi (``Jn/J = 2``: the paper's 4.5 is unstable under Jacobi delays): the fmpy
   master = the Jacobi reference bit for bit; libcosim and ecos on the same SSP system = the fmpy
   master bit for bit when the master repeats the tool's own communication points and step sizes
   (``Master.run(timing=...)``, :func:`~hpdob_fmu.importers.osp.step_sizes`: libcosim forms
   ``h`` as a difference of integer-nanosecond times, ecos adds up ``h``), at ``Ts = 1e-4`` and
   at the dyadic step ``2^-9 s``.  The note gives the deviation from the master's own
   ``t0 + k h`` (at 1 s: ~2e-14 for libcosim, ~1.2e-12 for ecos, whose clock drifts).
5. Each FMU through fmpy in a fresh virtual environment without this package, scipy or
   pythonfmu = the same run in this process, bit for bit.
6. A subset of the analytic oracles (the rest is in ``tests/oracle``): on the exact discrete
   nominal plant (``scipy.linalg.expm``, not the core), the steady estimation error
   ``tau(k) - tau_hat(k)`` of each observer FMU is 0 for a constant disturbance, and for a ramp
   ``Ts * rate / g`` for the DOb and 0 for HPDOb1/2.
"""

from __future__ import annotations

import inspect
import json
import math
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Callable, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np
from fmpy.validation import validate_fmu
from scipy.linalg import expm

from ..core import fmu_variables
from ..core.errors import CosimError, SystemDefinitionError
from ..core.fmu_records import run_core
from ..core.interfaces import DEFAULT_RTOL
from ..core.observers import gain_names
from ..core.parameters import DEFAULTS
from ..cosim.clocks import input_clocks
from ..cosim.master import Master
from ..cosim.ssd_writer import write_models
from ..cosim.system import model_description, read_ssd
from ..importers import osp
from ..loop import configurations as cfg
from ..loop.monolithic import MASTER_COLUMNS, simulate
from .groups import CLOCKED_GROUPS, GROUP_ITEMS, GROUPS
from .isolation import ISOLATED_MAIN, as_array, drive_fmu, isolated_python, run_fmu

PASS, FAIL, SKIPPED = "pass", "FAIL", "skipped"
QUICK_KEYS = ("dob_g0.15", "hpdob1_g0.15", "hpdob2_g0.15")
ALL_KEYS = tuple(c.key for c in cfg.CONFIGURATIONS)
OBSERVER_FMUS = tuple(fmu_variables.OBSERVER_ORDERS)
REPLAY_BOUND = 1e-12
ORACLE_BOUND = 1e-12  # steady error relative to the disturbance's size
JACOBI_JN = 0.25  # Jn/J = 2: every configuration is stable under Jacobi delays (analysis)
DYADIC_STEP = 2.0 ** -9  # 1953125 ns: libcosim's t and h are then exact doubles
CVODE_RTOL = DEFAULT_RTOL
"""Relative tolerance of CVode in the ``model-exchange`` rows."""
CVODE_TORQUE_BOUND = 1e-4
"""Bound of the CVode rows' torques (every N.m output: observer, controller, plant), relative to the peak of
each component's torques: the loop with the plant integrated by CVode against the Co-Simulation loop
(measured on the paper's HPDOb2 loop: 3.3e-6 over 2 s, FMI 2.0 and 3.0)."""
CVODE_STATE_BOUND = 1e-7
"""Bound of the CVode rows' plant positions and velocities, absolute [rad, rad/s]: in the regulated loop
``q`` stays below 1e-6 rad, so a relative measure would read CVode's absolute tolerance (``rtol`` times
the nominal 1) as an error of 1e-3 (measured: 6.8e-10 rad, 4.6e-9 rad/s over 2 s)."""
ABSENT = ("scipy", "hpdob_fmu", "pythonfmu")
REPLAY_PARAMETERS = {  # non-default gains and start: the replay must not pass by accident
    "ConventionalDOb": {"g": 0.3, "tau_hat_start": 0.05},
    "HPDOb1": {"g_p": 0.4, "g_o": 0.2, "tau_hat_start": 0.05},
    "HPDOb2": {"g_p": 0.25, "g_o": 0.35, "tau_hat_start": -0.02},
}


class Check(NamedTuple):
    """One row of the verification table."""

    item: int  # docs/design.md section 5 item
    check: str
    tool: str
    deviation: float  # measured maximum (relative) deviation; problems for item 1; nan if not run
    bound: float
    status: str  # PASS, FAIL or SKIPPED
    note: str = ""
    flavour: str = ""  # pythonfmu, native2, native3 (see hpdob_fmu.fmus.flavours); "" when run on one folder


def verdict(item: int, check: str, tool: str, deviation: float, bound: float, note: str = "") -> Check:
    """A row that passes when ``deviation <= bound`` (a NaN deviation fails)."""
    return Check(item, check, tool, float(deviation), float(bound), PASS if deviation <= bound else FAIL, note)


def relative_deviation(actual: np.ndarray, expected: np.ndarray, scale: Optional[float] = None) -> float:
    """``max |actual - expected| / scale`` (default ``max |expected|``); 0 when identical, inf on a
    shape mismatch or a non-finite value."""
    a, b = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    if a.shape != b.shape or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return math.inf
    difference = float(np.max(np.abs(a - b), initial=0.0))
    scale = float(np.max(np.abs(b), initial=0.0)) if scale is None else scale
    return 0.0 if difference == 0.0 else difference / max(scale, sys.float_info.min)


def max_deviation(actual, expected, pairs: Sequence[Tuple[str, str]], units: Optional[Mapping[str, str]] = None,
                  times: Optional[np.ndarray] = None) -> Tuple[float, str]:
    """Largest deviation over ``(actual column, expected column)`` pairs, and a note naming where.

    Each column is measured against the peak of all compared columns of the same component and
    unit (``units``: actual column -> unit): ``delta_hat`` against the observer's torques, not
    against its own small peak, which would turn the round-off of a difference into a large
    relative error.  Columns without a unit are measured against their own peak.
    """
    units = units or {}
    group = {a: (a.rpartition(".")[0], units[a]) if a in units else (a, None) for a, _ in pairs}
    peaks: Dict[Tuple[str, Optional[str]], float] = {}
    for a, b in pairs:
        peak = float(np.max(np.abs(np.asarray(expected[b], dtype=float)), initial=0.0))
        peaks[group[a]] = max(peaks.get(group[a], 0.0), peak)
    worst, where = 0.0, "bit-identical"
    for a, b in pairs:
        d = relative_deviation(actual[a], expected[b], peaks[group[a]])
        if d > worst:
            worst, where = d, f"worst {a}"
            if times is not None and math.isfinite(d):
                k = int(np.argmax(np.abs(np.asarray(actual[a], dtype=float) - np.asarray(expected[b], dtype=float))))
                where += f" at t = {float(times[k]):.6g} s"
    return worst, where


def output_units(fmus: Mapping[str, Path]) -> Dict[str, str]:
    """``{"<component>.<output>": unit}`` of the outputs of ``{component: FMU file}`` (bare output
    names for the component ``""``)."""
    return {f"{name}.{v.name}" if name else v.name: v.unit or "" for name, fmu in fmus.items()
            for v in model_description(Path(fmu)).modelVariables if v.causality == "output"}


def _fmpy_tool(fmu: Path) -> str:
    """``fmpy FMU2Slave`` or ``fmpy FMU3Slave``: the fmpy class that drives ``fmu``."""
    return f"fmpy FMU{str(model_description(Path(fmu)).fmiVersion)[0]}Slave"


def _guarded(item: int, check: str, tool: str, bound: float, run: Callable[[], Check]) -> Check:
    """Run one check; an exception becomes a FAIL row carrying its message."""
    try:
        return run()
    except Exception as error:  # a crashed check is a failed check, reported with its cause
        return Check(item, check, tool, math.nan, bound, FAIL, f"{type(error).__name__}: {error}")


# -- inputs: the paper's loops and recorded measurements ------------------------------------------------


def recorded_measurements(n: int) -> Dict[str, np.ndarray]:
    """``q(k)``, ``qd(k)``, ``u(k-1)`` for ``k < n`` from the disturbed closed loop ``dob_g0.15``."""
    rows = simulate(cfg.loop_config(cfg.BY_KEY["dob_g0.15"]), max(n - 1, 1), "gauss-seidel")[:n]
    return {"q": rows["q"], "qd": rows["qd"], "u": rows["u_applied"]}


def core_observer(name: str, seq: Mapping[str, np.ndarray], parameters: Mapping[str, float]) -> Dict[str, np.ndarray]:
    """The core's outputs of observer FMU ``name`` per sample ``k`` (docs/design.md section 2)."""
    outputs = run_core(name, parameters, seq).outputs
    return {o: np.array(values[1:]) for o, values in outputs.items()}


# -- 1, 2: validation and open-loop replay -------------------------------------------------------------


def check_validate(fmu_dir: Path) -> List[Check]:
    """Item 1: ``fmpy.validation.validate_fmu`` finds no problem in any FMU."""
    def one(name: str) -> Check:
        problems = validate_fmu(str(fmu_dir / f"{name}.fmu"))
        return verdict(1, f"validate {name}", "fmpy validate", len(problems), 0, "; ".join(problems)[:200])

    return [_guarded(1, f"validate {n}", "fmpy validate", 0, lambda n=n: one(n)) for n in fmu_variables.FMU_NAMES]


def check_replay(fmu_dir: Path, n_samples: int) -> List[Check]:
    """Item 2: recorded measurements through fmpy, libcosim and ecos give the core's outputs."""
    seq = recorded_measurements(n_samples)
    rows = []
    for name in OBSERVER_FMUS:
        parameters = dict(cfg.NOMINAL, **REPLAY_PARAMETERS[name])
        expected = core_observer(name, seq, parameters)
        fmu = fmu_dir / f"{name}.fmu"
        runs = {_fmpy_tool(fmu): lambda: run_fmu(fmu, parameters, seq, cfg.TS)}
        for tool in osp.TOOLS:
            runs[tool] = lambda tool=tool: osp.replay(fmu, seq, cfg.TS, parameters, tool=tool)
        for tool, run in runs.items():
            reason = osp.unavailable(tool, fmu) if tool in osp.TOOLS else None
            label = f"replay {name}, {n_samples} samples"
            if reason:
                rows.append(Check(2, label, tool, math.nan, REPLAY_BOUND, SKIPPED, reason))
                continue

            def compare(run=run, tool=tool) -> Check:
                got = run()
                d, worst = max_deviation(got[1:], expected, [(o, o) for o in expected], output_units({"": fmu}),
                                  got["time"][:-1])
                return verdict(2, label, tool, d, REPLAY_BOUND, f"{worst}; row k+1 = sample k")

            rows.append(_guarded(2, label, tool, REPLAY_BOUND, compare))
    return rows


# -- 3, 4: closed loops --------------------------------------------------------------------------------


def _models(fmu_dir: Path, tmp: Path) -> Path:
    """The systems ``models/<key>.ssd`` written from the declarations into ``tmp`` (the files the
    checkout commits are the same, a test checks it), so that the matrix runs from an installed
    package too."""
    write_models(tmp / "models", fmu_dir)
    return tmp / "models"


def _versus_reference(result: np.ndarray, reference: np.ndarray, units: Mapping[str, str]) -> Tuple[float, str]:
    pairs = [("time", "time")] + [(c, f) for c, f in MASTER_COLUMNS.items() if c in result.dtype.names]
    if len(result) != len(reference):
        return math.inf, f"{len(result)} rows, reference {len(reference)}"
    return max_deviation(result, reference, pairs, units, result["time"])


def _units(system) -> Dict[str, str]:
    return output_units({c.name: c.fmu for c in system.components})


def _zero_delay(fmu_dir: Path, models: Path, keys: Sequence[str], stop_time: float, schedule: str,
                tool: str) -> List[Check]:
    """Item 3 rows: the fmpy master under ``schedule`` = the zero-delay monolithic loop."""
    def one(key: str) -> Check:
        system = read_ssd(models / f"{key}.ssd", fmu_dir=fmu_dir)
        result = Master(system, schedule).run(stop_time=stop_time)
        expected = simulate(cfg.loop_config(cfg.BY_KEY[key]), len(result) - 1, schedule)
        d, worst = _versus_reference(result, expected, _units(system))
        return verdict(3, f"{schedule} {key}, {stop_time:g} s", tool, d, 0, worst)

    return [_guarded(3, f"{schedule} {k}", tool, 0, lambda k=k: one(k)) for k in keys]


def check_gauss_seidel(fmu_dir: Path, models: Path, keys: Sequence[str], stop_time: float) -> List[Check]:
    """Item 3: the fmpy master (Gauss-Seidel) = the zero-delay monolithic loop, bit for bit."""
    return _zero_delay(fmu_dir, models, keys, stop_time, "gauss-seidel", "fmpy master")


def clocked_folder(fmu_dir: Path) -> bool:
    """True if the controller in ``fmu_dir`` has an FMI 3.0 input clock (a ``native3-clocked`` folder)."""
    try:
        return bool(input_clocks(model_description(Path(fmu_dir) / "PDController.fmu")))
    except SystemDefinitionError:  # no readable controller: the checks report it
        return False


def check_clocked(fmu_dir: Path, models: Path, keys: Sequence[str], stop_time: float) -> List[Check]:
    """Item 3 with FMI 3.0 clocks: the ``clocked`` and ``scheduled`` master on the clocked FMUs = the
    zero-delay reference, bit for bit (one skipped row on a folder without clocked FMUs)."""
    if not clocked_folder(fmu_dir):
        return [Check(3, "clocked: all configurations", "fmpy master (clocked)", math.nan, 0, SKIPPED,
                      "no clocked FMUs here (hpdob-fmu build --native --fmi-version 3 --clocked)")]
    return (_zero_delay(fmu_dir, models, keys, stop_time, "clocked", "fmpy master (clocked)")
            + _zero_delay(fmu_dir, models, keys, stop_time, "scheduled", "fmpy master (scheduled)"))


def model_exchange_folder(fmu_dir: Path) -> bool:
    """True if the FMUs in ``fmu_dir`` have a Model Exchange interface (the native flavours)."""
    try:
        return all(model_description(Path(fmu_dir) / f"{name}.fmu").modelExchange is not None
                   for name in fmu_variables.FMU_NAMES)
    except SystemDefinitionError:  # an unreadable FMU: the other checks report it
        return False


ME_RUNS = (  # (label, interfaces, integrator); rk4: bit for bit; cvode: within the bounds, the last key only
    ("plant ME (rk4)", {"plant": "me"}, "rk4"),
    ("observer and controller ME", {"observer": "me", "controller": "me"}, "rk4"),
    (f"plant ME (cvode, rtol {CVODE_RTOL:g})", {"plant": "me"}, "cvode"),
)


def _absolute_deviation(result: np.ndarray, expected: np.ndarray, columns: Sequence[str]) -> Tuple[float, str]:
    """``max |a - b|`` over ``columns`` and a note naming where."""
    worst, where = 0.0, "bit-identical"
    for column in columns:
        difference = np.abs(np.asarray(result[column], dtype=float) - np.asarray(expected[column], dtype=float))
        d = float(np.max(difference, initial=0.0)) if np.all(np.isfinite(difference)) else math.inf
        if d > worst:
            worst, where = d, f"worst {column} at t = {float(expected['time'][int(np.argmax(difference))]):.6g} s"
    return worst, where


def check_model_exchange(fmu_dir: Path, models: Path, keys: Sequence[str], stop_time: float) -> List[Check]:
    """Item 3 with Model Exchange components: the Gauss-Seidel loop = the Co-Simulation loop (module docstring)."""
    tool = "fmpy master (model exchange)"
    if not model_exchange_folder(fmu_dir):
        return [Check(3, "model exchange: all configurations", tool, math.nan, 0, SKIPPED,
                      "these FMUs have no Model Exchange interface (PythonFMU: Co-Simulation only)")]
    rows: List[Check] = []
    for key in keys:
        system = read_ssd(models / f"{key}.ssd", fmu_dir=fmu_dir)
        cache: List[np.ndarray] = []

        def co_simulation(system=system) -> np.ndarray:
            if not cache:
                cache.append(Master(system, "gauss-seidel").run(stop_time=stop_time))
            return cache[0]

        for label, interfaces, integrator in ME_RUNS:
            if integrator == "cvode" and key != keys[-1]:
                continue
            interfaces = {name: i for name, i in interfaces.items() if any(c.name == name for c in system.components)}
            check = f"gauss-seidel {key}, {stop_time:g} s: {label} = CS"
            runs: List[np.ndarray] = []

            def run(system=system, interfaces=interfaces, integrator=integrator, runs=runs) -> np.ndarray:
                if not runs:
                    runs.append(Master(system, "gauss-seidel", interfaces=interfaces, integrator=integrator,
                                       rtol=CVODE_RTOL).run(stop_time=stop_time))
                return runs[0]

            if integrator == "rk4":
                def same(system=system, run=run, check=check) -> Check:
                    expected = co_simulation()
                    d, worst = max_deviation(run(), expected, [(c, c) for c in expected.dtype.names], _units(system),
                                             expected["time"])
                    return verdict(3, check, tool, d, 0, worst)

                rows.append(_guarded(3, check, tool, 0, same))
                continue
            units = _units(system)

            def torques(system=system, run=run, check=check, units=units) -> Check:
                expected = co_simulation()
                pairs = [(c, c) for c in expected.dtype.names if units.get(c) == "N.m"]
                d, worst = max_deviation(run(), expected, pairs, units, expected["time"])
                return verdict(3, f"{check}: torques, relative", tool, d, CVODE_TORQUE_BOUND, worst)

            def states(run=run, check=check, units=units) -> Check:
                expected = co_simulation()
                columns = [c for c in expected.dtype.names if c.startswith("plant.") and units.get(c) in ("rad", "rad/s")]
                d, worst = _absolute_deviation(run(), expected, columns)
                return verdict(3, f"{check}: plant q, qd, absolute", tool, d, CVODE_STATE_BOUND, worst)

            rows.append(_guarded(3, f"{check}: torques, relative", tool, CVODE_TORQUE_BOUND, torques))
            rows.append(_guarded(3, f"{check}: plant q, qd, absolute", tool, CVODE_STATE_BOUND, states))
    return rows


def check_jacobi(fmu_dir: Path, models: Path, keys: Sequence[str], stop_time: float) -> List[Check]:
    """Item 4: Jacobi fmpy master = Jacobi reference = libcosim = ecos on the same SSP system."""
    rows: List[Check] = []
    for key in keys:
        ssd = models / f"{key}.ssd"
        system = read_ssd(ssd, fmu_dir=fmu_dir)
        discrete = [c.name for c in system.components if c.name != "plant"]
        cache: Dict[float, np.ndarray] = {}

        def overrides(h: float) -> Dict[str, float]:
            """``Jn/J = 2`` and, at another step than the file's, ``Ts = h`` for the discrete FMUs."""
            values = {f"{c}.Jn": JACOBI_JN for c in discrete}
            return values if h == system.step_size else dict(values, **{f"{c}.Ts": h for c in discrete})

        def master(h: float) -> np.ndarray:
            if h not in cache:
                run = Master(replace(system, step_size=h), "jacobi", start_values=overrides(h))
                cache[h] = run.run(stop_time=stop_time)
            return cache[h]

        def reference() -> Check:
            result = master(cfg.TS)
            expected = simulate(cfg.loop_config(cfg.BY_KEY[key], JACOBI_JN), len(result) - 1, "jacobi")
            d, worst = _versus_reference(result, expected, _units(system))
            return verdict(4, f"jacobi {key}: master = reference", "fmpy master", d, 0, f"{worst}; Jn/J = 2")

        rows.append(_guarded(4, f"jacobi {key}: master = reference", "fmpy master", 0, reference))
        for tool in osp.TOOLS:
            for h, bound, text in ((cfg.TS, 0.0, f"{cfg.TS:g}"), (DYADIC_STEP, 0.0, "2^-9")):
                label = f"jacobi {key}: {tool} = master, h = {text} s"
                reason = osp.unavailable(tool, system.components[0].fmu)
                if reason:
                    rows.append(Check(4, label, tool, math.nan, bound, SKIPPED, reason))
                    continue

                def compare(h=h, bound=bound, tool=tool, label=label) -> Check:
                    got = osp.run_ssp(ssd, len(master(h)) - 1, fmu_dir=fmu_dir, start_values=overrides(h),
                                           step_size=h, tool=tool)
                    timing = (got["time"], osp.step_sizes(tool, got["time"], h))
                    same_steps = Master(replace(system, step_size=h), "jacobi", start_values=overrides(h))
                    expected = same_steps.run(timing=timing)
                    pairs = [(c, c) for c in got.dtype.names]
                    d, worst = max_deviation(got, expected, pairs, _units(system), got["time"])
                    plain, _ = max_deviation(got, master(h), pairs, _units(system), got["time"])
                    return verdict(4, label, tool, d, bound,
                                   f"{worst}; on t0 + k h instead of the tool's times: {plain:.1e}")

                rows.append(_guarded(4, label, tool, bound, compare))
    return rows


# -- 5: isolated interpreter ---------------------------------------------------------------------------

def isolation_jobs(fmu_dir: Path, n: int = 200) -> Dict[str, dict]:
    """``drive_fmu`` arguments that exercise each of the five FMUs for ``n`` steps."""
    seq = {k: v.tolist() for k, v in recorded_measurements(n).items()}
    ramp = [0.01 * k for k in range(n)]
    jobs = {name: {"parameters": dict(cfg.NOMINAL, **REPLAY_PARAMETERS[name]), "inputs": seq, "step_size": cfg.TS}
            for name in OBSERVER_FMUS}
    jobs["ServoPlant"] = {"parameters": dict(cfg.PLANT), "step_size": cfg.TS,
                          "inputs": {"u": seq["u"], "tau_in": ramp}}
    jobs["PDController"] = {"parameters": dict(cfg.BY_KEY["dob_g0.15"].parameters()["controller"]),
                            "inputs": {"q": seq["q"], "qd": seq["qd"], "tau_hat": ramp}, "step_size": cfg.TS}
    for name, job in jobs.items():
        job["fmu"] = str(fmu_dir / f"{name}.fmu")
    return jobs


def check_isolated(fmu_dir: Path, mode: str) -> List[Check]:
    """Item 5: each FMU through fmpy in an interpreter without scipy, hpdob_fmu and pythonfmu.

    ``mode``: ``"pip"`` or ``"link"`` (see :func:`isolated_python`), or ``"skip"``.
    """
    tool = f"fmpy in a fresh venv ({mode})"
    if mode == "skip":
        return [Check(5, "isolated: all FMUs", "fmpy in a fresh venv", math.nan, 0, SKIPPED, "--skip-isolated")]
    jobs = isolation_jobs(fmu_dir)
    with tempfile.TemporaryDirectory(prefix="hpdob-isolated-") as tmp:
        try:
            python = isolated_python(Path(tmp) / "venv", mode)
            script = inspect.getsource(drive_fmu) + ISOLATED_MAIN
            done = subprocess.run([str(python), "-I", "-c", script], input=json.dumps({"fmus": jobs, "absent": ABSENT}),
                                  capture_output=True, text=True, cwd=tmp, timeout=600)
            if done.returncode:
                raise CosimError(f"isolated run failed: {done.stderr.strip()[-400:]}")
            report = json.loads(done.stdout.strip().splitlines()[-1])
        except Exception as error:
            return [Check(5, "isolated: all FMUs", tool, math.nan, 0, FAIL, f"{type(error).__name__}: {error}")]
    present = [m for m, absent in report["absent"].items() if not absent] + report["loaded"]
    rows = []
    for name, job in jobs.items():
        def compare(name=name, job=job) -> Check:
            here = run_fmu(Path(job["fmu"]), job["parameters"], job["inputs"], job["step_size"])
            there = as_array(report["outputs"][name])
            d, worst = max_deviation(there, here, [(c, c) for c in here.dtype.names], times=here["time"])
            if present or not report["isolated"]:
                return Check(5, f"isolated {name}", tool, d, 0, FAIL, f"not isolated: {present or 'no venv'}")
            return verdict(5, f"isolated {name}", tool, d, 0, f"{', '.join(ABSENT)} absent; {worst}")

        rows.append(_guarded(5, f"isolated {name}", tool, 0, compare))
    return rows


# -- 6: analytic oracles (subset) ----------------------------------------------------------------------


def _exact_nominal_plant(Jn: float, bn: float, Ts: float) -> Tuple[np.ndarray, np.ndarray]:
    """``A_D``, ``B_D`` of the nominal servo by ``scipy.linalg.expm`` (independent of the core)."""
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = [[0.0, 1.0], [0.0, -bn / Jn]]
    augmented[1, 2] = 1.0 / Jn
    phi = expm(augmented * Ts)
    return phi[:2, :2], phi[:2, 2]


def check_oracles(fmu_dir: Path, n: int = 800) -> List[Check]:
    """Item 6 (subset): steady error of each observer FMU for a constant and a ramp disturbance."""
    Jn, bn, Ts = fmu_variables.variable("ConventionalDOb", "Jn").start, cfg.NOMINAL["bn"], cfg.TS
    A, B = _exact_nominal_plant(Jn, bn, Ts)
    k = np.arange(n)
    rows = []
    for shape, tau, rate in (("constant 0.5 N.m", np.full(n, 0.5), 0.0), ("ramp 10 N.m/s", 10.0 * Ts * k, 10.0)):
        # x(k+1) = A x(k) + B u(k) - D tau(k), D = B; u = tau + a small excitation keeps x small
        u = tau + 0.2 * np.sin(2 * np.pi * 20.0 * Ts * k)
        x = np.zeros((n, 2))
        for j in range(n - 1):
            x[j + 1] = A @ x[j] + B * (u[j] - tau[j])
        seq = {"q": x[:, 0].tolist(), "qd": x[:, 1].tolist(), "u": [0.0] + u[:-1].tolist()}
        for name in OBSERVER_FMUS:
            order, g = fmu_variables.OBSERVER_ORDERS[name], DEFAULTS["g"]
            gains = {gain: g for gain in gain_names(order) if gain}
            expected = Ts * rate / g if order == 0 else 0.0  # the HPDObs follow a ramp without error

            def one(name=name, gains=gains, expected=expected, seq=seq, tau=tau, shape=shape) -> Check:
                tau_hat = run_fmu(fmu_dir / f"{name}.fmu", dict(Jn=Jn, bn=bn, Ts=Ts, **gains), seq, Ts)["tau_hat"][1:]
                error = (tau - tau_hat)[-n // 4:]  # steady state: the transient (1 - g)^k is gone
                d = float(np.max(np.abs(error - expected))) / float(np.max(np.abs(tau)))
                return verdict(6, f"oracle {name}: {shape}", tool, d, ORACLE_BOUND,
                               f"steady error {float(np.mean(error)):.6g}, expected {expected:.6g}")

            tool = _fmpy_tool(fmu_dir / f"{name}.fmu")
            rows.append(_guarded(6, f"oracle {name}: {shape}", tool, ORACLE_BOUND, one))
    return rows


# -- the matrix and its table --------------------------------------------------------------------------


def run_matrix(fmu_dir: Path, stop_time: Optional[float] = None, quick: bool = False,
               isolated: Optional[str] = None, groups: Sequence[str] = GROUPS,
               progress: Optional[Callable[[str], None]] = None) -> List[Check]:
    """Run the checks of ``groups`` on the FMUs in ``fmu_dir``; the rows of the table.

    Parameters
    ----------
    fmu_dir : Path
        Folder with the five ``<Name>.fmu``.
    stop_time : float, optional
        Closed-loop duration and replay length (default 0.25 s with ``quick``, else 1 s).
    quick : bool
        Only one configuration per observer FMU, and isolation by linking (no download).
    isolated : {"pip", "link", "skip"}, optional
        How item 5 builds its environment (default: ``"link"`` with ``quick``, else ``"pip"``).
    groups : sequence of str
        A subset of :data:`GROUPS`.
    """
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        raise SystemDefinitionError(f"unknown check group(s) {unknown}; expected some of {list(GROUPS)}")
    fmu_dir = Path(fmu_dir).resolve()
    stop_time = (0.25 if quick else 1.0) if stop_time is None else float(stop_time)
    if not stop_time >= 10 * cfg.TS:
        raise SystemDefinitionError(f"stop time {stop_time!r} s must be >= {10 * cfg.TS!r} s")
    keys = QUICK_KEYS if quick else ALL_KEYS
    isolated = isolated or ("link" if quick else "pip")
    rows: List[Check] = []
    with tempfile.TemporaryDirectory(prefix="hpdob-verify-") as tmp:
        models = _models(fmu_dir, Path(tmp))
        steps = {
            "validate": lambda: check_validate(fmu_dir),
            "replay": lambda: check_replay(fmu_dir, int(round(stop_time / cfg.TS))),
            "gauss-seidel": lambda: check_gauss_seidel(fmu_dir, models, keys, stop_time),
            "jacobi": lambda: check_jacobi(fmu_dir, models, keys, stop_time),
            "clocked": lambda: check_clocked(fmu_dir, models, keys, stop_time),
            "model-exchange": lambda: check_model_exchange(fmu_dir, models, keys, stop_time),
            "isolated": lambda: check_isolated(fmu_dir, isolated),
            "oracle": lambda: check_oracles(fmu_dir),
        }
        clocked = clocked_folder(fmu_dir)
        for group in GROUPS:
            if group in groups:
                if clocked and group not in CLOCKED_GROUPS:
                    rows.append(Check(GROUP_ITEMS[group], f"{group}: all checks", "-", math.nan, 0, SKIPPED,
                                      "clocked FMUs: only the clocked master drives them"))
                    continue
                if progress:
                    progress(group)
                rows += steps[group]()
    return rows


def _number(x: float) -> str:
    if math.isnan(x):
        return "-"
    return str(int(x)) if x == int(x) and abs(x) < 1e6 else f"{x:.2e}"


def format_table(rows: Sequence[Check]) -> str:
    """The rows as a fixed-width text table with a summary line (a flavour column first when the
    rows come from several flavours)."""
    header = ("#", "check", "tool", "max deviation", "bound", "result", "note")
    cells = [header] + [(str(r.item), r.check, r.tool, _number(r.deviation), _number(r.bound), r.status, r.note)
                        for r in rows]
    if any(r.flavour for r in rows):
        cells = [("flavour",) + cells[0]] + [(r.flavour,) + c for r, c in zip(rows, cells[1:])]
        header = cells[0]
    widths = [max(len(c[j]) for c in cells) for j in range(len(header) - 1)]
    lines = ["  ".join(c[j].ljust(widths[j]) for j in range(len(widths))) + "  " + c[-1] for c in cells]
    lines.insert(1, "  ".join("-" * w for w in widths) + "  ----")
    counts = {s: sum(r.status == s for r in rows) for s in (PASS, FAIL, SKIPPED)}
    lines.append(f"{len(rows)} checks: {counts[PASS]} pass, {counts[FAIL]} FAIL, {counts[SKIPPED]} skipped")
    return "\n".join(line.rstrip() for line in lines)


def failed(rows: Sequence[Check]) -> bool:
    """True if any row failed."""
    return any(r.status == FAIL for r in rows)


def run_flavours(fmu_dirs: Mapping[str, Path], unbuilt: Mapping[str, Tuple[str, str]] = {},
                 progress: Optional[Callable[[str], None]] = None, **matrix) -> List[Check]:
    """:func:`run_matrix` on the FMUs of every flavour, each row tagged with its flavour.

    Parameters
    ----------
    fmu_dirs : mapping
        ``{flavour: folder of its five FMUs}`` (see :mod:`hpdob_fmu.fmus.flavours`).
    unbuilt : mapping
        ``{flavour: (status, why)}`` of flavours that could not be built: one row each, ``SKIPPED``
        when the flavour was only looked for, ``FAIL`` when it was asked for.
    matrix
        The other arguments of :func:`run_matrix`.
    """
    rows: List[Check] = []
    for flavour, (status, why) in unbuilt.items():
        rows.append(Check(0, f"build {flavour}", "hpdob-fmu build", math.nan, 0, status, why, flavour))
    for flavour, fmu_dir in fmu_dirs.items():
        tagged = (lambda group, flavour=flavour: progress(f"{flavour}: {group}")) if progress else None
        rows += [r._replace(flavour=flavour) for r in run_matrix(fmu_dir, progress=tagged, **matrix)]
    return rows
