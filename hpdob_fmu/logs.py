"""Recorded servo logs: read and check them in bounded chunks, run an observer, write the estimates.

A log is a CSV file: one header line naming the columns (quoted or not; FMPy writes
``"time","q",...``), then one row per sample ``k`` with the time ``t_k``, the measured ``q(k)``,
``qd(k)`` and a torque column.  Columns are found by their exact header name (surrounding blanks
ignored); other columns are ignored and never parsed.

Two meanings of the torque column, both mapped to the observer input ``u(k-1)`` of docs/design.md
section 2 (the torque applied over ``[t_{k-1}, t_k]``):

* *commanded* (default): ``u[k]`` is commanded at ``t_k`` and held until ``t_{k+1}``, so the
  observer's input at sample ``k`` is ``u[k-1]``; the last ``u`` of a chunk is carried into the
  next one, and ``u`` of the last row is not used.
* *applied* (``u_is_applied``): ``u[k]`` already is ``u(k-1)``, like ``plant.u_applied`` in a
  co-simulation result (every row of such a result holds the outputs after the step that ended
  at its time); used without a shift, ``u`` of the first row is not used.

A log is refused with :class:`LogFormatError` naming the first bad row (1-based data row and file
line) or column: missing column, empty file or fewer than two rows, an empty or unparsable row, a
non-finite value, or a time column that is not ``t_0 + k Ts`` within ``time_tolerance * Ts``.
"""

from __future__ import annotations

import csv
import itertools
import os
import warnings
from contextlib import closing
from pathlib import Path
from typing import Iterator, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from .atomic import replaced_when_complete
from .core.errors import HpdobError, ParameterError, require_positive
from .core.parameters import DEFAULTS
from .core.observers import make_observer_params
from .offline import estimate

# Rows per chunk: the working set is about 600 bytes a row of a chunk, whatever the log's length.
# Measured (10^6 rows, HPDOb2, peak RSS incl. 107 MB for Python + numpy + scipy): 2^14 rows 117 MB,
# 2^16 151 MB, 2^18 263 MB, 2^20 631 MB, all at the same speed within the noise (5.7-6.7 s).
DEFAULT_CHUNK_ROWS = 1 << 16
# |t_k - (t_0 + k Ts)| <= TIME_TOLERANCE * Ts (plus the round-off of t_k itself).
TIME_TOLERANCE = 1e-6
_EPS = np.finfo(float).eps

PathLike = Union[str, os.PathLike]


class LogFormatError(HpdobError, ValueError):
    """A recorded log cannot be used: missing column, bad row, non-uniform time, ..."""


class LogColumns(NamedTuple):
    """Header names of the columns an observer needs."""

    time: str = "time"
    q: str = "q"
    qd: str = "qd"
    u: str = "u"


class LogChunk(NamedTuple):
    """Consecutive checked rows of a log; ``first`` is the sample index ``k`` of the first one."""

    first: int
    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    Ts: float  # the log's sample time, the same in every chunk
    n_chars: int  # text consumed for these rows (for progress)


class LogEstimate(NamedTuple):
    """What :func:`estimate_log` did."""

    output: Path
    rows: int
    Ts: float
    columns: Tuple[str, ...]


def parse_column_mapping(items: Sequence[str]) -> LogColumns:
    """``["q=plant.q", "u=plant.u_applied"]`` -> ``LogColumns(q="plant.q", u="plant.u_applied")``."""
    names = LogColumns()._asdict()
    for item in items:
        key, sep, name = item.partition("=")
        if not sep or key not in names or not name:
            raise ParameterError(
                f"column mapping {item!r} must be KEY=NAME with KEY one of {', '.join(LogColumns._fields)}"
            )
        names[key] = name
    return LogColumns(**names)


def infer_sample_time(time: np.ndarray) -> float:
    """The mean spacing of ``time``, as the shortest decimal within its own round-off.

    For a log written at ``Ts = 1e-4`` this is exactly ``1e-4``, the value the FMUs are given,
    rather than a neighbour a few ulps away.
    """
    n = time.size
    estimate_ = (time[-1] - time[0]) / (n - 1)
    uncertainty = 4 * _EPS * (max(abs(time[0]), abs(time[-1])) / (n - 1) + estimate_)
    for digits in range(1, 18):
        rounded = float(f"{estimate_:.{digits}g}")
        if abs(rounded - estimate_) <= uncertainty:
            return rounded
    return float(estimate_)


