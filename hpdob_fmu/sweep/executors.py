"""Run a sweep's cells: serially, on a local process pool, or on a Dask distributed cluster.

All three call :func:`~.run.run_cell` on every cell and hand each row, as it arrives, to
``on_row`` (the table writer), and each cell that could not be run, with its reason, to
``on_failure``; they differ only in where the cells run:

``serial`` (``--workers 0``)
    in this process, in order; a cell whose run raises is a failure.
local pool (``--workers N``, the default with ``N`` = the core count)
    ``N`` worker processes (started with ``spawn``), each running the cells it was sent in order
    (two at a time in its pipe), so the parent always knows which cell a worker runs.  A worker
    that dies (a crash in an FMU, the OOM killer) loses only that cell: the worker is replaced and
    the cell run once more; a second death makes it a failure with the reason.  A cell whose
    run raises is treated the same.
Dask (``--scheduler ADDRESS``, the ``dask`` extra)
    :mod:`.dask_cluster`: the FMUs go to each worker once, as bytes, and the cells are tasks;
    nothing depends on a shared disk.

A :class:`~.run.WorkerMismatch` (a worker with another package version, or no FMU binary for its
platform) is not a cell's failure: it stops the sweep, on every executor.

Each worker process keeps one :class:`~.run.CellRunner` per sweep, so its FMU instances are
loaded once and reset between cells.  A cell's row does not depend on where it ran: every cell
starts from reset FMUs, and the tests check that the three executors give the same table, bit
for bit.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections import deque
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from typing import Any, Callable, Deque, Dict, List, Optional, Sequence, Union

from ..core.errors import UsageError
from .cells import Cell
from .run import Context, WorkerMismatch, close_runners, run_cell

Row = Dict[str, Any]
OnRow = Callable[[Row], None]
OnFailure = Callable[[Cell, str], None]
ATTEMPTS = 2
"""Runs of a cell whose worker dies before it is a failure (one retry)."""
PREFETCH = 2
"""Cells sent to a pool worker ahead: the next one waits in its pipe while it runs one, so a worker
does not wait for the parent to be scheduled between cells."""
DASK_EXTRA = "pip install 'hpdob-fmu[dask]'"
"""How to install what ``--scheduler`` needs."""


def progress_bar(total: int, progress: Optional[bool], desc: str):
    """The sweep's tqdm bar on stderr (``progress`` None: when stderr is a terminal)."""
    from tqdm import tqdm

    enabled = sys.stderr.isatty() if progress is None else progress
    return tqdm(total=total, unit="cell", desc=desc, file=sys.stderr, disable=not enabled or not total)


def error_text(error: BaseException) -> str:
    """A failure's reason: the exception's type and message, on one line."""
    return " ".join(f"{type(error).__name__}: {error}".split())


def run_serial(context: Context, cells: Sequence[Cell], on_row: OnRow, on_failure: OnFailure,
               progress: Optional[bool] = None) -> None:
    """Run ``cells`` one after the other in this process."""
    try:
        with progress_bar(len(cells), progress, "sweep (serial)") as bar:
            for cell in cells:
                try:
                    on_row(run_cell(context, cell))
                except WorkerMismatch:
                    raise
                except Exception as error:  # noqa: BLE001 - a failure, not raised: the sweep goes on
                    on_failure(cell, error_text(error))
                bar.update(1)
    finally:
        close_runners(context.key)


def _worker(context: Context, connection) -> None:
    """A pool worker: receive ``(index, cell)``, send ``(index, row or None, error text, mismatch)``;
    None ends."""
    try:
        while True:
            message = connection.recv()
            if message is None:
                return
            index, cell = message
            try:
                connection.send((index, run_cell(context, cell), "", False))
            except WorkerMismatch as error:  # the parent stops the sweep
                connection.send((index, None, str(error), True))
            except Exception as error:  # noqa: BLE001 - reported to the parent, which retries the cell
                connection.send((index, None, error_text(error), False))
    except (KeyboardInterrupt, EOFError, BrokenPipeError):  # Ctrl-C reaches the whole group; the parent reports it
        return
    finally:
        close_runners(context.key)


@dataclass
class _Slot:
    process: Any
    connection: Any
    held: Deque[int] = field(default_factory=deque)  # cells sent, in order; the first is running


