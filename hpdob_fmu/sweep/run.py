"""Run one sweep cell: one closed-loop co-simulation through the FMUs, and its table row.

A :class:`Context` is what every worker needs to run any cell of a sweep (picklable: paths,
names, numbers): the system file written for the sweep, the FMU folder and its flavour, the
schedule, the stop time, and which parameters the axes set.  :class:`CellRunner` holds one
worker's :class:`~hpdob_fmu.cosim.master.Instances`: the FMUs are extracted and instantiated for
the first cell and reset (``fmi2Reset``) for every later one, so a cell costs about one plain
``Master.run`` of the same length minus the loading (``benchmarks/sweep.py`` measures both).
:func:`run_cell` is the function the executors send to their workers; it keeps one runner per
process and context.

A cell's numerical fate is a result, never an exception:

``ok``
    the run reached the stop time;
``diverged``
    the tracking error or the estimate crossed a divergence bound
    (:data:`~hpdob_fmu.sweep.metrics.TRACKING_BOUND`, :data:`~hpdob_fmu.sweep.metrics.ESTIMATE_BOUND`;
    checked every :data:`~hpdob_fmu.cosim.kernel.CHUNK` macro steps) and the run was stopped there;
``refused``
    an FMU refused a step or a parameter (non-finite values, a bound checked only at
    initialisation): ``reason`` holds the FMU's message, ``t_end`` the time;
``failed``
    recorded by the executors for a worker that died twice on the cell (or an error that is
    not an FMU's).

``t_end`` is the time of the last recorded row.
"""

from __future__ import annotations

import atexit
import math
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from ..core.errors import CosimError, HpdobError
from ..cosim.master import Instances, Master
from ..cosim.system import read_ssd
from .cells import Cell, cell_id
from .metrics import cell_metrics, divergence_mask

CRASH_ENV = "HPDOB_FMU_SWEEP_CRASH"
"""Test hook: a worker whose cell has one of these comma-separated ``cell_id`` (``*``: any) exits
abruptly, as a worker killed by the system would; ``ID:N`` crashes only the first N attempts at
that cell (counted by files in the folder named by ``HPDOB_FMU_SWEEP_CRASH_DIR``)."""


@dataclass(frozen=True)
class Context:
    """What a worker needs to run any cell of one sweep."""

    system_file: Path  # an .ssd/.ssp whose components point at the FMUs of fmu_dir
    fmu_dir: Path
    flavour: str  # "native2", "pythonfmu", ...
    schedule: str
    stop_time: float
    swept: Tuple[str, ...]  # the "component.parameter" names the axes set
    observer_fmu: Optional[str]  # FMU of the "observer" component, for the metrics


class CellRunner:
    """Runs cells of one :class:`Context`, reusing its FMU instances (``reuse=False``: load per cell)."""

    def __init__(self, context: Context, reuse: bool = True) -> None:
        self.context = context
        self.system = read_ssd(context.system_file, fmu_dir=context.fmu_dir)
        self.instances = Instances() if reuse else None

    def simulate(self, cell: Mapping[str, Any]) -> Tuple[Optional[np.ndarray], str, str, float]:
        """``(result or None, status, reason, t_end)`` of one cell's co-simulation (module docstring)."""
        master = Master(self.system, schedule=self.context.schedule,
                        start_values={p: cell[p] for p in self.context.swept})
        names = master.plan.output_names
        watched = all(n in names for n in ("controller.q_ref", "plant.q_true"))
        tracking = (names.index("controller.q_ref"), names.index("plant.q_true")) if watched else None
        estimate = names.index("observer.tau_hat") if "observer.tau_hat" in names else None
        seen = [0]

        def diverged(values: np.ndarray, rows: int) -> bool:
            """Whether a row recorded since the last call crossed a divergence bound."""
            block = values[seen[0]:rows]
            seen[0] = rows
            error = block[:, tracking[0]] - block[:, tracking[1]]
            return bool(np.any(divergence_mask(error, None if estimate is None else block[:, estimate])))

        try:
            result = master.run(stop_time=self.context.stop_time, progress=False, instances=self.instances,
                                stop_when=diverged if watched else None)
        except CosimError as error:
            result = error.result
            t_end = float(result["time"][-1]) if result is not None and len(result) else float("nan")
            return result, "refused", str(error), t_end
        t_end = float(result["time"][-1])
        finished = math.isclose(t_end, self.context.stop_time, rel_tol=1e-9)
        return result, "ok" if finished else "diverged", "" if finished else "a divergence bound was crossed", t_end

    def run(self, cell: Mapping[str, Any]) -> Dict[str, Any]:
        """The table row of ``cell``: ``cell_id``, the cell, the runner's columns and the metrics."""
        _crash_hook(cell)
        result, status, reason, t_end = self.simulate(cell)
        row: Dict[str, Any] = {"cell_id": cell_id(cell), **cell, "flavour": self.context.flavour,
                               "status": status, "reason": reason, "t_end": t_end}
        row.update(cell_metrics(result, row, self.context.observer_fmu))
        return row

    def close(self) -> None:
        """Free the FMU instances."""
        if self.instances is not None:
            self.instances.close()


_RUNNERS: Dict[Tuple[Context, int], CellRunner] = {}


def run_cell(context: Context, cell: Cell) -> Dict[str, Any]:
    """The table row of ``cell``, with this thread's runner of ``context`` (created on first use;
    a Dask worker may run cells in several threads, and FMU instances are not shared between them)."""
    key = (context, threading.get_ident())
    runner = _RUNNERS.get(key)
    if runner is None:
        if not _RUNNERS:
            atexit.register(close_runners)  # the extracted FMUs are deleted when the process ends
        runner = _RUNNERS[key] = CellRunner(context)
    return runner.run(cell)


def close_runners(context: Optional[Context] = None) -> None:
    """Free the FMU instances of this process's runners (of ``context``, or all)."""
    for key in [k for k in _RUNNERS if context is None or k[0] == context]:
        _RUNNERS.pop(key).close()


def failed_row(context: Context, cell: Mapping[str, Any], reason: str) -> Dict[str, Any]:
    """The row of a cell that could not be run (its worker died twice, or a non-FMU error)."""
    row: Dict[str, Any] = {"cell_id": cell_id(cell), **cell, "flavour": context.flavour, "status": "failed",
                           "reason": reason, "t_end": float("nan")}
    try:
        row.update(cell_metrics(None, row, context.observer_fmu))
    except HpdobError:  # pragma: no cover - the metrics need the cell's parameters, which it has
        pass
    return row


def _crash_hook(cell: Mapping[str, Any]) -> None:
    """Exit this process abruptly if :data:`CRASH_ENV` names the cell (tests of dying workers)."""
    wanted = os.environ.get(CRASH_ENV)
    if not wanted:
        return
    identity = cell_id(cell)
    for entry in wanted.split(","):
        target, _, times = entry.partition(":")
        if target not in ("*", identity):
            continue
        if times:
            folder = Path(os.environ[CRASH_ENV + "_DIR"])
            done = len(list(folder.glob(f"{identity}.*")))
            if done >= int(times):
                return
            (folder / f"{identity}.{done}").touch()
        os._exit(70)