def _where(first: int, i: int) -> str:
    """Data row (1-based) and file line of the row ``i`` of a chunk whose first sample is ``first``."""
    row = first + i + 1
    return f"row {row} (line {row + 1})"


def _read_header(path: Path, line: str, columns: LogColumns) -> Tuple[int, ...]:
    """Indices of ``columns`` in the header ``line``."""
    try:
        names = [name.strip() for name in next(csv.reader([line], skipinitialspace=True), [])]
    except csv.Error as error:
        raise LogFormatError(f"{path}: cannot read the header (line 1): {error}") from None
    indices = []
    for key, wanted in zip(columns._fields, columns):
        found = [i for i, name in enumerate(names) if name == wanted]
        if not found:
            raise LogFormatError(
                f"{path}: column {wanted!r} ({key}) is missing; columns found (line 1): {', '.join(names) or 'none'}"
            )
        if len(found) > 1:
            raise LogFormatError(f"{path}: column {wanted!r} appears {len(found)} times in the header (line 1)")
        indices.append(found[0])
    return tuple(indices)


def _locate_bad_line(lines, usecols, columns: LogColumns, first: int, path: Path) -> Tuple[int, str]:
    """Index and description of the first line of ``lines`` that numpy cannot read."""
    for i, line in enumerate(lines):
        if not line.strip():
            return i, f"{path}: {_where(first, i)} is empty"
        try:
            fields = next(csv.reader([line], skipinitialspace=True))
        except csv.Error as error:
            return i, f"{path}: {_where(first, i)}: {error}"
        for name, j in zip(columns, usecols):
            if j >= len(fields):
                return i, (f"{path}: {_where(first, i)} has {len(fields)} fields: "
                           f"column {name!r} (field {j + 1}) is missing")
            try:
                float(fields[j])
            except ValueError:
                return i, f"{path}: {_where(first, i)}, column {name!r}: cannot read {fields[j]!r} as a number"
    return len(lines), ""


def _parse(lines, usecols, columns: LogColumns, first: int, path: Path) -> Tuple[np.ndarray, Optional[str]]:
    """``(values, None)`` for readable ``lines``, else the readable rows before the first bad line and its error."""
    try:
        # C parser; measured 1.05e6 rows/s for 4 columns, against 0.16e6 rows/s for the csv module
        # with float() (np.loadtxt reading the open file with max_rows: 1.15e6 rows/s, but then the
        # bad line's text is gone).
        with warnings.catch_warnings():  # "input contained no data" for a chunk of blank lines
            warnings.simplefilter("ignore", UserWarning)
            values = np.loadtxt(lines, delimiter=",", usecols=usecols, comments=None, quotechar='"',
                                ndmin=2, dtype=float)
        if values.shape[0] == len(lines):  # loadtxt skips blank lines, which would shift the rows
            return values, None
    except ValueError as error:
        fallback = f"{path}: rows {first + 1}-{first + len(lines)}: {error}"
    else:
        fallback = f"{path}: rows {first + 1}-{first + len(lines)}: a blank line"
    i, message = _locate_bad_line(lines, usecols, columns, first, path)
    if not message or not i:  # not located (numpy stricter than float()), or the first line
        return np.empty((0, len(usecols))), message or fallback
    good, earlier = _parse(lines[:i], usecols, columns, first, path)
    return good, earlier or message


class _TimeGrid(NamedTuple):
    t0: float
    Ts: float


def _grid_for(values: np.ndarray, Ts: Optional[float], tolerance: float, path: Path) -> Optional[_TimeGrid]:
    """Check the first chunk's spacing row to row and fix ``t_0``, ``Ts`` (None if under two rows)."""
    time = values[:, 0]
    if time.size < 2:
        return None
    step = float(time[1] - time[0])
    if not step > 0:
        raise LogFormatError(
            f"{path}: {_where(0, 1)}: time = {float(time[1])!r} does not increase from {float(time[0])!r}"
        )
    spacing = np.diff(time)
    slack = tolerance * step + 8 * _EPS * np.max(np.abs(time))
    bad = np.flatnonzero(~(np.abs(spacing - step) <= slack))
    if bad.size:
        i = int(bad[0]) + 1
        raise LogFormatError(
            f"{path}: {_where(0, i)}: time = {float(time[i])!r} is {float(spacing[i - 1])!r} s after the "
            f"previous row; the time column must be uniform, with the sample time {step!r} s of rows 1-2"
        )
    if Ts is None:
        return _TimeGrid(float(time[0]), infer_sample_time(time))
    if not abs(step - Ts) <= tolerance * Ts + 4 * _EPS * max(abs(time[0]), abs(time[1])):
        raise LogFormatError(
            f"{path}: Ts = {Ts!r} s was given but the log's sample time is {step!r} s (rows 1-2)"
        )
    return _TimeGrid(float(time[0]), Ts)


