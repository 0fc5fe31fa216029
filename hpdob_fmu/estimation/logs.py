"""Recorded servo logs: read and check them in bounded chunks, run observers, write the estimates.

A log is a CSV, MATLAB ``.mat`` or Parquet file (:mod:`hpdob_fmu.estimation.log_formats`) with one row per
sample ``k``: the time ``t_k``, the measured ``q(k)``, ``qd(k)`` and a torque column, picked by name
or index (:class:`LogColumns`), each multiplied by a unit scale factor (:class:`LogScales`: encoder
counts to rad, current to torque through the torque constant).  Without a velocity column
(``qd_from_q``), ``qd(k) = (q(k) - q(k-1)) / Ts``, the backward difference (causal, half a sample
of delay; ``qd(0)`` repeats the first difference): white noise of standard deviation ``s`` on
``q`` becomes noise of ``sqrt(2) s / Ts`` on ``qd``, correlated from sample to sample and rising
with frequency up to Nyquist, where the observers' noise gain is largest.

Two meanings of the torque column, both mapped to the observer input ``u(k-1)`` of docs/design.md
section 2 (the torque applied over ``[t_{k-1}, t_k]``):

* *commanded* (default): ``u[k]`` is commanded at ``t_k`` and held until ``t_{k+1}``, so the
  observer's input at sample ``k`` is ``u[k-1]``; the last ``u`` of a chunk is carried into the
  next one, and ``u`` of the last row is not used.
* *applied* (``u_is_applied``): ``u[k]`` already is ``u(k-1)``, like ``plant.u_applied`` in a
  co-simulation result (every row of such a result holds the outputs after the step that ended
  at its time); used without a shift, ``u`` of the first row is not used.

A log is refused with :class:`LogFormatError` naming the file and the first bad row (1-based data
row, and file line for CSV) or column: missing column or variable, empty file or fewer than two
rows, an empty or unparsable row, a non-finite value, or a time column that is not ``t_0 + k Ts``
within ``time_tolerance * Ts``.  Values in messages are after the scale factors.
"""

from __future__ import annotations

import os
from contextlib import closing
from pathlib import Path
from typing import Callable, Iterator, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from ..atomic import replaced_when_complete
from ..core.errors import ParameterError, require_positive
from ..core.formatting import seconds
from ..core.observers import ObserverParams, make_observer_params
from ..core.parameters import DEFAULTS
from .defaults import DEFAULT_CHUNK_ROWS, TIME_TOLERANCE
from .log_formats import LogFormatError, TableWriter, is_parquet, open_source, read_ahead
from .offline import estimate

_EPS = np.finfo(float).eps
KEYS = ("time", "q", "qd", "u")

PathLike = Union[str, os.PathLike]

__all__ = ["LogFormatError", "LogColumns", "LogScales", "ObserverSpec", "read_log", "estimate_log"]


class LogColumns(NamedTuple):
    """Columns an observer needs: header names, indices or ``VARIABLE:INDEX`` (see :mod:`~hpdob_fmu.estimation.log_formats`)."""

    time: str = "time"
    q: str = "q"
    qd: str = "qd"
    u: str = "u"


class LogScales(NamedTuple):
    """Factors applied to the columns as read (SI units after them: s, rad, rad/s, N.m)."""

    time: float = 1.0
    q: float = 1.0
    qd: float = 1.0
    u: float = 1.0


class ObserverSpec(NamedTuple):
    """One observer to run: ``order`` 0 (DOb, gain ``g_o``) or N (HPDOb, gains ``g_p``, ``g_o``)."""

    label: str
    order: int
    g_o: float
    g_p: float

    def params(self, Jn: float, bn: float, Ts: float) -> ObserverParams:
        """:func:`~hpdob_fmu.core.observers.make_observer_params` for this observer."""
        return make_observer_params(Jn, bn, Ts, self.g_o, self.g_p, self.order)


