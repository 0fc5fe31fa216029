"""A whole sweep: read and expand the file, find or build the FMUs, run the missing cells, write the table.

:func:`run_sweep` is what ``hpdob-fmu sweep SPEC --dest DIR`` does.  Into ``DIR`` it writes

- ``fmus/``: the FMUs, unless ``fmu_dir`` is given: the native FMI 2.0 flavour when it can be
  built here, else the PythonFMU one (the flavour goes into every row);
- ``system.ssd``: the system of a configuration key (a sweep of an ``.ssd`` file runs that file
  with the FMUs of the folder);
- ``sweep.csv``: one row per cell, appended as cells finish; a second run with the same file and
  folder skips the cells the table has (resume);
- ``sweep.parquet``: the same table, written when the sweep ends (also when it stops early);
- ``failed.csv``: the cells of this run that could not be run (an exception, a worker that died on
  them twice), with their reason; they are not in the table, so running the same command again
  runs them again.  Removed by a run without failures.

A worker that cannot run the sweep at all (:class:`~.run.WorkerMismatch`: another package
version, no FMU binary for its platform) stops it: the error propagates after the rows that
completed are written.
- ``sweep.spec.json``: the sweep file that started the table and its hash.

Every row carries the sweep's ``spec_hash`` and ``fmus_hash``: a table of another sweep file or of
other FMUs is never resumed (their rows would mix), a torn last row is dropped before appending.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple, Union

from ..core.errors import HpdobError, UsageError
from ..cosim.ssd_writer import ssd_text
from ..cosim.system import read_ssd
from ..fmus import flavours
from ..loop.configurations import BY_KEY
from . import cells as cells_module
from . import table
from .executors import run_cells
from .run import FAILED, Context, make_context
from .spec import MAX_CELLS, SweepSpec, load, spec_hash

FAILED_CSV_NAME = "failed.csv"
SHOWN_REASONS = 5
"""Distinct failure reasons that a summary line quotes (``failed.csv`` has every one)."""


class CellsFailed(HpdobError, RuntimeError):
    """Cells of a sweep could not be run (:meth:`SweepOutcome.failure_summary`), for callers that
    need every cell (the paper's plane)."""


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did: cells in the file, skipped (already in the table), run, by status
    (``failed`` counts the cells without a row), and the reasons of the failures."""

    csv: Path
    parquet: Path
    flavour: str
    executor: str
    cells: int
    skipped: int
    statuses: Dict[str, int]
    seconds: float
    failures: Tuple[Tuple[str, str], ...] = ()  # (cell_id, reason) of each failed cell
    failed_csv: Optional[Path] = None

    def failure_reasons(self) -> List[Tuple[str, int]]:
        """The distinct reasons of the failures and how many cells each, most frequent first."""
        counts: Dict[str, int] = {}
        for _, reason in self.failures:
            counts[reason] = counts.get(reason, 0) + 1
        return sorted(counts.items(), key=lambda item: -item[1])

    def failure_summary(self) -> str:
        """One line: how many cells failed, where they are listed, their distinct reasons."""
        distinct = self.failure_reasons()
        reasons = "; ".join(f"{reason} [{n} cell{'s' * (n > 1)}]" for reason, n in distinct[:SHOWN_REASONS])
        if len(distinct) > SHOWN_REASONS:
            reasons += f"; and {len(distinct) - SHOWN_REASONS} other reasons"
        return (f"{len(self.failures)} of {self.cells - self.skipped} cells failed and have no row (each with its "
                f"reason in {self.failed_csv}; the same command runs them again): {reasons}")


def prepare_fmus(dest: Path, fmu_dir: Optional[Path], log: Callable[[str], None],
                 flavour: Optional[str] = None) -> tuple:
    """``(folder, flavour)`` of the FMUs: ``fmu_dir``, else ``dest/fmus`` (built there if empty, of
    ``flavour``, by default :func:`hpdob_fmu.fmus.flavours.default`); the first line logged says
    which flavour and why."""
    if fmu_dir is not None:
        found = flavours.detect(Path(fmu_dir))
        log(f"flavour: {found} (the FMUs in {fmu_dir})")
        return Path(fmu_dir).resolve(), found
    folder = (dest / "fmus").resolve()
    if folder.is_dir() and any(folder.glob("*.fmu")):
        found = flavours.detect(folder)
        if flavour is not None and found != flavour:
            raise UsageError(f"--flavour {flavour}: {folder} already holds {found} FMUs (empty it to rebuild)")
        log(f"flavour: {found} (the FMUs already in {folder})")
        return folder, found
    chosen, line = flavours.choose(flavour)
    log(line)
    log(f"building the {chosen} FMUs into {folder}")
    return flavours.build(chosen, folder), chosen


def system_file(spec: SweepSpec, dest: Path, fmu_dir: Path) -> Path:
    """The system file the workers read (with ``fmu_dir``): the spec's, or one written for its key."""
    if spec.system_file is not None:
        return spec.system_file

    path = dest / "system.ssd"
    text = ssd_text(BY_KEY[spec.system], Path(os.path.relpath(fmu_dir, dest.resolve())).as_posix())
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)
    return path.resolve()


