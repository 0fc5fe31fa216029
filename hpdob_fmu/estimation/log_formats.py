"""Log files on disk: CSV, MATLAB ``.mat`` and Parquet sources of numeric columns, and table writers.

A *source* picks the columns an observer needs out of a log file and yields them as float arrays of
consecutive rows (``values[:, j]`` is the ``j``-th requested column), in blocks of bounded size; it
knows how to name a row (``row 12 (line 13)`` for text, ``row 12`` for binary files) and a column
(its header name, or the ``VARIABLE:INDEX`` the user gave).  Checking the rows (uniform time,
finite values) is :mod:`hpdob_fmu.estimation.logs`' job, not this module's.

Columns are given as text:

* ``NAME``: a CSV header name (surrounding blanks ignored), a Parquet column, or a ``.mat``
  variable holding a vector;
* ``INDEX`` (digits): the 0-based field of a CSV row or column of a Parquet file, when no column has
  that exact name;
* ``VARIABLE:INDEX``: the 0-based column of a matrix variable of a ``.mat`` file (``data:2`` is
  MATLAB's ``data(:, 3)``).

The format is chosen by the file's extension: ``.mat``, ``.parquet``/``.pq``, anything else CSV.
CSV is read by :mod:`pyarrow.csv` (multi-threaded C++, block by block); a row it cannot read is then
located and described by a slow exact reader (:mod:`csv` and :func:`float`) from the start of the
block, which also reads the rest of the file where pyarrow is stricter than :func:`float`
(``1_000``).  ``.mat`` files of MATLAB v4 to v7 are read whole by :func:`scipy.io.loadmat` (they
are limited to 2 GB per variable); v7.3 files (HDF5) are refused with the way to convert them.
Parquet is read by :mod:`pyarrow.parquet` one row group at a time (the memory is bounded by the
size of the file's row groups).
"""

from __future__ import annotations

import csv
import itertools
import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from queue import Full, Queue
from typing import Iterator, List, Optional, Sequence, Tuple

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from ..core.errors import HpdobError
from ..core.formatting import printable

# Bytes of CSV text pyarrow parses at a time (one block per thread); rows of a Parquet batch.
CSV_BLOCK_BYTES = 1 << 20
PARQUET_BATCH_ROWS = 1 << 16
# Rows the exact fallback reader gathers before handing them on.
FALLBACK_ROWS = 1 << 14
PARQUET_SUFFIXES = (".parquet", ".pq")
MAT_SUFFIX = ".mat"


class LogFormatError(HpdobError, ValueError):
    """A recorded log cannot be used: missing column, bad row, non-uniform time, ..."""


def _index(text: str) -> Optional[int]:
    return int(text) if text.isdigit() else None


class _Source:
    """Common part of the sources: the file, the labels of the requested columns, row names."""

    has_lines = False

    def __init__(self, path: Path, keys: Sequence[str], specs: Sequence[str]):
        self.path, self.keys, self.specs = path, tuple(keys), tuple(specs)
        self.labels: Tuple[str, ...] = tuple(specs)
        if path.stat().st_size == 0:
            raise LogFormatError(f"{path}: the file is empty; expected the columns {', '.join(specs)}")

    def where(self, row: int) -> str:
        """Name of the 0-based data ``row``: 1-based data row (and file line for text)."""
        return f"row {row + 1} (line {row + 2})" if self.has_lines else f"row {row + 1}"

    position = 0  # bytes of the file consumed so far (for progress)

    def blocks(self) -> Iterator[np.ndarray]:  # pragma: no cover - every source defines it
        raise NotImplementedError

    def _missing(self, key: str, spec: str, found: Sequence[str], what: str = "column") -> LogFormatError:
        return LogFormatError(
            f"{self.path}: {what} {spec!r} ({key}) is missing; {what}s found: {', '.join(found) or 'none'}"
        )


