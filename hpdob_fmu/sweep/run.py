"""Run one sweep cell: one closed-loop co-simulation through the FMUs, and its table row.

A :class:`Context` is what every worker needs to run any cell of a sweep (picklable, a few kB):
the system itself (read on the client, not a file the worker must find), the names and SHA-256
of its FMUs and the folder where this process finds them, their flavour, the schedule, the stop
time, which parameters the axes set and the client's package version.  A Dask worker gets the
FMUs as bytes and runs with its own folder (:mod:`.dask_cluster`); the local executors use the
client's.  :class:`CellRunner` holds one worker's :class:`~hpdob_fmu.cosim.master.Instances`: the
FMUs are extracted and instantiated for the first cell and reset (``fmi2Reset``) for every later
one, so a cell costs about one plain ``Master.run`` of the same length minus the loading
(``benchmarks/sweep.py`` measures both).  :func:`run_cell` is the function the executors call in
their workers; it keeps one runner per process, thread and context, and before the first one
checks that this worker can run the sweep at all (:func:`check_worker`: the client's package
version, a binary of every FMU for this platform), raising :class:`WorkerMismatch` otherwise.

A cell's numerical fate is a result, never an exception:

``ok``
    the run reached the stop time;
``diverged``
    the tracking error or the estimate crossed a divergence bound
    (:data:`~hpdob_fmu.sweep.metrics.TRACKING_BOUND`, :data:`~hpdob_fmu.sweep.metrics.ESTIMATE_BOUND`;
    checked every :data:`~hpdob_fmu.cosim.kernel.CHUNK` macro steps) and the run was stopped there;
``refused``
    an FMU refused a step or a parameter (non-finite values, a bound checked only at
    initialisation): ``reason`` holds the FMU's message (its own: a reused instance starts each
    cell with an empty log), ``t_end`` the time;
and a cell that could not be run (an exception, a worker that died on it twice) is a failure
that the executors report (:data:`FAILED`), not a row: the table holds what completed.

``t_end`` is the time of the last recorded row.
"""

from __future__ import annotations

import atexit
import dataclasses
import hashlib
import math
import os
import socket
import threading
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from .. import __version__
from ..core.errors import CosimError, HpdobError
from ..cosim.system import System
from .cells import Cell, cell_id

CRASH_ENV = "HPDOB_FMU_SWEEP_CRASH"
"""Test hook: a worker whose cell has one of these comma-separated ``cell_id`` (``*``: any) exits
abruptly, as a worker killed by the system would; ``ID:N`` crashes only the first N attempts at
that cell (counted by files in the folder named by ``HPDOB_FMU_SWEEP_CRASH_DIR``)."""
FAILED = "failed"
"""The status the summaries give a cell that could not be run (it has no row in the table)."""


class WorkerMismatch(HpdobError, RuntimeError):
    """This worker cannot run the sweep: another package version, or no FMU binary for its platform."""


@dataclass(frozen=True, eq=False)
class Context:
    """What a worker needs to run any cell of one sweep (the module docstring); ``key`` identifies it."""

    key: str  # a hash of everything below but fmu_dir: the same on every worker
    system: System  # components named by FMU file name; where the files are: fmu_dir
    fmus: Tuple[Tuple[str, str], ...]  # (file name, SHA-256) of each FMU the system uses
    fmu_dir: Path  # where this process finds them
    flavour: str  # "native2", "pythonfmu", ...
    schedule: str
    stop_time: float
    swept: Tuple[str, ...]  # the "component.parameter" names the axes set
    observer_fmu: Optional[str]  # FMU of the "observer" component, for the metrics
    version: str  # the client's package version

    def at(self, fmu_dir: Path) -> "Context":
        """This context with its FMUs in ``fmu_dir`` (a worker's own copy; same key)."""
        return dataclasses.replace(self, fmu_dir=Path(fmu_dir))

    def system_here(self) -> System:
        """The system with each component's FMU in :attr:`fmu_dir`."""
        return dataclasses.replace(self.system, components=tuple(
            dataclasses.replace(c, fmu=self.fmu_dir / c.fmu.name) for c in self.system.components))


