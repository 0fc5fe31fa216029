"""Run the paper's configurations: through the FMUs and the master, checked against the reference.

Every configuration of :data:`~hpdob_fmu.loop.configurations.CONFIGURATIONS` runs with the
sensor model off; the five with an observer run once more with the sensor model of
:data:`~.scenario.SENSOR_ON`.  Each run goes through the FMUs and
:class:`~hpdob_fmu.cosim.master.Master` (Gauss-Seidel, observer -> controller -> plant) and through
the monolithic reference :func:`hpdob_fmu.loop.monolithic.simulate` at the same settings, which calls the
same core functions: their common columns must agree bit for bit (the run records the largest
difference).

True state
----------
The nominal disturbance of eq. (2) needs the plant's true velocity.  With the sensor model off the
measured ``plant.q``, ``plant.qd`` *are* the true state (:func:`~hpdob_fmu.core.plant.measure`
returns them unchanged).  With it on, the columns ``plant.q_true``, ``plant.qd_true`` come from the
ServoPlant FMU when it has those outputs, otherwise from the reference run (whose measured columns
equal the co-simulation's); :attr:`Run.true_state_source` says which.

Result rows follow the master's convention (:mod:`hpdob_fmu.loop.monolithic`): row ``k`` holds the
outputs read at ``t_k``; :mod:`.metrics` aligns them.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import UsageError
from ..loop.monolithic import MASTER_COLUMNS, simulate
from .scenario import CONFIGURATIONS, SENSOR_ON, TS, Configuration, loop_config, sensor_start_values

BACKENDS = ("fmu", "reference")

MEASURED = ("plant.q", "plant.qd", "plant.u_applied", "plant.tau_d", "controller.q_ref")
"""Columns every run records (``controller.u`` is not used: ``plant.u_applied`` is the torque held)."""
OBSERVER = ("observer.tau_hat",)
TRUE_STATE = ("plant.q_true", "plant.qd_true")



class Variant(NamedTuple):
    """One run: a configuration with the sensor model off or on."""

    configuration: Configuration
    sensor: bool

    @property
    def name(self) -> str:
        """File stem: ``dob_g0.15`` or ``dob_g0.15_sensor``."""
        return self.configuration.key + ("_sensor" if self.sensor else "")

    @property
    def label(self) -> str:
        return f"{self.configuration.key} (sensor {'on' if self.sensor else 'off'})"


class Run(NamedTuple):
    """A finished run: its recorded columns (``time`` first) and how it was obtained."""

    variant: Variant
    result: np.ndarray
    seconds: float
    steps: int
    backend: str
    reference_difference: Optional[float]  # max |co-simulation - reference| over common columns
    true_state_source: str  # "measured (sensor off)", "fmu" or "reference"


def variants() -> List[Variant]:
    """Every configuration with the sensor off, then the observer configurations with it on."""
    off = [Variant(c, False) for c in CONFIGURATIONS]
    on = [Variant(c, True) for c in CONFIGURATIONS if c.observer_order is not None]
    return off + on


def columns(variant: Variant) -> Tuple[str, ...]:
    """Columns recorded for ``variant`` (true state only when the sensor is on)."""
    names = MEASURED + (OBSERVER if variant.configuration.observer_order is not None else ())
    return names + (TRUE_STATE if variant.sensor else ())


def n_steps(stop_time: float) -> int:
    """Macro steps of ``TS`` up to ``stop_time`` (a whole number of steps)."""
    n = int(round(stop_time / TS))
    if n < 2 or abs(n * TS - stop_time) > 1e-9 * stop_time:
        raise UsageError(f"stop time = {stop_time!r} s must be a whole number (>= 2) of steps of {TS!r} s")
    return n


def reference_result(variant: Variant, steps: int) -> np.ndarray:
    """The monolithic reference of ``variant`` over ``steps`` samples, with master column names."""
    sensor = SENSOR_ON if variant.sensor else None
    rows = simulate(loop_config(variant.configuration, sensor=sensor), steps, "gauss-seidel")
    names = columns(variant)
    out = np.zeros(len(rows), dtype=[("time", float)] + [(c, float) for c in names])
    out["time"] = rows["time"]
    for c in names:
        out[c] = rows[MASTER_COLUMNS[c]]
    return out


def cosimulate(variant: Variant, model: Path, steps: int, progress: bool) -> np.ndarray:
    """Run ``variant`` through its FMUs and the master (Gauss-Seidel); true state if the FMU has it."""
    from ..cosim.master import Master
    from ..cosim.system import read_ssd

    start_values = sensor_start_values(SENSOR_ON) if variant.sensor else None
    master = Master(read_ssd(model), schedule="gauss-seidel", start_values=start_values)
    wanted = [c for c in columns(variant) if c in master.plan.output_names]
    return master.run(stop_time=steps * TS, record=wanted, progress=progress)


def _merge(variant: Variant, result: np.ndarray, reference: np.ndarray) -> Tuple[np.ndarray, float, str]:
    """Co-simulation columns plus any true-state column it lacks, from the reference."""
    common = [c for c in result.dtype.names[1:] if c in reference.dtype.names]
    if len(result) != len(reference):
        raise UsageError(f"{variant.label}: co-simulation has {len(result)} rows, reference {len(reference)}")
    difference = max(float(np.max(np.abs(result[c] - reference[c]))) for c in common)
    difference = max(difference, float(np.max(np.abs(result["time"] - reference["time"]))))
    if not variant.sensor:
        source = "measured (sensor off)"
    elif all(c in result.dtype.names for c in TRUE_STATE):
        source = "fmu"
    else:
        source = "reference"
    merged = np.zeros(len(result), dtype=reference.dtype)
    for c in reference.dtype.names:
        merged[c] = result[c] if c in result.dtype.names else reference[c]
    return merged, difference, source


def run_all(
    models_dir: Optional[Path],
    stop_time: float,
    backend: str = "fmu",
    progress: bool = False,
    log: Callable[[str], None] = print,
    selected: Optional[Sequence[Variant]] = None,
) -> List[Run]:
    """Run every variant (:func:`variants`) and return the runs in that order.

    Parameters
    ----------
    models_dir : Path or None
        Folder of the ``<key>.ssd`` systems (with their FMUs); unused by the reference backend.
    stop_time : float
        Simulated time [s] of every run.
    backend : {"fmu", "reference"}
        ``"fmu"``: FMUs and master, checked against the reference; ``"reference"``: the monolithic
        reference only (the same numbers, for quick checks).
    progress : bool
        Show the master's progress bar of each run.
    log : callable
        Receives one line before and one after each run.
    """
    if backend not in BACKENDS:
        raise UsageError(f"backend = {backend!r} must be one of {BACKENDS}")
    steps = n_steps(stop_time)
    todo = list(selected) if selected is not None else variants()
    runs = []
    for i, variant in enumerate(todo, 1):
        log(f"[{i}/{len(todo)}] {variant.label}: {steps} steps ({backend})")
        t0 = time.perf_counter()
        reference = reference_result(variant, steps)
        if backend == "fmu":
            t1 = time.perf_counter()
            result = cosimulate(variant, Path(models_dir) / f"{variant.configuration.key}.ssd", steps, progress)
            seconds = time.perf_counter() - t1
            merged, difference, source = _merge(variant, result, reference)
            check = "bit-identical to the reference" if difference == 0 else f"max |diff| to reference {difference:.3g}"
        else:
            seconds = time.perf_counter() - t0
            merged, difference = reference, None
            source = "measured (sensor off)" if not variant.sensor else "reference"
            check = "monolithic reference"
        log(f"      {seconds:.1f} s ({steps / max(seconds, 1e-9) / 1000:.1f}k steps/s), {check}")
        runs.append(Run(variant, merged, seconds, steps, backend, difference, source))
    return runs