class CsvSource(_Source):
    """CSV with one header line (quoted or not, FMPy's layout too), read by pyarrow."""

    has_lines = True

    def __init__(self, path: Path, keys: Sequence[str], specs: Sequence[str]):
        super().__init__(path, keys, specs)
        with open(path, "rb") as f:
            raw = f.readline()
        self.header_bytes = len(raw)
        try:
            line = raw.decode("utf-8-sig")
        except UnicodeDecodeError as error:
            raise LogFormatError(f"{path}: not UTF-8 text (found reading the header): {error}") from None
        if not line.strip():
            raise LogFormatError(f"{path}: the file is empty; expected a header line naming {', '.join(specs)}")
        try:
            names = [name.strip() for name in next(csv.reader([line], skipinitialspace=True), [])]
        except csv.Error as error:
            raise LogFormatError(f"{path}: cannot read the header (line 1): {error}") from None
        self.n_fields = len(names)
        self.usecols = tuple(self._resolve(key, spec, names) for key, spec in zip(keys, specs))
        self.labels = tuple(names[j] for j in self.usecols)

    def _resolve(self, key: str, spec: str, names: List[str]) -> int:
        found = [i for i, name in enumerate(names) if name == spec]
        if len(found) > 1:
            raise LogFormatError(f"{self.path}: column {spec!r} appears {len(found)} times in the header (line 1)")
        if found:
            return found[0]
        index = _index(spec)
        if index is not None and index < len(names):
            return index
        if index is not None:
            raise LogFormatError(
                f"{self.path}: column index {index} ({key}) is out of range: the header (line 1) has "
                f"{len(names)} columns, indices 0-{len(names) - 1}"
            )
        raise LogFormatError(
            f"{self.path}: column {spec!r} ({key}) is missing; columns found (line 1): {printable(', '.join(names), 200) or 'none'}"
        )

    def blocks(self) -> Iterator[np.ndarray]:
        """Blocks of rows by pyarrow; from the first block pyarrow refuses, the exact reader."""
        unique = sorted(set(self.usecols))
        field = {j: f"f{j}" for j in unique}
        pick = [unique.index(j) for j in self.usecols]
        rows = 0
        with pa.OSFile(str(self.path)) as file:
            file.seek(self.header_bytes)
            try:
                reader = pa_csv.open_csv(
                    file,
                    read_options=pa_csv.ReadOptions(column_names=[f"f{j}" for j in range(self.n_fields)],
                                                    block_size=CSV_BLOCK_BYTES),
                    parse_options=pa_csv.ParseOptions(ignore_empty_lines=False),
                    convert_options=pa_csv.ConvertOptions(
                        include_columns=[field[j] for j in unique],
                        column_types={field[j]: pa.float64() for j in unique},
                        null_values=[], strings_can_be_null=False,
                    ),
                )
                for batch in reader:
                    self.position = file.tell()
                    if batch.num_rows:
                        columns = [batch.column(i).to_numpy() for i in range(len(unique))]
                        yield np.column_stack([columns[i] for i in pick])
                        rows += batch.num_rows
            except (pa.ArrowInvalid, pa.ArrowTypeError):
                pass
            else:
                return
        yield from self._exact_blocks(rows)

    def _exact_blocks(self, start: int) -> Iterator[np.ndarray]:
        """Rows from the 0-based data row ``start`` by :mod:`csv` and :func:`float`; raise at the first bad one."""
        rows: List[List[float]] = []
        with open(self.path, newline="", encoding="utf-8-sig") as f:
            try:
                for i, line in enumerate(itertools.islice(f, start + 1, None), start):
                    values, message = self._read_line(line, i)
                    if message:
                        if rows:
                            yield np.array(rows)
                        raise LogFormatError(message)
                    rows.append(values)
                    if len(rows) == FALLBACK_ROWS:
                        yield np.array(rows)
                        rows = []
            except UnicodeDecodeError as error:
                if rows:
                    yield np.array(rows)
                raise LogFormatError(f"{self.path}: not UTF-8 text (after {self.where(start + len(rows))}): "
                                     f"{error}") from None
        if rows:
            yield np.array(rows)

    def _read_line(self, line: str, i: int) -> Tuple[List[float], str]:
        """The requested values of the text ``line`` (data row ``i``), or the description of its fault."""
        place = f"{self.path}: {self.where(i)}"
        if not line.strip():
            return [], f"{place} is empty"
        try:
            fields = next(csv.reader([line], skipinitialspace=True))
        except csv.Error as error:
            return [], f"{place}: {error}"
        values = []
        for name, j in zip(self.labels, self.usecols):
            if j >= len(fields):
                return [], f"{place} has {len(fields)} fields: column {name!r} (field {j + 1}) is missing"
            try:
                values.append(float(fields[j]))
            except ValueError:
                return [], f"{place}, column {name!r}: cannot read {fields[j]!r} as a number"
        return values, ""


