"""Run a sweep's cells: serially, on a local process pool, or on a Dask distributed cluster.

All three call :func:`~.run.run_cell` on every cell and hand each row, as it arrives, to
``on_row`` (the table writer); they differ only in where the cells run:

``serial`` (``--workers 0``)
    in this process, in order.
local pool (``--workers N``, the default with ``N`` = the core count)
    ``N`` worker processes (started with ``spawn``), each running the cells it was sent in order
    (two at a time in its pipe), so the parent always knows which cell a worker runs.  A worker
    that dies (a crash in an FMU, the OOM killer) loses only that cell: the worker is replaced and
    the cell run once more; a second death records it as ``failed`` with the reason.  A cell whose
    run raises is treated the same.
Dask (``--scheduler ADDRESS``)
    ``dask.distributed.Client(ADDRESS).submit`` per cell (``retries=1``); Dask itself moves the
    cells of a dead worker elsewhere and gives up on a cell after its ``allowed-failures``
    (``KilledWorker``), which is then recorded as ``failed``.  The workers need this package and
    must see the sweep's folder (its system file and FMUs) at the same path.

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

from tqdm import tqdm

from ..core.errors import UsageError
from .cells import Cell, cell_id
from .run import Context, close_runners, failed_row, run_cell

Row = Dict[str, Any]
OnRow = Callable[[Row], None]
ATTEMPTS = 2
"""Runs of a cell whose worker dies before it is recorded as failed (one retry)."""
PREFETCH = 2
"""Cells sent to a pool worker ahead: the next one waits in its pipe while it runs one, so a worker
does not wait for the parent to be scheduled between cells."""


def _progress(total: int, progress: Optional[bool], desc: str):
    enabled = sys.stderr.isatty() if progress is None else progress
    return tqdm(total=total, unit="cell", desc=desc, file=sys.stderr, disable=not enabled or not total)


def run_serial(context: Context, cells: Sequence[Cell], on_row: OnRow, progress: Optional[bool] = None) -> None:
    """Run ``cells`` one after the other in this process."""
    try:
        with _progress(len(cells), progress, "sweep (serial)") as bar:
            for cell in cells:
                try:
                    row = run_cell(context, cell)
                except Exception as error:  # noqa: BLE001 - recorded, not raised: the sweep goes on
                    row = failed_row(context, cell, f"{type(error).__name__}: {error}")
                on_row(row)
                bar.update(1)
    finally:
        close_runners(context)


def _worker(context: Context, connection) -> None:
    """A pool worker: receive ``(index, cell)``, send ``(index, row or None, error text)``; None ends."""
    try:
        while True:
            message = connection.recv()
            if message is None:
                return
            index, cell = message
            try:
                connection.send((index, run_cell(context, cell), ""))
            except Exception as error:  # noqa: BLE001 - reported to the parent, which retries the cell
                connection.send((index, None, f"{type(error).__name__}: {error}"))
    except (KeyboardInterrupt, EOFError, BrokenPipeError):  # Ctrl-C reaches the whole group; the parent reports it
        return
    finally:
        close_runners(context)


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
        """Cell ``index`` did not complete: run it again, or record it as failed."""
        self.attempts[index] = self.attempts.get(index, 0) + 1
        self.reasons[index] = reason
        if self.attempts[index] < ATTEMPTS:
            self.queue.appendleft(index)
        else:
            self.on_row(failed_row(self.context, self.cells[index],
                                   f"{reason} (twice; cell {cell_id(self.cells[index])})"))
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
        with _progress(len(self.cells), progress, f"sweep ({self.workers} workers)") as bar:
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
                            index, row, error = slot.connection.recv()
                        except (EOFError, OSError):  # the worker died with its first cell
                            self.died(i, bar)
                            continue
                        slot.held.remove(index)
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


def run_pool(context: Context, cells: Sequence[Cell], on_row: OnRow, workers: int,
             progress: Optional[bool] = None) -> None:
    """Run ``cells`` on ``workers`` local worker processes (module docstring)."""
    if workers < 1:
        raise UsageError(f"--workers = {workers!r} must be >= 1 for the process pool (0 runs serially)")
    if cells:
        _Pool(context, cells, on_row, workers).run(progress)


def run_dask(context: Context, cells: Sequence[Cell], on_row: OnRow, scheduler: Union[str, Any],
             progress: Optional[bool] = None) -> None:
    """Run ``cells`` on the Dask cluster at ``scheduler`` (an address, or a cluster object)."""
    try:
        from dask.distributed import Client, as_completed  # 0.5-2 s to import: only this executor needs it
    except ImportError as error:  # pragma: no cover - a dependency of the package
        raise UsageError(f"--scheduler needs dask.distributed: {error}") from None
    try:
        client = Client(scheduler, timeout=30)
    except (OSError, TimeoutError, ValueError) as error:
        raise UsageError(f"--scheduler {scheduler!r}: cannot connect to a Dask scheduler: {error}") from None
    try:
        futures = {client.submit(run_cell, context, cell, key=f"hpdob-sweep-{cell_id(cell)}", retries=1,
                                 pure=False): cell for cell in cells}
        with _progress(len(cells), progress, "sweep (dask)") as bar:
            for future in as_completed(futures):
                try:
                    row = future.result()
                except Exception as error:  # noqa: BLE001 - KilledWorker, or an error raised twice
                    row = failed_row(context, futures[future], f"{type(error).__name__}: {error}")
                on_row(row)
                bar.update(1)
    finally:
        try:  # free the workers' FMU instances and delete their extracted FMUs (they outlive the sweep)
            client.run(close_runners, context)
        except Exception:  # noqa: BLE001 - a worker that is gone has nothing to free
            pass
        client.close()


def run_cells(context: Context, cells: Sequence[Cell], on_row: OnRow, workers: Optional[int] = None,
              scheduler: Optional[Union[str, Any]] = None, progress: Optional[bool] = None) -> str:
    """Run ``cells`` on the executor the arguments choose; its name (``serial``, ``pool``, ``dask``)."""
    if scheduler is not None:
        run_dask(context, cells, on_row, scheduler, progress)
        return "dask"
    if workers is None:
        workers = os.cpu_count() or 1
    if workers == 0:
        run_serial(context, cells, on_row, progress)
        return "serial"
    run_pool(context, cells, on_row, workers, progress)
    return "pool"
