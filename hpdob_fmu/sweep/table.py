"""The result table of a sweep: one row per cell, appended to a CSV file as cells finish.

Columns: ``cell_id``, every ``"component.parameter"``, the axis columns of linked axes,
``schedule``, ``stop_time``, then ``flavour``, ``status``, ``reason``, ``t_end`` and the metric
columns (:data:`~hpdob_fmu.sweep.metrics.METRIC_COLUMNS`), in the order of the first row written.
Each row is written and flushed when its cell finishes, so an interrupted sweep keeps every
finished cell and a resumed one skips them (:func:`done_ids`).  Floats are written with ``repr``
(the shortest text that reads back to the same double), so a value read back is bit-identical to
the one computed.  :func:`write_parquet` writes the same table as Parquet (pyarrow) once the sweep
ends; :func:`read` reads either into a polars
``DataFrame`` with typed columns (bool, int, float or str per column).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Set, Union

import polars as pl
import pyarrow.parquet as pq

from ..atomic import replaced_when_complete
from ..core.errors import UsageError

CSV_NAME = "sweep.csv"
PARQUET_NAME = "sweep.parquet"


def format_value(value: Any) -> str:
    """The CSV text of one value: ``repr`` of a float (round trip), ``True``/``False``, the text."""
    if isinstance(value, float):
        return repr(value)
    if value is None:
        return ""
    return str(value)


class TableWriter:
    """Appends rows to ``path`` (creating it with a header on the first row)."""

    def __init__(self, path: Union[str, Path]) -> None:
        self.path = Path(path)
        self.columns: Optional[List[str]] = header(self.path) if self.path.is_file() else None
        self._file = None

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row and flush it to the file."""
        if self.columns is None:
            self.columns = list(row)
        if list(row) != self.columns:
            extra = sorted(set(row) ^ set(self.columns))
            raise UsageError(f"{self.path}: a row with other columns than the table's ({extra or 'another order'}): "
                             "write this sweep into another --dest")
        new = self._file is None and not (self.path.is_file() and self.path.stat().st_size)
        if self._file is None:
            self._file = open(self.path, "a", newline="", encoding="utf-8")
        writer = csv.writer(self._file)
        if new:
            writer.writerow(self.columns)
        writer.writerow([format_value(row[c]) for c in self.columns])
        self._file.flush()

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "TableWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def header(path: Path) -> Optional[List[str]]:
    """The column names of the CSV table ``path`` (None if it is empty)."""
    with open(path, newline="", encoding="utf-8") as f:
        return next(csv.reader(f), None)


def done_ids(path: Union[str, Path]) -> Set[str]:
    """The ``cell_id`` of every row of the CSV table ``path`` (empty if there is no table)."""
    path = Path(path)
    if not path.is_file():
        return set()
    with open(path, newline="", encoding="utf-8") as f:
        return {row["cell_id"] for row in csv.DictReader(f) if row.get("cell_id")}


def _typed(texts: Sequence[str]) -> List[Any]:
    """A CSV column as bools, ints, floats or strings: the narrowest type every value reads as."""
    if texts and all(t in ("True", "False") for t in texts):
        return [t == "True" for t in texts]
    for convert in (int, float):
        try:
            return [convert(t) for t in texts]
        except ValueError:
            continue
    return list(texts)


def read_columns(path: Union[str, Path]) -> Dict[str, List[Any]]:
    """The CSV table ``path`` as ``{column: typed values}``, in file order."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    names, body = rows[0], rows[1:]
    return {name: _typed([r[i] for r in body]) for i, name in enumerate(names)}


def read(path: Union[str, Path]):
    """The table at ``path`` (``.csv`` or ``.parquet``, or a sweep's folder) as a polars ``DataFrame``."""
    path = Path(path)
    if path.is_dir():
        path = path / PARQUET_NAME if (path / PARQUET_NAME).is_file() else path / CSV_NAME
    if not path.is_file():
        raise UsageError(f"sweep table {str(path)!r} does not exist")
    if path.suffix == ".parquet":
        return pl.read_parquet(path)
    return pl.DataFrame(read_columns(path), strict=False)


def write_parquet(csv_path: Union[str, Path], parquet_path: Union[str, Path]) -> Path:
    """Write the CSV table as Parquet (same columns, typed as :func:`read` types them)."""
    frame = read(csv_path)
    with replaced_when_complete(parquet_path) as partial:
        pq.write_table(frame.to_arrow(), partial)
    return Path(parquet_path)
