"""The file formats of co-simulation results, chosen by the file's extension.

``.csv`` (CSV)
    FMPy's (:func:`fmpy.util.write_csv`): the header ``"time","a.b",...`` quoted, then one line
    per row, each value in Python's shortest round-trip form (``repr``), so
    :func:`fmpy.util.read_csv` reads back the same bits, and the bytes are those FMPy writes.
``.parquet`` (Parquet)
    One float64 column per signal, ``time`` first, a row group per chunk, snappy-compressed,
    no dictionary encoding; each field carries its unit as field metadata ``unit``, and the
    file's metadata ``hpdob_fmu`` holds ``{"columns": [...], "units": [...]}`` (JSON).
``.mat`` (MATLAB)
    :func:`scipy.io.savemat` (MAT 5): ``data`` (rows x columns, ``time`` first), ``names`` and
    ``units`` (cell arrays of char, one per column), so that in MATLAB
    ``r = load('run.mat'); q = r.data(:, strcmp(r.names, 'plant.q'));``

:data:`EXTENSIONS` is the one list of the formats (other modules check a path against it with
:func:`format_of`, before a run).  Each format is an *encoder*: ``Encoder(file, columns, units)``,
``prepare()`` (loads its library: on the writer thread while the run starts), ``write(times,
values)`` for every chunk of rows, ``close()``.  The CSV and Parquet encoders
write each chunk as it comes (constant memory); MAT 5 stores each variable whole, so the MAT
encoder keeps the rows and writes them at ``close``.

The CSV encoder formats a chunk with polars, whose float text is the shortest round-trip digits
as ``repr`` has them, laid out the same way for ``1e-4 <= |x| < 1e16`` (and zero); for the values
outside that range (and ``nan``), where polars writes ``0.000015``, ``1e-7`` or ``NaN`` instead of
``1.5e-05``, ``1e-07``, ``nan``, three regular expressions move polars' digits into ``repr``'s
layout, still in polars (the tests compare with FMPy's writer on adversarial values and on random
bit patterns).
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import BinaryIO, Dict, List, Optional, Sequence, Union

import numpy as np

from ..core.errors import UsageError

EXTENSIONS: Dict[str, str] = {".csv": "CSV", ".parquet": "Parquet", ".mat": "MATLAB"}
"""Extension -> format name: every format a co-simulation result can be written in."""

STREAMED = (".csv", ".parquet")
"""The formats written chunk by chunk (the MAT file is written at the end of the run)."""

POSITIONAL = (1e-4, 1e16)
"""``repr`` writes ``|x|`` in this half-open range (and zero) without an exponent, as polars does."""


def format_of(path: Union[str, Path], option: str = "--output-file") -> str:
    """The extension of ``path`` (lower case) if it is a known result format, else a :class:`UsageError`
    naming ``option``, the path and the known extensions.  A device or a pipe without an extension
    (``/dev/stdout``) takes CSV."""
    path = Path(path)
    suffix = path.suffix.lower()
    if not suffix and path.exists() and not path.is_file() and not path.is_dir():
        return ".csv"
    if suffix not in EXTENSIONS:
        known = ", ".join(f"{e} ({n})" for e, n in EXTENSIONS.items())
        raise UsageError(f"{option} {path}: unknown result format {suffix or '(no extension)'!r}; "
                         f"the extension must be one of {known}")
    return suffix


# -- CSV ------------------------------------------------------------------------------------------


def csv_header(columns: Sequence[str]) -> bytes:
    """FMPy's header line: every name in double quotes, comma-separated."""
    return (",".join(f'"{name}"' for name in columns) + "\n").encode()


def csv_rows(table: np.ndarray) -> bytes:
    """The CSV lines of a float64 ``(rows, columns)`` array, each value as ``repr`` writes it."""
    import polars as pl

    table = np.asarray(table, dtype=np.float64)
    if table.ndim != 2:
        raise ValueError(f"csv_rows: a (rows, columns) array is needed, got shape {table.shape}")
    series = []
    for j in range(table.shape[1]):
        column = table[:, j]
        magnitude = np.abs(column)
        with np.errstate(invalid="ignore"):
            other = ~((magnitude >= POSITIONAL[0]) & (magnitude < POSITIONAL[1])) & (column != 0)
        s = pl.Series(f"c{j}", column)
        if other.any():  # outside polars' agreement with repr (nan included): polars' text, laid out as repr's
            where = pl.Series(np.flatnonzero(other))
            s = s.cast(pl.String)
            s = s.scatter(where, _as_repr(s.gather(where)))
        series.append(s)
    buffer = io.BytesIO()
    pl.DataFrame(series).write_csv(buffer, include_header=False, quote_style="never")
    return buffer.getvalue()