def _check(values: np.ndarray, first: int, grid: Optional[_TimeGrid], Ts: Optional[float], tolerance: float,
           columns: LogColumns, path: Path) -> Optional[_TimeGrid]:
    """Raise for the first non-finite value or off-grid time; return the (possibly new) time grid."""
    finite = np.isfinite(values)
    bad_rows = np.flatnonzero(~finite.all(axis=1))
    n_good = int(bad_rows[0]) if bad_rows.size else values.shape[0]
    good = values[:n_good]
    if grid is None and first == 0:
        grid = _grid_for(good, Ts, tolerance, path)
    if grid is not None and n_good:
        time = good[:, 0]
        expected = grid.t0 + np.arange(first, first + n_good) * grid.Ts  # never accumulated
        slack = tolerance * grid.Ts + 4 * _EPS * np.maximum(np.abs(time), np.abs(expected))
        off = np.flatnonzero(~(np.abs(time - expected) <= slack))
        if off.size:
            i = int(off[0])
            raise LogFormatError(
                f"{path}: {_where(first, i)}: time = {float(time[i])!r} but a uniform time column has "
                f"t_0 + k Ts = {float(expected[i])!r} there (t_0 = {grid.t0!r}, Ts = {grid.Ts!r} s, "
                f"tolerance {tolerance:g} Ts)"
            )
    if bad_rows.size:
        j = int(np.flatnonzero(~finite[n_good])[0])
        raise LogFormatError(
            f"{path}: {_where(first, n_good)}, column {columns[j]!r}: {float(values[n_good, j])!r} is not finite"
        )
    return grid


def _text(path: Path, read, where: str):
    """``read()``, with a decoding error reported as a :class:`LogFormatError`."""
    try:
        return read()
    except UnicodeDecodeError as error:
        raise LogFormatError(f"{path}: not UTF-8 text (found reading {where}): {error}") from None


def read_log(
    path: PathLike,
    columns: LogColumns = LogColumns(),
    Ts: Optional[float] = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    time_tolerance: float = TIME_TOLERANCE,
) -> Iterator[LogChunk]:
    """Yield the checked rows of the log at ``path``, at most ``chunk_rows`` at a time.

    Parameters
    ----------
    path : path-like
        CSV file (see the module docstring).
    columns : LogColumns
        Header names of time, q, qd and u.
    Ts : float, optional
        Expected sample time; default: inferred from the first chunk (:func:`infer_sample_time`).
    chunk_rows : int
        Rows per chunk (``>= 2``); bounds the memory.
    time_tolerance : float
        Allowed deviation of each time from ``t_0 + k Ts``, relative to ``Ts``.

    Raises
    ------
    LogFormatError
        On the first bad row or column (raised when iteration reaches it).
    ParameterError
        For bad ``Ts``, ``chunk_rows`` or ``time_tolerance``.
    """
    path = Path(path)
    if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, int) or chunk_rows < 2:
        raise ParameterError(f"chunk_rows = {chunk_rows!r} must be an integer >= 2")
    time_tolerance = require_positive("time_tolerance", time_tolerance)
    Ts = None if Ts is None else require_positive("Ts", Ts)
    with open(path, newline="", encoding="utf-8-sig") as f:
        header = _text(path, f.readline, "the header")
        if not header.strip():
            raise LogFormatError(f"{path}: the file is empty; expected a header line naming {', '.join(columns)}")
        usecols = _read_header(path, header, columns)
        grid: Optional[_TimeGrid] = None
        first = 0
        n_chars = len(header)
        while True:
            lines = _text(path, lambda: list(itertools.islice(f, chunk_rows)), f"the rows after row {first}")
            if not lines:
                break
            values, error = _parse(lines, usecols, columns, first, path)
            grid = _check(values, first, grid, Ts, time_tolerance, columns, path)
            if error:
                raise LogFormatError(error)
            if grid is None:  # first chunk of a single row
                break
            n_chars += sum(map(len, lines))
            yield LogChunk(first, *values.T.copy(), Ts=grid.Ts, n_chars=n_chars)
            first += len(lines)
            n_chars = 0
        if first == 0:
            rows = "no data rows" if grid is None and not lines else "a single data row"
            raise LogFormatError(f"{path}: the log has {rows}; at least 2 are needed (their spacing is Ts)")