class MatSource(_Source):
    """MATLAB v4-v7 file read by :func:`scipy.io.loadmat`: vectors or columns of matrices."""

    def __init__(self, path: Path, keys: Sequence[str], specs: Sequence[str]):
        import scipy.io

        super().__init__(path, keys, specs)
        with open(path, "rb") as f:
            head = f.read(128)
        if head.startswith(b"MATLAB 7.3"):
            raise LogFormatError(
                f"{path}: a MATLAB v7.3 (HDF5) file, which is not read here; convert it in MATLAB with "
                f"load('{path.name}'); save('{path.stem}_v7.mat', '-v7') (v7 holds up to 2 GB per "
                f"variable), or write the columns to Parquet or CSV"
            )
        parsed = [spec.rpartition(":") if ":" in spec else (spec, "", "") for spec in specs]
        names = sorted({name for name, _, _ in parsed})
        try:
            found = [name for name, *_ in scipy.io.whosmat(path)]
            contents = scipy.io.loadmat(path, variable_names=names)
        except (ValueError, TypeError, OSError, NotImplementedError, scipy.io.matlab.MatReadError) as error:
            raise LogFormatError(f"{path}: cannot read it as a MATLAB file: {error}") from None
        self._columns = []
        for key, spec, (name, sep, index_text) in zip(keys, specs, parsed):
            if name not in contents:
                raise self._missing(key, name, found, "variable")
            self._columns.append(self._column(key, spec, np.asarray(contents[name]), sep and index_text))
        lengths = {column.size for column in self._columns}
        if len(lengths) > 1:
            sizes = ", ".join(f"{spec} {column.size}" for spec, column in zip(specs, self._columns))
            raise LogFormatError(f"{path}: the columns have different lengths: {sizes}")

    def _column(self, key: str, spec: str, array: np.ndarray, index_text: str) -> np.ndarray:
        if array.dtype.kind not in "biuf":
            raise LogFormatError(f"{self.path}: variable {spec!r} ({key}) is not a real numeric array "
                                 f"(MATLAB class of dtype {array.dtype})")
        if index_text:
            index = _index(index_text)
            if index is None:
                raise LogFormatError(f"{self.path}: column {spec!r} ({key}): the index {index_text!r} "
                                     f"must be a 0-based integer")
            if array.ndim != 2:
                raise LogFormatError(f"{self.path}: column {spec!r} ({key}): the variable has shape "
                                     f"{array.shape}, not a matrix")
            if not index < array.shape[1]:
                raise LogFormatError(f"{self.path}: column {spec!r} ({key}): the variable has shape "
                                     f"{array.shape}, so the index {index} is not a column (0-{array.shape[1] - 1})")
            return array[:, index].astype(float)
        if array.size != max(array.shape, default=0):
            raise LogFormatError(f"{self.path}: variable {spec!r} ({key}) has shape {array.shape}: give a "
                                 f"column as {spec}:INDEX (0-based)")
        return array.ravel().astype(float)

    def blocks(self) -> Iterator[np.ndarray]:
        n = self._columns[0].size
        for first in range(0, n, PARQUET_BATCH_ROWS):
            yield np.column_stack([column[first:first + PARQUET_BATCH_ROWS] for column in self._columns])


class ParquetSource(_Source):
    """Parquet file read by pyarrow, batch by batch; nulls become NaN (and are refused as not finite)."""

    def __init__(self, path: Path, keys: Sequence[str], specs: Sequence[str]):
        super().__init__(path, keys, specs)
        try:
            self._file = pq.ParquetFile(path)
        except (pa.ArrowException, OSError) as error:
            raise LogFormatError(f"{path}: cannot read it as a Parquet file: {error}") from None
        schema = self._file.schema_arrow
        names = list(schema.names)
        self._names = []
        for key, spec in zip(keys, specs):
            index = _index(spec)
            if spec in names:
                name = spec
            elif index is not None and index < len(names):
                name = names[index]
            else:
                raise self._missing(key, spec, names)
            kind = schema.field(name).type
            if not (pa.types.is_floating(kind) or pa.types.is_integer(kind)):
                raise LogFormatError(f"{path}: column {name!r} ({key}) has the type {kind}, not a number")
            self._names.append(name)
        self.labels = tuple(self._names)

    def blocks(self) -> Iterator[np.ndarray]:
        unique = sorted(set(self._names))
        total = max(self._file.metadata.num_rows, 1)
        size = self.path.stat().st_size
        rows = 0
        # one row group at a time: over a whole file, iter_batches keeps what it has read (measured:
        # 294 MB held at the end of a 293 MB file), so the memory would grow with the log
        for group in range(self._file.metadata.num_row_groups):
            for batch in self._file.iter_batches(batch_size=PARQUET_BATCH_ROWS, columns=unique, row_groups=[group]):
                columns = {name: batch.column(name).cast(pa.float64()).to_numpy(zero_copy_only=False)
                           for name in unique}
                rows += batch.num_rows
                self.position = size * rows // total
                if batch.num_rows:
                    yield np.column_stack([columns[name] for name in self._names])