class LogChunk(NamedTuple):
    """Consecutive checked rows of a log; ``first`` is the sample index ``k`` of the first one."""

    first: int
    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    Ts: float  # the log's sample time, the same in every chunk
    position: int  # bytes of the file consumed so far (for progress)


class LogEstimate(NamedTuple):
    """What :func:`estimate_log` did."""

    output: Path
    rows: int
    Ts: float
    columns: Tuple[str, ...]


def _mapping(items: Sequence[str], what: str, value: str, default: NamedTuple, convert) -> dict:
    values = default._asdict()
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or key not in values or not text:
            raise ParameterError(f"{what} {item!r} must be KEY={value} with KEY one of "
                                 f"{', '.join(KEYS)}")
        values[key] = convert(key, text)
    return values


def parse_column_mapping(items: Sequence[str]) -> LogColumns:
    """``["q=plant.q", "u=plant.u_applied"]`` -> ``LogColumns(q="plant.q", u="plant.u_applied")``."""
    return LogColumns(**_mapping(items, "column mapping", "NAME", LogColumns(), lambda key, text: text))


def _factor(key: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"scale {key} = {text!r} must be a number") from None
    if not (np.isfinite(value) and value != 0.0):
        raise ParameterError(f"scale {key} = {value!r} must be finite and non-zero")
    return value


def parse_scales(items: Sequence[str]) -> LogScales:
    """``["q=7.67e-4", "u=0.12"]`` -> ``LogScales(q=7.67e-4, u=0.12)``."""
    return LogScales(**_mapping(items, "scale factor", "FACTOR", LogScales(), _factor))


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


class _TimeGrid(NamedTuple):
    t0: float
    Ts: float


def _grid_for(values: np.ndarray, Ts: Optional[float], tolerance: float, source) -> Optional[_TimeGrid]:
    """Check the first chunk's spacing row to row and fix ``t_0``, ``Ts`` (None if under two rows)."""
    time = values[:, 0]
    if time.size < 2:
        return None
    path = source.path
    step = float(time[1] - time[0])
    if not step > 0:
        raise LogFormatError(
            f"{path}: {source.where(1)}: time = {float(time[1])!r} does not increase from {float(time[0])!r}"
        )
    spacing = np.diff(time)
    slack = tolerance * step + 8 * _EPS * np.max(np.abs(time))
    bad = np.flatnonzero(~(np.abs(spacing - step) <= slack))
    if bad.size:
        i = int(bad[0]) + 1
        raise LogFormatError(
            f"{path}: {source.where(i)}: time = {seconds(time[i])} is {seconds(spacing[i - 1])} after the "
            f"previous row; the time column must be uniform, with the sample time {seconds(step)} of rows 1-2"
        )
    if Ts is None:
        return _TimeGrid(float(time[0]), infer_sample_time(time))
    if not abs(step - Ts) <= tolerance * Ts + 4 * _EPS * max(abs(time[0]), abs(time[1])):
        raise LogFormatError(
            f"{path}: Ts = {Ts!r} s was given but the log's sample time is {step!r} s (rows 1-2)"
        )
    return _TimeGrid(float(time[0]), Ts)


def _check(values: np.ndarray, first: int, grid: Optional[_TimeGrid], Ts: Optional[float], tolerance: float,
           source) -> Optional[_TimeGrid]:
    """Raise for the first non-finite value or off-grid time; return the (possibly new) time grid."""
    finite = np.isfinite(values)
    bad_rows = np.flatnonzero(~finite.all(axis=1))
    n_good = int(bad_rows[0]) if bad_rows.size else values.shape[0]
    good = values[:n_good]
    if grid is None and first == 0:
        grid = _grid_for(good, Ts, tolerance, source)
    if grid is not None and n_good:
        time = good[:, 0]
        expected = grid.t0 + np.arange(first, first + n_good) * grid.Ts  # never accumulated
        slack = tolerance * grid.Ts + 4 * _EPS * np.maximum(np.abs(time), np.abs(expected))
        off = np.flatnonzero(~(np.abs(time - expected) <= slack))
        if off.size:
            i = int(off[0])
            raise LogFormatError(
                f"{source.path}: {source.where(first + i)}: time = {float(time[i])!r} but a uniform time column "
                f"has t_0 + k Ts = {float(expected[i])!r} there (t_0 = {grid.t0!r}, Ts = {grid.Ts!r} s, "
                f"tolerance {tolerance:g} Ts)"
            )
    if bad_rows.size:
        j = int(np.flatnonzero(~finite[n_good])[0])
        raise LogFormatError(
            f"{source.path}: {source.where(first + n_good)}, column {source.labels[j]!r}: "
            f"{float(values[n_good, j])!r} is not finite"
        )
    return grid