def _format_rows(columns: Sequence[np.ndarray]) -> str:
    """CSV text of the rows of ``columns``, each value as Python's shortest round-trip repr.

    Measured for 10^6 rows of 4 columns: 0.25-0.35e6 rows/s, the same as ``np.savetxt`` with
    ``fmt='%.17g'`` (0.26-0.30e6 rows/s) but 10 % smaller files and the log's times unchanged
    (``0.0001``, not ``0.00010000000000000000479``); ``astype('S25')`` byte tricks: 0.18e6 rows/s.
    """
    fmt = ",".join(["%r"] * len(columns)) + "\n"
    return "".join([fmt % row for row in zip(*[c.tolist() for c in columns])])


def estimate_log(
    log: PathLike,
    output: PathLike,
    order: int,
    Jn: float = DEFAULTS["Jn"],
    bn: float = DEFAULTS["bn"],
    g_o: float = DEFAULTS["g_o"],
    g_p: float = DEFAULTS["g_p"],
    Ts: Optional[float] = None,
    tau_hat_start: float = DEFAULTS["tau_hat_start"],
    columns: LogColumns = LogColumns(),
    u_is_applied: bool = False,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    time_tolerance: float = TIME_TOLERANCE,
    progress: bool = False,
) -> LogEstimate:
    """Run a DOb (``order = 0``) or HPDOb over the log and write ``time, tau_hat[, tau_hat_p, delta_hat]``.

    The observer is :func:`hpdob_fmu.offline.estimate` (eq. 7-8, 12, 17-19 in docs/design.md section 2
    timing), continued chunk by chunk from its state; ``g_p`` is ignored by the DOb.  The CSV
    (FMPy's layout: quoted header, ``time`` first) is written to ``output + '.partial'`` and
    renamed to ``output`` when complete; on any failure the partial file is deleted.

    Raises
    ------
    LogFormatError
        The log is unusable (see :func:`read_log`).
    ParameterError
        Bad observer parameters (message of :func:`~hpdob_fmu.core.observers.make_observer_params`).
    """
    log, output = Path(log), Path(output)
    if output.exists() and log.exists() and os.path.samefile(log, output):
        raise ParameterError(f"output file {output} is the log itself")
    names = ("time", "tau_hat") + (("tau_hat_p", "delta_hat") if order else ())
    params = None if Ts is None else make_observer_params(Jn, bn, Ts, g_o, g_p, order)  # fail early
    state, u_carry, rows, bar = None, 0.0, 0, None
    try:
        chunks = read_log(log, columns, Ts, chunk_rows, time_tolerance)
        with replaced_when_complete(output) as partial, open(partial, "w", newline="") as out, closing(chunks):
            out.write(",".join(f'"{name}"' for name in names) + "\n")
            for chunk in chunks:
                if params is None:
                    params = make_observer_params(Jn, bn, chunk.Ts, g_o, g_p, order)
                if bar is None and progress:
                    from tqdm import tqdm

                    bar = tqdm(total=log.stat().st_size, unit="B", unit_scale=True, unit_divisor=1024,
                               desc=f"estimate {log.name}")
                if u_is_applied:
                    u_prev = chunk.u  # already u(k-1)
                else:  # u commanded at t_k and held: the input at sample k is u(k-1)
                    u_prev = np.concatenate(([u_carry], chunk.u[:-1]))
                    u_carry = float(chunk.u[-1])
                est, state = estimate(params, chunk.q, chunk.qd, u_prev, state, tau_hat_start)
                out.write(_format_rows((chunk.time,) + tuple(est[: len(names) - 1])))
                rows += chunk.time.size
                if bar is not None:
                    bar.update(chunk.n_chars)
    finally:
        if bar is not None:
            bar.close()
    return LogEstimate(output, rows, params.Ts, names)
