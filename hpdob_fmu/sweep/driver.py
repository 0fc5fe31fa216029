"""A whole sweep: read and expand the file, find or build the FMUs, run the missing cells, write the table.

:func:`run_sweep` is what ``hpdob-fmu sweep SPEC --dest DIR`` does.  Into ``DIR`` it writes

- ``fmus/``: the FMUs, unless ``fmu_dir`` is given: the native FMI 2.0 flavour when it can be
  built here, else the PythonFMU one (the flavour goes into every row);
- ``system.ssd``: the system of a configuration key (a sweep of an ``.ssd`` file runs that file
  with the FMUs of the folder);
- ``sweep.csv``: one row per cell, appended as cells finish; a second run with the same file and
  folder skips the cells the table has (resume);
- ``sweep.parquet``: the same table, written when the sweep ends.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Optional, Union

from ..core.errors import UsageError
from . import cells as cells_module
from . import table
from .executors import run_cells
from .run import Context
from .spec import SweepSpec, load


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did: cells in the file, skipped (already in the table), run, by status."""

    csv: Path
    parquet: Path
    flavour: str
    executor: str
    cells: int
    skipped: int
    statuses: Dict[str, int]
    seconds: float


def prepare_fmus(dest: Path, fmu_dir: Optional[Path], log: Callable[[str], None],
                 flavour: Optional[str] = None) -> tuple:
    """``(folder, flavour)`` of the FMUs: ``fmu_dir``, else ``dest/fmus`` (built there if empty, of
    ``flavour``, by default :func:`hpdob_fmu.fmus.flavours.default`); the first line logged says
    which flavour and why."""
    from ..fmus import flavours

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
    from ..cosim.configurations import BY_KEY
    from ..cosim.ssd_writer import ssd_text

    path = dest / "system.ssd"
    text = ssd_text(BY_KEY[spec.system], Path(os.path.relpath(fmu_dir, dest.resolve())).as_posix())
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)
    return path.resolve()


def context_of(spec: SweepSpec, dest: Path, fmu_dir: Path, flavour: str) -> Context:
    """The workers' :class:`~.run.Context` of ``spec`` with the FMUs of ``fmu_dir``."""
    return Context(system_file=system_file(spec, dest, fmu_dir), fmu_dir=fmu_dir, flavour=flavour,
                   schedule=spec.schedule, stop_time=spec.stop_time, swept=spec.swept,
                   observer_fmu=spec.components.get("observer"))


def run_sweep(spec_path: Union[str, Path], dest: Union[str, Path], workers: Optional[int] = None,
              scheduler: Optional[Any] = None, fmu_dir: Optional[Path] = None, progress: Optional[bool] = None,
              log: Callable[[str], None] = print, flavour: Optional[str] = None) -> SweepOutcome:
    """Run the sweep file ``spec_path`` into the folder ``dest`` (module docstring).

    Every check of the file and of every cell's values is made before any FMU is built or run.
    ``workers`` = 0 runs serially in this process; ``scheduler`` (a Dask address or cluster)
    overrides ``workers``.
    """
    started = time.perf_counter()
    spec = load(spec_path)
    cells = cells_module.expand(spec)
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    csv_path = dest / table.CSV_NAME
    done = table.done_ids(csv_path)
    todo = [c for c in cells if cells_module.cell_id(c) not in done]
    log(f"{len(cells)} cells, {len(cells) - len(todo)} already in {csv_path}, {len(todo)} to run")
    statuses: Dict[str, int] = {}
    asked, executor, flavour = flavour, "none", ""
    if todo:
        folder, flavour = prepare_fmus(dest, fmu_dir, log, asked)
        context = context_of(spec, dest, folder, flavour)
        with table.TableWriter(csv_path) as writer:
            def on_row(row: Dict[str, Any]) -> None:
                writer.append(row)
                statuses[row["status"]] = statuses.get(row["status"], 0) + 1

            executor = run_cells(context, todo, on_row, workers=workers, scheduler=scheduler, progress=progress)
    parquet = table.write_parquet(csv_path, dest / table.PARQUET_NAME) if csv_path.is_file() else dest / table.PARQUET_NAME
    return SweepOutcome(csv_path, parquet, flavour, executor, len(cells), len(cells) - len(todo), statuses,
                        time.perf_counter() - started)