def _rechunk(blocks: Iterator[np.ndarray], rows: int) -> Iterator[np.ndarray]:
    """The rows of ``blocks`` again, ``rows`` at a time (the last chunk shorter).

    The rows before a fault of the source are handed on before its error, so that they are checked
    first: the error reported is the first in the file.
    """
    pending, held = [], 0
    try:
        for block in blocks:
            while block.shape[0]:
                take = min(rows - held, block.shape[0])
                pending.append(block[:take])
                held += take
                block = block[take:]
                if held == rows:
                    yield pending[0] if len(pending) == 1 else np.concatenate(pending)
                    pending, held = [], 0
    except LogFormatError:
        if held:
            yield np.concatenate(pending)
        raise
    if held:
        yield np.concatenate(pending)


def read_log(
    path: PathLike,
    columns: LogColumns = LogColumns(),
    Ts: Optional[float] = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    time_tolerance: float = TIME_TOLERANCE,
    scales: LogScales = LogScales(),
    qd_from_q: bool = False,
) -> Iterator[LogChunk]:
    """Yield the checked rows of the log at ``path``, at most ``chunk_rows`` at a time.

    Parameters
    ----------
    path : path-like
        CSV, ``.mat`` or Parquet file (see the module docstring).
    columns : LogColumns
        Names or indices of time, q, qd and u (``qd`` unused with ``qd_from_q``).
    Ts : float, optional
        Expected sample time (after the time scale); default: inferred from the first chunk
        (:func:`infer_sample_time`).
    chunk_rows : int
        Rows per chunk (``>= 2``); bounds the memory.
    time_tolerance : float
        Allowed deviation of each time from ``t_0 + k Ts``, relative to ``Ts``.
    scales : LogScales
        Factors applied to the columns as read.
    qd_from_q : bool
        Differentiate ``q`` (backward difference) instead of reading a velocity column.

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
    keys = tuple(k for k in KEYS if not (qd_from_q and k == "qd"))
    source = open_source(path, keys, [getattr(columns, k) for k in keys])
    factors = np.array([getattr(scales, k) for k in keys])
    unscaled = bool(np.all(factors == 1.0))
    grid: Optional[_TimeGrid] = None
    first, seen, q_last = 0, 0, None
    for values in _rechunk(read_ahead(source.blocks()), chunk_rows):
        seen += values.shape[0]
        if not unscaled:
            values = values * factors
        grid = _check(values, first, grid, Ts, time_tolerance, source)
        if grid is None:  # a single row before the end or a fault of the source
            continue
        if qd_from_q:
            time, q, u = values.T
            q_prev = np.concatenate(([q[0] - (q[1] - q[0]) if q_last is None else q_last], q[:-1]))
            qd = (q - q_prev) / grid.Ts  # backward difference, causal
            q_last = float(q[-1])
        else:
            time, q, qd, u = values.T
        yield LogChunk(first, time.copy(), q.copy(), qd.copy(), u.copy(), Ts=grid.Ts, position=source.position)
        first += values.shape[0]
    if first == 0:
        rows = "a single data row" if seen else "no data rows"
        raise LogFormatError(f"{path}: the log has {rows}; at least 2 are needed (their spacing is Ts)")


def output_names(observers: Sequence[ObserverSpec]) -> Tuple[str, ...]:
    """Output columns: one observer ``time, tau_hat[, tau_hat_p, delta_hat]``; several ``time, tau_hat_<label>...``."""
    if len(observers) == 1:
        return ("time", "tau_hat") + (("tau_hat_p", "delta_hat") if observers[0].order else ())
    return ("time",) + tuple(f"tau_hat_{spec.label}" for spec in observers)


ChunkSink = Callable[[LogChunk, Sequence[np.ndarray]], None]


def estimate_log(
    log: PathLike,
    output: PathLike,
    order: Optional[int] = None,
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
    observers: Optional[Sequence[ObserverSpec]] = None,
    scales: LogScales = LogScales(),
    qd_from_q: bool = False,
    sink: Optional[ChunkSink] = None,
) -> LogEstimate:
    """Run DObs/HPDObs over the log in one pass and write ``time`` and their estimates.

    Each observer is :func:`hpdob_fmu.estimation.offline.estimate` (eq. 7-8, 12, 17-19 in docs/design.md
    section 2 timing), continued chunk by chunk from its state.  ``observers`` lists them; without
    it, the one observer ``order`` with the gains ``g_o`` (DOb: ``g``), ``g_p`` (ignored by the
    DOb).  One observer writes ``time, tau_hat[, tau_hat_p, delta_hat]``, several ``time`` and a
    column ``tau_hat_<label>`` each (:func:`output_names`).  The table (CSV in FMPy's layout:
    quoted header, ``time`` first; Parquet for a ``.parquet``/``.pq`` output) is written to
    ``output + '.partial'`` and renamed to ``output`` when complete; on any failure the partial
    file is deleted.  ``sink(chunk, tau_hats)``, if given, sees every chunk and its estimates.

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
    if observers is None:
        if order is None:
            raise ParameterError("estimate_log needs an observer: order or observers")
        observers = [ObserverSpec("dob" if order == 0 else f"hpdob{order}", order, g_o, g_p)]
    if not observers:
        raise ParameterError("observers is empty: give at least one observer")
    names = output_names(observers)
    params = None if Ts is None else [spec.params(Jn, bn, Ts) for spec in observers]  # fail early
    states = [None] * len(observers)
    u_carry, rows, bar = 0.0, 0, None
    try:
        chunks = read_log(log, columns, Ts, chunk_rows, time_tolerance, scales, qd_from_q)
        with replaced_when_complete(output) as partial, closing(chunks), \
                closing(TableWriter(partial, names, is_parquet(output))) as writer:
            for chunk in chunks:
                if params is None:
                    params = [spec.params(Jn, bn, chunk.Ts) for spec in observers]
                if bar is None and progress:
                    from tqdm import tqdm

                    bar = tqdm(total=log.stat().st_size, unit="B", unit_scale=True, unit_divisor=1024,
                               desc=f"estimate {log.name}")
                if u_is_applied:
                    u_prev = chunk.u  # already u(k-1)
                else:  # u commanded at t_k and held: the input at sample k is u(k-1)
                    u_prev = np.concatenate(([u_carry], chunk.u[:-1]))
                    u_carry = float(chunk.u[-1])
                outputs = []
                for i, p in enumerate(params):
                    est, states[i] = estimate(p, chunk.q, chunk.qd, u_prev, states[i], tau_hat_start)
                    outputs.append(est)
                if len(outputs) == 1:
                    written = outputs[0][: len(names) - 1]
                else:
                    written = [est.tau_hat for est in outputs]
                writer.write((chunk.time, *written))
                if sink is not None:
                    sink(chunk, [est.tau_hat for est in outputs])
                rows += chunk.time.size
                if bar is not None:
                    bar.update(chunk.position - bar.n)
    finally:
        if bar is not None:
            bar.close()
    return LogEstimate(output, rows, params[0].Ts, names)