def read_ahead(blocks: Iterator[np.ndarray], depth: int = 2) -> Iterator[np.ndarray]:
    """The items of ``blocks``, produced on a background thread at most ``depth`` ahead of the caller.

    The readers release the GIL while they parse, so the next block is read while the caller works
    on this one; the memory is bounded by ``depth`` blocks. An exception of ``blocks`` is raised
    here after the items before it; closing this generator early stops the thread.
    """
    queue: Queue = Queue(maxsize=depth)
    stop = threading.Event()
    done = object()

    def put(item) -> bool:
        while not stop.is_set():
            try:
                queue.put(item, timeout=0.1)
                return True
            except Full:
                continue
        return False

    def produce() -> None:
        try:
            for block in blocks:
                if not put((block, None)):
                    return
        except BaseException as error:  # handed to the consumer, which raises it
            put((None, error))
            return
        finally:
            close = getattr(blocks, "close", None)
            if stop.is_set() and close is not None:
                close()
        put((done, None))

    thread = threading.Thread(target=produce, name="hpdob-log-reader", daemon=True)
    thread.start()
    try:
        while True:
            item, error = queue.get()
            if error is not None:
                raise error
            if item is done:
                return
            yield item
    finally:
        stop.set()
        thread.join()


def open_source(path, keys: Sequence[str], specs: Sequence[str]) -> _Source:
    """The source for the log at ``path`` (format from its extension) with the columns ``specs``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == MAT_SUFFIX:
        return MatSource(path, keys, specs)
    if suffix in PARQUET_SUFFIXES:
        return ParquetSource(path, keys, specs)
    return CsvSource(path, keys, specs)


class TableWriter:
    """Columns of float rows to CSV (FMPy's quoted header, shortest round-trip numbers) or Parquet.

    CSV numbers are formatted by polars (Rust, the shortest text that reads back to the same
    double, as Python's ``repr`` but ``0.00001`` for ``1e-05``): measured 4.0e6 rows/s of 4 columns,
    against 0.8e6 for pyarrow's CSV writer and 0.3e6 for ``repr`` joined by hand.
    ``.parquet``/``.pq`` outputs are Parquet files written by pyarrow, one row group per chunk.

    Each chunk is formatted and written on one background thread while the caller reads and
    computes the next (polars and pyarrow release the GIL while they work): at most one chunk is
    pending, so the memory stays bounded by two chunks. The caller must not change the arrays it
    hands over. An error of the background write is raised by the next :meth:`write` or by
    :meth:`close`, which waits for the last chunk.
    """

    def __init__(self, path: Path, names: Sequence[str], parquet: bool):
        self.names, self.parquet = tuple(names), parquet
        if parquet:
            # dictionary encoding of measured floats saves nothing and costs 7x the time; neither
            # does compression save space on them (measured 32.0 bytes a row of 4 columns either way)
            schema = pa.schema([(name, pa.float64()) for name in names])
            self._writer = pq.ParquetWriter(str(path), schema, use_dictionary=False, compression="none")
        else:
            self._file = open(path, "wb")
            self._file.write((",".join(f'"{name}"' for name in names) + "\n").encode())
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="hpdob-table-writer")
        self._pending: Optional[Future] = None

    def _write_now(self, columns: Sequence[np.ndarray]) -> None:
        if self.parquet:
            self._writer.write_table(pa.Table.from_arrays([pa.array(c, type=pa.float64()) for c in columns],
                                                          names=list(self.names)))
        else:
            frame = pl.DataFrame({name: np.asarray(c, dtype=float) for name, c in zip(self.names, columns)})
            frame.write_csv(self._file, include_header=False)

    def _wait(self) -> None:
        pending, self._pending = self._pending, None
        if pending is not None:
            pending.result()

    def write(self, columns: Sequence[np.ndarray]) -> None:
        """Queue ``columns`` (one array per name, of equal length) behind the chunk being written."""
        self._wait()
        self._pending = self._thread.submit(self._write_now, tuple(columns))

    def close(self) -> None:
        """Finish the pending chunk and close the file (raising the error of a failed write)."""
        try:
            self._wait()
        finally:
            self._thread.shutdown(wait=True)
            if self.parquet:
                self._writer.close()
            else:
                self._file.close()


def is_parquet(path: os.PathLike) -> bool:
    """Whether ``path`` names a Parquet file (by its extension)."""
    return Path(path).suffix.lower() in PARQUET_SUFFIXES