@dataclass
class _Pool:
    """The local pool's bookkeeping: which worker holds which cell, and each cell's attempts."""

    context: Context
    cells: Sequence[Cell]
    on_row: OnRow
    on_failure: OnFailure
    workers: int
    mp: Any = field(default_factory=lambda: multiprocessing.get_context("spawn"))
    slots: List[_Slot] = field(default_factory=list)
    queue: Deque[int] = field(default_factory=deque)
    attempts: Dict[int, int] = field(default_factory=dict)
    reasons: Dict[int, str] = field(default_factory=dict)

    def start_worker(self) -> _Slot:
        parent, child = self.mp.Pipe()
        process = self.mp.Process(target=_worker, args=(self.context, child), daemon=True)
        process.start()
        child.close()
        return _Slot(process, parent)

    def lost(self, index: int, reason: str, bar) -> None:
        """Cell ``index`` did not complete: run it again, or report it as a failure."""
        self.attempts[index] = self.attempts.get(index, 0) + 1
        self.reasons[index] = reason
        if self.attempts[index] < ATTEMPTS:
            self.queue.appendleft(index)
        else:
            self.on_failure(self.cells[index], f"{reason} (twice)")
            bar.update(1)

    def died(self, i: int, bar) -> None:
        """Worker ``i`` died: its running cell is lost, the ones queued behind it go back; a new worker."""
        slot = self.slots[i]
        slot.process.join()
        running = slot.held.popleft()
        self.queue.extendleft(reversed(slot.held))  # not started: no attempt counted
        self.lost(running, f"worker process died (exit code {slot.process.exitcode})", bar)
        slot.connection.close()
        self.slots[i] = self.start_worker()

    def run(self, progress: Optional[bool]) -> None:
        self.queue.extend(range(len(self.cells)))
        with progress_bar(len(self.cells), progress, f"sweep ({self.workers} workers)") as bar:
            self.slots = [self.start_worker() for _ in range(min(self.workers, len(self.cells)))]
            try:
                while self.queue or any(s.held for s in self.slots):
                    for slot in self.slots:  # keep PREFETCH cells at each worker: no idle round trip
                        while len(slot.held) < PREFETCH and self.queue:
                            index = self.queue.popleft()
                            slot.held.append(index)
                            try:
                                slot.connection.send((index, self.cells[index]))
                            except OSError:  # it died: its sentinel says so below
                                break
                    busy = [s for s in self.slots if s.held]
                    ready = set(wait([s.connection for s in busy] + [s.process.sentinel for s in busy]))
                    for i, slot in enumerate(self.slots):
                        if not slot.held or not (slot.connection in ready or slot.process.sentinel in ready):
                            continue
                        try:
                            index, row, error, mismatch = slot.connection.recv()
                        except (EOFError, OSError):  # the worker died with its first cell
                            self.died(i, bar)
                            continue
                        slot.held.remove(index)
                        if mismatch:
                            raise WorkerMismatch(error)
                        if row is None:
                            self.lost(index, error, bar)
                            continue
                        self.on_row(row)
                        bar.update(1)
            finally:
                for slot in self.slots:
                    try:
                        slot.connection.send(None)
                    except OSError:
                        pass
                for slot in self.slots:
                    slot.process.join(timeout=10)
                    if slot.process.is_alive():
                        slot.process.kill()


def run_pool(context: Context, cells: Sequence[Cell], on_row: OnRow, on_failure: OnFailure, workers: int,
             progress: Optional[bool] = None) -> None:
    """Run ``cells`` on ``workers`` local worker processes (module docstring)."""
    if workers < 1:
        raise UsageError(f"--workers = {workers!r} must be >= 1 for the process pool (0 runs serially)")
    if cells:
        _Pool(context, cells, on_row, on_failure, workers).run(progress)


def run_dask(context: Context, cells: Sequence[Cell], on_row: OnRow, on_failure: OnFailure,
             scheduler: Union[str, Any], progress: Optional[bool] = None) -> None:
    """Run ``cells`` on the Dask cluster at ``scheduler`` (an address, a scheduler file or a cluster)."""
    try:  # here, not at the top: Dask is an optional extra, needed only by this executor
        from . import dask_cluster
    except ImportError as error:
        raise UsageError(f"--scheduler needs Dask, the 'dask' extra of hpdob-fmu ({error}): {DASK_EXTRA}") from None
    dask_cluster.run(context, cells, on_row, on_failure, scheduler, progress)


def run_cells(context: Context, cells: Sequence[Cell], on_row: OnRow, on_failure: OnFailure,
              workers: Optional[int] = None, scheduler: Optional[Union[str, Any]] = None,
              progress: Optional[bool] = None) -> str:
    """Run ``cells`` on the executor the arguments choose; its name (``serial``, ``pool``, ``dask``)."""
    if scheduler is not None:
        run_dask(context, cells, on_row, on_failure, scheduler, progress)
        return "dask"
    if workers is None:
        workers = os.cpu_count() or 1
    if workers == 0:
        run_serial(context, cells, on_row, on_failure, progress)
        return "serial"
    run_pool(context, cells, on_row, on_failure, workers, progress)
    return "pool"
