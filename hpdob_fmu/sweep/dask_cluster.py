"""Run a sweep's cells on a Dask distributed cluster whose workers share nothing with the client
but the package (``hpdob-fmu sweep --scheduler ADDRESS``; the ``dask`` extra).

Only the Dask executor imports this module (:func:`.executors.run_dask`), so Dask stays an
optional dependency.  What travels, and how:

- **the FMUs**, as bytes, once per worker: :class:`FmuShipment` is a Dask worker plugin that the
  client registers for the sweep; the scheduler hands it to every worker, those already there and
  those that join later, and each writes the files into a folder of its own local directory
  (``worker.local_directory``), where :func:`~.run.check_worker` checks their SHA-256 before the
  first cell.  The plugin is unregistered at the end, which deletes the folder;
- **the system and the cell's values**, with every task: the :class:`~.run.Context` (the system
  as read on the client, a few kB) and the cell;
- **the rows**, back to the client, which writes them as they arrive.

At most :func:`window` cells are in flight at once (submitted, running or finished but not yet
written), so the client's memory does not grow with the number of cells.  A cell whose run raises
is run once more (``retries=1``) and is then a failure; Dask moves the cells of a worker that dies
to the others and gives up on a cell after its ``distributed.scheduler.allowed-failures`` deaths
(``KilledWorker``), a failure too.  A worker that cannot run the sweep (another package version,
no FMU binary for its platform) answers its first cell with a :class:`Mismatch` instead of raising
(Dask would retry an exception elsewhere and go on): the client cancels what is in flight and
raises the :class:`~.run.WorkerMismatch`, naming that worker.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Union

from distributed import Client, WorkerPlugin, as_completed, get_worker

from ..core.errors import UsageError
from .cells import Cell, cell_id
from .executors import OnFailure, OnRow, error_text, progress_bar
from .run import Context, WorkerMismatch, close_runners, run_cell

SHIPPED = "hpdob-fmu"
"""The folder of the shipped FMUs in a worker's local directory (one subfolder per sweep)."""
WINDOW = 64
"""Cells in flight at least (:func:`window`)."""
CONNECT_TIMEOUT = 30
"""Seconds to reach the scheduler."""


def shipped_folder(local_directory: Union[str, Path], name: str) -> Path:
    """Where the worker with this local directory keeps the FMUs of the shipment ``name``."""
    return Path(local_directory) / SHIPPED / name


class FmuShipment(WorkerPlugin):
    """The FMUs of one sweep as bytes (``{file name: content}``), written into each worker's own
    local directory when the worker takes the plugin, deleted when it is removed."""

    def __init__(self, name: str, files: Dict[str, bytes]) -> None:
        self.name = name  # the plugin's name on the cluster, and its folder's
        self.files = files

    def setup(self, worker) -> None:
        folder = shipped_folder(worker.local_directory, self.name)
        folder.mkdir(parents=True, exist_ok=True)
        for name, data in self.files.items():
            partial = folder / f".{name}.part"
            partial.write_bytes(data)
            os.replace(partial, folder / name)  # a cell never sees half a file

    def teardown(self, worker) -> None:
        shutil.rmtree(shipped_folder(worker.local_directory, self.name), ignore_errors=True)


def shipment(context: Context) -> FmuShipment:
    """The plugin carrying the FMUs of ``context`` (named by their hashes and this run)."""
    files = {name: (context.fmu_dir / name).read_bytes() for name, _ in context.fmus}
    content = hashlib.sha256(repr(context.fmus).encode()).hexdigest()[:16]
    # a name per run: two clients sweeping the same FMUs at once each remove only their own folder
    return FmuShipment(f"fmus-{content}-{uuid.uuid4().hex[:8]}", files)


@dataclass(frozen=True)
class Mismatch:
    """A worker's answer instead of a row: it cannot run the sweep (the message says why)."""

    message: str


def run_on_worker(context: Context, shipment_name: str, cell: Cell) -> Union[Dict[str, Any], Mismatch]:
    """The task of one cell on a Dask worker: its row, with the FMUs of this worker's own copy."""
    worker = get_worker()
    local = context.at(shipped_folder(worker.local_directory, shipment_name))
    try:
        return run_cell(local, cell, worker=f"{worker.address} (host {os.uname().nodename}, "
                                             f"local directory {worker.local_directory})")
    except WorkerMismatch as error:  # not raised: Dask would run the cell elsewhere and go on
        return Mismatch(str(error))


def connect(scheduler: Union[str, Any]) -> Client:
    """A client of the cluster: ``scheduler`` is an address, a scheduler file (JSON, as
    ``dask scheduler --scheduler-file`` writes it) or a cluster object."""
    try:
        if isinstance(scheduler, (str, Path)) and Path(scheduler).is_file():
            return Client(scheduler_file=str(scheduler), timeout=CONNECT_TIMEOUT)
        return Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as error:
        raise UsageError(f"--scheduler {str(scheduler)!r}: cannot connect to a Dask scheduler: "
                         f"{error_text(error)}") from None


def window(client: Client) -> int:
    """How many cells to keep in flight: two per worker thread, at least :data:`WINDOW`."""
    return max(WINDOW, 2 * sum(client.nthreads().values()))


def run(context: Context, cells: Sequence[Cell], on_row: OnRow, on_failure: OnFailure,
        scheduler: Union[str, Any], progress: Optional[bool] = None) -> None:
    """Run ``cells`` on the cluster at ``scheduler`` (module docstring)."""
    client = connect(scheduler)
    plugin: Optional[FmuShipment] = None
    in_flight: Dict[Any, Cell] = {}
    try:
        plugin = shipment(context)
        try:
            client.register_plugin(plugin, name=plugin.name)
        except Exception as error:  # noqa: BLE001 - a worker that cannot take it (unpickling, disk)
            raise WorkerMismatch(f"a worker could not take the sweep's FMUs ({error_text(error)}): every "
                                 f"worker needs hpdob-fmu {context.version}, the client's version") from None
        pending = iter(cells)
        completed = as_completed()

        def submit_next() -> None:
            cell = next(pending, None)
            if cell is not None:
                future = client.submit(run_on_worker, context, plugin.name, cell, retries=1, pure=False,
                                       key=f"hpdob-cell-{context.key}-{cell_id(cell)}-{plugin.name[-8:]}")
                in_flight[future] = cell
                completed.add(future)

        for _ in range(window(client)):
            submit_next()
        with progress_bar(len(cells), progress, "sweep (dask)") as bar:
            for future in completed:
                cell = in_flight.pop(future)
                try:
                    row = future.result()
                except Exception as error:  # noqa: BLE001 - KilledWorker, or an error raised twice
                    on_failure(cell, error_text(error))
                else:
                    if isinstance(row, Mismatch):
                        raise WorkerMismatch(row.message)
                    on_row(row)
                future.release()
                bar.update(1)
                submit_next()
    finally:
        if in_flight:  # stopped early: nothing more to run
            client.cancel(list(in_flight))
        try:  # free the workers' FMU instances (they outlive the sweep otherwise), then their FMUs
            client.run(close_runners, context.key)
            if plugin is not None:
                client.unregister_worker_plugin(plugin.name)
        except Exception:  # noqa: BLE001 - a worker that is gone has nothing to free
            pass
        client.close()