def _as_repr(text):
    """polars' text of floats outside :data:`POSITIONAL` (and ``NaN``) in ``repr``'s layout: the same
    digits, with an exponent below 1e-4 (``0.000015`` -> ``1.5e-05``), two exponent digits at least
    (``1e-7`` -> ``1e-07``) and ``nan``."""
    return (text.str.replace(r"^(-?)0\.0000([1-9])$", "${1}${2}e-05")
            .str.replace(r"^(-?)0\.0000([1-9])(\d+)$", "${1}${2}.${3}e-05")
            .str.replace(r"e-(\d)$", "e-0${1}")
            .str.replace(r"^NaN$", "nan"))


class CsvEncoder:
    """FMPy's CSV, a chunk at a time."""

    def __init__(self, file: BinaryIO, columns: Sequence[str], units: Sequence[str]) -> None:
        self.file = file
        file.write(csv_header(columns))

    def prepare(self) -> None:
        import polars  # noqa: F401 - loaded here, on the writer thread, while the run starts (~0.3 s)

    def write(self, times: np.ndarray, values: np.ndarray) -> None:
        if len(times):
            self.file.write(csv_rows(np.column_stack((times, values))))

    def close(self) -> None:
        pass


# -- Parquet --------------------------------------------------------------------------------------


def parquet_metadata(columns: Sequence[str], units: Sequence[str]) -> Dict[bytes, bytes]:
    """The file-level metadata: ``hpdob_fmu`` -> ``{"columns": [...], "units": [...]}``."""
    return {b"hpdob_fmu": json.dumps({"columns": list(columns), "units": list(units)}).encode()}


class ParquetEncoder:
    """One float64 column per signal, units in the field and file metadata, a row group per chunk."""

    def __init__(self, file: BinaryIO, columns: Sequence[str], units: Sequence[str]) -> None:
        self.file, self.columns, self.units = file, list(columns), list(units)
        self.wrote = False

    def prepare(self) -> None:
        """Load pyarrow and open the Parquet writer (on the writer thread, while the run starts)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.pa = pa
        fields = [pa.field(name, pa.float64(), metadata={"unit": unit}) for name, unit in zip(self.columns, self.units)]
        self.schema = pa.schema(fields, metadata=parquet_metadata(self.columns, self.units))
        self.writer = pq.ParquetWriter(self.file, self.schema, use_dictionary=False)  # measured signals repeat
        # few values: dictionary encoding cost 7 times the rest of the write and saved nothing

    def write(self, times: np.ndarray, values: np.ndarray) -> None:
        if len(times) or not self.wrote:
            arrays = [self.pa.array(times)] + [self.pa.array(values[:, j]) for j in range(values.shape[1])]
            self.writer.write_table(self.pa.Table.from_arrays(arrays, schema=self.schema))
            self.wrote = True

    def close(self) -> None:
        if not self.wrote:
            self.write(np.zeros(0), np.zeros((0, len(self.columns) - 1)))
        self.writer.close()


# -- MATLAB ---------------------------------------------------------------------------------------


class MatEncoder:
    """MAT 5 through :func:`scipy.io.savemat`: ``data``, ``names``, ``units`` (module docstring)."""

    def __init__(self, file: BinaryIO, columns: Sequence[str], units: Sequence[str]) -> None:
        self.file, self.columns, self.units = file, list(columns), list(units)
        self.chunks: List[np.ndarray] = []

    def prepare(self) -> None:
        pass

    def write(self, times: np.ndarray, values: np.ndarray) -> None:
        self.chunks.append(np.column_stack((times, values)))

    def close(self) -> None:
        from scipy.io import savemat

        data = np.concatenate(self.chunks) if self.chunks else np.zeros((0, len(self.columns)))
        self.chunks = []
        cells = {"names": self.columns, "units": self.units}
        savemat(self.file, dict({"data": data}, **{k: _cell(v) for k, v in cells.items()}), do_compression=False,
                oned_as="column")


def _cell(texts: Sequence[str]) -> np.ndarray:
    """A MATLAB cell array (one row) of char arrays."""
    out = np.empty((1, len(texts)), dtype=object)
    for j, text in enumerate(texts):
        out[0, j] = text
    return out


ENCODERS = {".csv": CsvEncoder, ".parquet": ParquetEncoder, ".mat": MatEncoder}


def encoder(suffix: str, file: BinaryIO, columns: Sequence[str], units: Optional[Sequence[str]] = None):
    """The encoder of the format ``suffix`` (from :func:`format_of`) writing to ``file``."""
    units = list(units) if units is not None else [""] * len(columns)
    return ENCODERS[suffix](file, columns, units)