def file_digest(path: Path) -> str:
    """SHA-256 of a file, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def make_context(system: System, fmu_dir: Path, flavour: str, schedule: str, stop_time: float,
                 swept: Tuple[str, ...], observer_fmu: Optional[str]) -> Context:
    """The :class:`Context` of a sweep of ``system`` whose FMUs are in ``fmu_dir`` (hashed here)."""
    fmu_dir = Path(fmu_dir)
    names = sorted({c.fmu.name for c in system.components})
    fmus = tuple((name, file_digest(fmu_dir / name)) for name in names)
    portable = dataclasses.replace(system, source=None, components=tuple(
        dataclasses.replace(c, fmu=Path(c.fmu.name)) for c in system.components))
    key = hashlib.sha256(repr((portable, fmus, flavour, schedule, stop_time, swept, observer_fmu,
                               __version__)).encode()).hexdigest()[:16]
    return Context(key, portable, fmus, fmu_dir, flavour, schedule, stop_time, tuple(swept), observer_fmu,
                   __version__)


def this_worker() -> str:
    """How a local worker is named in messages: host and process id."""
    return f"{socket.gethostname()} (pid {os.getpid()})"


def fmu_platforms(path: Path) -> Tuple[str, ...]:
    """The platform folders of an FMU's ``binaries/`` (``linux64``, ``x86_64-linux``, ...)."""
    with zipfile.ZipFile(path) as archive:
        return tuple(sorted({n.split("/")[1] for n in archive.namelist()
                             if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[1]}))


def check_worker(context: Context, worker: str) -> None:
    """Raise :class:`WorkerMismatch` (one line: the worker, what differs, the fix) unless this
    process has the client's package version and a binary of each FMU for its platform."""
    if context.version != __version__:
        raise WorkerMismatch(f"worker {worker} has hpdob-fmu {__version__}, the client {context.version}: "
                             f"install hpdob-fmu {context.version} on the workers (the client's version)")
    import fmpy

    here = (fmpy.platform, fmpy.platform_tuple)  # FMI 2.0 and FMI 3.0 names of this platform
    for name, digest in context.fmus:
        path = context.fmu_dir / name
        if not path.is_file() or file_digest(path) != digest:
            raise WorkerMismatch(f"worker {worker} has no copy of {name} (SHA-256 {digest[:12]}...) in "
                                 f"{context.fmu_dir}: the client sends the FMUs to the workers; rerun the sweep")
        platforms = fmu_platforms(path)
        if not any(p in platforms for p in here):
            raise WorkerMismatch(f"worker {worker} runs on {here[0]} ({here[1]}), and {name} has binaries for "
                                 f"{', '.join(platforms) or 'no platform'} only: give FMUs built for {here[0]} "
                                 "(hpdob-fmu build --native --platforms LIST; --fmu-dir) or run the workers on "
                                 "one of those platforms")


class CellRunner:
    """Runs cells of one :class:`Context`, reusing its FMU instances (``reuse=False``: load per cell)."""

    def __init__(self, context: Context, reuse: bool = True) -> None:
        from ..cosim.master import Instances

        self.context = context
        self.system = context.system_here()
        self.instances = Instances() if reuse else None
        self.lock = threading.Lock()  # held while a cell runs: close_runners may come from another thread

    def simulate(self, cell: Mapping[str, Any]) -> Tuple[Optional[np.ndarray], str, str, float]:
        """``(result or None, status, reason, t_end)`` of one cell's co-simulation (module docstring)."""
        from ..cosim.master import Master
        from .metrics import divergence_mask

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
        from .metrics import cell_metrics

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


_RUNNERS: Dict[Tuple[str, int], CellRunner] = {}


def run_cell(context: Context, cell: Cell, worker: Optional[str] = None) -> Dict[str, Any]:
    """The table row of ``cell``, with this thread's runner of ``context`` (created on first use,
    after :func:`check_worker`; a Dask worker may run cells in several threads, and FMU instances
    are not shared between them).  ``worker`` names this process in a :class:`WorkerMismatch`."""
    key = (context.key, threading.get_ident())
    runner = _RUNNERS.get(key)
    if runner is None:
        check_worker(context, worker or this_worker())
        if not _RUNNERS:
            atexit.register(close_runners)  # the extracted FMUs are deleted when the process ends
        runner = _RUNNERS[key] = CellRunner(context)
    with runner.lock:
        return runner.run(cell)


def close_runners(key: Optional[str] = None) -> None:
    """Free the FMU instances of this process's runners (of the context ``key``, or all)."""
    for runner_key in [k for k in _RUNNERS if key is None or k[0] == key]:
        runner = _RUNNERS.pop(runner_key)
        with runner.lock:  # a Dask worker may still run a cancelled cell in its thread
            runner.close()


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
