"""The result table of a sweep: one row per cell, appended to a CSV file as cells finish.

Columns: ``cell_id``, every ``"component.parameter"``, the axis columns of linked axes,
``schedule``, ``stop_time``, then ``flavour``, ``status``, ``reason``, ``t_end``, the metric
columns (:data:`~hpdob_fmu.sweep.metrics.METRIC_COLUMNS`) and ``spec_hash``, ``fmus_hash`` (the
sweep the row belongs to, :func:`~hpdob_fmu.sweep.spec.spec_hash`, and its FMUs), in the order of
the first row written.  A row cut by a stop while it was written (no line end) is dropped when the
table is read, and cut off the file before a resumed sweep appends (:func:`drop_torn_row`).
Each row is written and flushed when its cell finishes, so an interrupted sweep keeps every
finished cell and a resumed one skips them (:func:`done_ids`).  Floats are written with ``repr``
(the shortest text that reads back to the same double), so a value read back is bit-identical to
the one computed.  :func:`write_parquet` writes the same table as Parquet (pyarrow) once the sweep
ends; :func:`read` reads either into a polars
``DataFrame`` with typed columns (bool, int, float or str per column).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Set, Union

import polars as pl
import pyarrow.parquet as pq

from ..atomic import replaced_when_complete
from ..core.errors import UsageError

CSV_NAME = "sweep.csv"
PARQUET_NAME = "sweep.parquet"
IDENTITY_COLUMNS = ("spec_hash", "fmus_hash")
"""The last two columns, written by the sweep (not by the cells): which sweep file and FMUs the row is of."""
OWNER_NAME = "sweep.spec.json"
"""Beside the table: which sweep file wrote it and its hash, to name it when another one is refused."""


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


class TableError(UsageError):
    """A sweep table that is damaged (a row of the wrong width) or belongs to another sweep."""


def has_torn_row(path: Union[str, Path]) -> bool:
    """Whether the table's last row was cut (a sweep stopped while writing it): no line end after it."""
    path = Path(path)
    if not path.is_file() or not path.stat().st_size:
        return False
    with open(path, "rb") as f:
        f.seek(-1, 2)
        return f.read(1) not in (b"\n", b"\r")


def drop_torn_row(path: Union[str, Path]) -> bool:
    """Cut a torn last row (:func:`has_torn_row`) off the file, so that rows appended later start on
    a line of their own; whether there was one.  The cell of that row is run again."""
    path = Path(path)
    if not has_torn_row(path):
        return False
    with open(path, "rb+") as f:
        data = f.read()
        f.truncate(data.rfind(b"\n") + 1)
    return True


def rows(path: Union[str, Path]) -> List[List[str]]:
    """The table's lines as fields, header first, without a torn last row; :class:`TableError` for a
    row of another width than the header (a damaged table), naming its line."""
    path = Path(path)
    with open(path, newline="", encoding="utf-8") as f:
        lines = list(csv.reader(f))
    if lines and has_torn_row(path):
        lines = lines[:-1]
    for number, line in enumerate(lines[1:], 2):
        if len(line) != len(lines[0]):
            raise TableError(f"{path}: line {number} has {len(line)} fields, the header {len(lines[0])}: "
                             "the table is damaged (move it away to start again)")
    return lines


def column(path: Union[str, Path], name: str) -> List[str]:
    """The texts of the column ``name`` of the CSV table ``path`` (empty if there is no table or column)."""
    path = Path(path)
    if not path.is_file():
        return []
    lines = rows(path)
    if not lines or name not in lines[0]:
        return []
    j = lines[0].index(name)
    return [line[j] for line in lines[1:]]


def done_ids(path: Union[str, Path]) -> Set[str]:
    """The ``cell_id`` of every complete row of the CSV table ``path`` (empty if there is no table)."""
    return {cell for cell in column(path, "cell_id") if cell}


def owner_text(dest: Path) -> str:
    """``' (written from FILE)'`` if the folder names the sweep file of its table, else ``''``."""
    try:
        return f" (written from {json.loads((dest / OWNER_NAME).read_text())['spec']})"
    except (OSError, ValueError, KeyError, TypeError):
        return ""


def check_belongs(csv_path: Path, source: Any, expected: str, key: str = "spec_hash",
                  advice: str = "they do not belong together") -> None:
    """Refuse a table any of whose rows belongs to another sweep (another ``spec_hash``, or its FMUs
    another ``fmus_hash``), naming both; a table without the column is refused as well."""
    if not csv_path.is_file() or not column(csv_path, "cell_id"):
        return
    found = set(column(csv_path, key))
    if found == {expected}:
        return
    theirs = ", ".join(sorted(found)) if found else f"none: no {key} column, an older table"
    raise TableError(
        f"{csv_path} belongs to another sweep{owner_text(csv_path.parent)}: its {key} is {theirs}, that of "
        f"{source} is {expected}: {advice}")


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
    lines = rows(path)
    if not lines:
        return {}
    names, body = lines[0], lines[1:]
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
