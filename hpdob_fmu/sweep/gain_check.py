"""The co-simulated check of tuned gains: each observer's loop at both ends of the ``Jn/J`` range.

For every observer with a chosen gain, a sweep file (:mod:`.spec`) of the paper's closed loop with
that observer (configuration ``dob_g0.15``, ``hpdob1_g0.15`` or ``hpdob2_g0.15``: its disturbances,
reference and PD gains) sets the nominal ``Jn``, ``bn`` of the observer and the controller, the
chosen gain, the plant's ``b`` and, on its one axis, the plant's ``J = Jn / ratio`` at the two ends
of the range.  :func:`~.driver.run_sweep` runs it, so every row carries the simulated fate of the
run next to the eigenvalue prediction of the same loop (:mod:`.metrics`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Mapping, NamedTuple, Optional

import numpy as np

from . import table
from .driver import run_sweep
from .maps import columns_of, eig_stable, simulated_unstable

CONFIGURATION = {"ConventionalDOb": "dob_g0.15", "HPDOb1": "hpdob1_g0.15", "HPDOb2": "hpdob2_g0.15"}


class CheckRow(NamedTuple):
    """One co-simulated run: observer, ratio, the simulated and the predicted stability."""

    observer: str
    ratio: float
    simulated_stable: bool
    eig_stable: bool
    eig_fast_radius: float
    rms_estimation_error: float
    status: str


def sweep_text(observer: str, g: float, Jn: float, bn: float, b: float, Kp: float, Kd: float,
               ratios, stop_time: float, schedule: str) -> str:
    """The sweep file of one observer's check."""
    gains = '["observer.g"]' if observer == "ConventionalDOb" else '["observer.g_p", "observer.g_o"]'
    fixed = [(gains, g), ('["observer.Jn", "controller.Jn"]', Jn), ('["observer.bn", "controller.bn"]', bn),
             ('["plant.b"]', b), ('["controller.Kp"]', Kp), ('["controller.Kd"]', Kd)]
    lines = [f'system = "{CONFIGURATION[observer]}"', f"stop_time = {stop_time!r}", f'schedule = "{schedule}"', ""]
    for parameters, value in fixed:
        lines += ["[[axis]]", f"parameters = {parameters}", f"values = [{float(value)!r}]", ""]
    lines += ["[[axis]]", 'name = "plant.J"', 'parameters = ["plant.J"]',
              "values = [" + ", ".join(repr(float(Jn / r)) for r in ratios) + "]", ""]
    return "\n".join(lines)


def run_check(chosen: Mapping[str, float], *, Jn: float, bn: float, b: float, Kp: float, Kd: float, ratios,
              dest: Path, stop_time: float, schedule: str = "gauss-seidel", fmu_dir: Optional[Path] = None,
              log=print) -> List[CheckRow]:
    """Run the check of every observer in ``chosen`` (FMU name -> gain) into ``dest``; one row per run."""
    rows: List[CheckRow] = []
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    shared = fmu_dir
    for observer, g in chosen.items():
        folder = dest / observer
        folder.mkdir(exist_ok=True)
        spec = folder / "check.toml"
        spec.write_text(sweep_text(observer, g, Jn, bn, b, Kp, Kd, ratios, stop_time, schedule))
        run_sweep(spec, folder, workers=0, fmu_dir=shared, progress=False, log=log)
        if shared is None:  # build the FMUs once, reuse them for the other observers
            shared = folder / "fmus"
        columns = columns_of(table.read(folder))
        unstable = simulated_unstable(columns)
        stable = eig_stable(columns)
        for i in range(len(unstable)):
            rows.append(CheckRow(observer, float(Jn / float(columns["plant.J"][i])), bool(not unstable[i]),
                                 bool(stable[i]), float(columns["eig_fast_radius"][i]),
                                 float(columns["rms_estimation_error_sampled"][i]), str(columns["status"][i])))
    return rows


def by_observer(rows: List[CheckRow]) -> Dict[str, List[CheckRow]]:
    """The rows of each observer, in ratio order."""
    out: Dict[str, List[CheckRow]] = {}
    for row in sorted(rows, key=lambda r: (r.observer, r.ratio)):
        out.setdefault(row.observer, []).append(row)
    return out


def agrees(rows: List[CheckRow]) -> np.ndarray:
    """Whether each run's simulated stability equals its eigenvalue prediction."""
    return np.array([r.simulated_stable == r.eig_stable for r in rows], dtype=bool)