def context_of(spec: SweepSpec, dest: Path, fmu_dir: Path, flavour: str) -> Context:
    """The workers' :class:`~.run.Context` of ``spec`` with the FMUs of ``fmu_dir`` (the system is
    read here: the workers get it, not the file)."""
    system = read_ssd(system_file(spec, dest, fmu_dir), fmu_dir=fmu_dir)
    return make_context(system, fmu_dir, flavour, spec.schedule, spec.stop_time, spec.swept,
                        spec.components.get("observer"))


RESUME_ADVICE = ("resuming would mix their rows: write into another --dest, or give --new-table to move the old "
                 "table aside")


def fmus_hash(spec: SweepSpec, fmu_dir: Path) -> str:
    """A 16-hex-digit hash of the bytes of the FMUs the sweep's components use, by name."""
    digest = hashlib.sha256()
    for name in sorted(set(spec.components.values())):
        digest.update(name.encode())
        digest.update(hashlib.sha256((Path(fmu_dir) / f"{name}.fmu").read_bytes()).digest())
    return digest.hexdigest()[:16]


def set_aside(csv_path: Path) -> Path:
    """Rename the table (and its Parquet twin) to the first free ``sweep.old<N>.csv``; the new name."""
    n = 1
    while csv_path.with_name(f"{csv_path.stem}.old{n}{csv_path.suffix}").exists():
        n += 1
    aside = csv_path.with_name(f"{csv_path.stem}.old{n}{csv_path.suffix}")
    os.replace(csv_path, aside)
    parquet = csv_path.with_name(table.PARQUET_NAME)
    if parquet.is_file():
        os.replace(parquet, aside.with_suffix(".parquet"))
    return aside


def run_sweep(spec_path: Union[str, Path], dest: Union[str, Path], workers: Optional[int] = None,
              scheduler: Optional[Any] = None, fmu_dir: Optional[Path] = None, progress: Optional[bool] = None,
              log: Callable[[str], None] = print, max_cells: int = MAX_CELLS, new_table: bool = False,
              flavour: Optional[str] = None) -> SweepOutcome:
    """Run the sweep file ``spec_path`` into the folder ``dest`` (module docstring).

    Every check of the file and of every cell's values is made before any FMU is built or run.
    ``workers`` = 0 runs serially in this process; ``scheduler`` (a Dask address or cluster)
    overrides ``workers``.  A table in ``dest`` of another sweep (or of other FMUs) is refused, or
    with ``new_table`` renamed to ``sweep.old<N>.csv`` first; a torn last row is dropped.
    """
    started = time.perf_counter()
    spec = load(spec_path, max_cells)
    cells = cells_module.expand(spec)
    dest = Path(dest)
    if dest.exists() and not dest.is_dir():
        raise UsageError(f"--dest {dest}: is a file, not a folder")
    dest.mkdir(parents=True, exist_ok=True)
    csv_path, failed_path = dest / table.CSV_NAME, dest / FAILED_CSV_NAME
    expected = spec_hash(spec)
    if csv_path.is_file() and new_table:
        log(f"the old table is now {set_aside(csv_path)}")
    if table.drop_torn_row(csv_path):
        log(f"dropped the torn last row of {csv_path} (a sweep stopped while writing it): its cell runs again")
    table.check_belongs(csv_path, spec.source, expected, advice=RESUME_ADVICE)
    if not table.column(csv_path, "cell_id"):
        (dest / table.OWNER_NAME).write_text(json.dumps({"spec": str(Path(spec_path).resolve()), "spec_hash": expected}))
    done = table.done_ids(csv_path)
    todo = [c for c in cells if cells_module.cell_id(c) not in done]
    log(f"{len(cells)} cells, {len(cells) - len(todo)} already in {csv_path}, {len(todo)} to run")
    statuses: Dict[str, int] = {}
    failures: List[Tuple[str, str]] = []
    asked, executor, flavour = flavour, "none", ""
    if todo:  # refused before anything is written
        folder, flavour = prepare_fmus(dest, fmu_dir, log, asked)
        fmus = fmus_hash(spec, folder)
        table.check_belongs(csv_path, "these FMUs", fmus, "fmus_hash", RESUME_ADVICE)
    failed_path.unlink(missing_ok=True)  # what failed before is run again (it has no row)
    try:
        if todo:
            context = context_of(spec, dest, folder, flavour)
            with table.TableWriter(csv_path) as writer, table.TableWriter(failed_path) as failed:
                def on_row(row: Dict[str, Any]) -> None:
                    row = {**row, **dict(zip(table.IDENTITY_COLUMNS, (expected, fmus)))}
                    writer.append(row)
                    statuses[row["status"]] = statuses.get(row["status"], 0) + 1

                def on_failure(cell: Dict[str, Any], reason: str) -> None:
                    identity = cells_module.cell_id(cell)
                    failed.append({"cell_id": identity, "reason": reason, **cell})
                    failures.append((identity, reason))
                    statuses[FAILED] = statuses.get(FAILED, 0) + 1

                executor = run_cells(context, todo, on_row, on_failure, workers=workers, scheduler=scheduler,
                                     progress=progress)
    finally:  # also when a worker mismatch stops the sweep: the Parquet table of what completed
        parquet = dest / table.PARQUET_NAME
        if csv_path.is_file():
            table.write_parquet(csv_path, parquet)
    return SweepOutcome(csv_path, parquet, flavour, executor, len(cells), len(cells) - len(todo), statuses,
                        time.perf_counter() - started, tuple(failures), failed_path if failures else None)
