"""The master's recording: which outputs are kept, at which macro steps, and the rows kept so far.

A :class:`Recorder` samples the system's output buffer (component by component, as the plan lays
it out) into preallocated arrays: ``times`` and ``values`` (one row per recorded point, the
recorded columns in order).  The Python loop calls :meth:`Recorder.sample` for each row; the C
loop writes rows into the same arrays and reports them with :meth:`Recorder.filled_to` after each
chunk of macro steps, having asked for :meth:`Recorder.room` first.

Without a sink the arrays hold every row of the run and :meth:`Recorder.result` is the structured
NumPy array of the rows so far (``time`` first, columns ``<component>.<variable>``), also on a
failure, so that nothing computed is lost.  With a sink (a :class:`~.results.ResultWriter`) they
hold one block of :data:`BLOCK_ROWS` rows (at least one C-loop chunk, :data:`~.c_loop.CHUNK` macro
steps); when the block is full :meth:`Recorder.flush` hands its rows to the sink (copies: the block
is reused) and recording starts again at row 0, so a run of any length needs the memory of a few
blocks.
"""

from __future__ import annotations

from typing import List, Optional, Sequence

import numpy as np

from ..core.errors import SystemDefinitionError
from .c_loop import CHUNK

BLOCK_ROWS = 1 << 16
"""Rows per block when the rows go to a sink (about 7 MB for the paper's 13 outputs and time)."""


class Recorder:
    """The rows of one run.

    Parameters
    ----------
    output_names : sequence of str
        Every output of the system, in the order of the output buffer.
    outputs : numpy.ndarray
        The output buffer as an array (a view, read at every :meth:`sample`).
    record : sequence of str, optional
        The columns to record (default: every output).
    n_steps : int
        Macro steps of the run.
    decimation : int
        A row after every ``decimation``-th macro step (and one at the start).
    sink : ResultWriter, optional
        Where full blocks of rows go (``sink.append(times, values)``); without one every row stays here.
    block_rows : int, optional
        Rows per block with a sink (default :data:`BLOCK_ROWS`, at least :data:`~.c_loop.CHUNK`).
    """

    def __init__(self, output_names: Sequence[str], outputs: np.ndarray, record: Optional[Sequence[str]],
                 n_steps: int, decimation: int, sink=None, block_rows: Optional[int] = None) -> None:
        self.columns: List[str] = list(output_names) if record is None else list(record)
        unknown = [c for c in self.columns if c not in output_names]
        if unknown:
            raise SystemDefinitionError(f"cannot record {unknown}: not outputs of the system ({list(output_names)})")
        self.index = np.array([list(output_names).index(c) for c in self.columns], dtype=np.int64)
        self.outputs = outputs
        self.decimation = decimation
        self.sink = sink
        n_rows = n_steps // decimation + 1
        block = max(BLOCK_ROWS if block_rows is None else block_rows, CHUNK)  # a C-loop chunk fits in a block
        self.capacity = n_rows if sink is None else min(n_rows, block)
        self.values = np.zeros((self.capacity, len(self.columns)))
        self.times = np.zeros(self.capacity)
        self.rows = 0  # rows in the arrays
        self.flushed = 0  # rows handed to the sink

    def sample(self, time: float) -> None:
        """Record the outputs as they are now, at ``time``."""
        if self.rows == self.capacity:  # only with a sink: the block is full
            self.flush()
        self.times[self.rows] = time
        np.take(self.outputs, self.index, out=self.values[self.rows])
        self.rows += 1

    def room(self, needed: int) -> None:
        """Make room for ``needed`` more rows (the C loop's next chunk) in the arrays."""
        if self.rows + needed > self.capacity:
            self.flush()
            if needed > self.capacity:  # the loops would write past the arrays
                raise ValueError(f"{needed} rows do not fit in a block of {self.capacity}")

    def filled_to(self, rows: int) -> None:
        """The C loop wrote rows ``self.rows .. rows - 1`` into :attr:`times` and :attr:`values`."""
        self.rows = rows

    def flush(self) -> None:
        """Hand the rows in the arrays to the sink (nothing without one)."""
        if self.sink is None or self.rows == 0:
            return
        self.sink.append(self.times[:self.rows].copy(), self.values[:self.rows].copy())
        self.flushed += self.rows
        self.rows = 0

    def result(self) -> np.ndarray:
        """The rows in the arrays as a structured array (``time`` first): every row recorded so far
        without a sink; with one, those not handed to it yet (none after a final :meth:`flush`)."""
        return structured(self.columns, self.times[:self.rows], self.values[:self.rows])

    def result_after_failure(self) -> np.ndarray:
        """:meth:`result` after a failure: with a sink, the rows still here go to it first (a sink
        that cannot write them reports that itself when it is closed)."""
        try:
            self.flush()
        except OSError:
            pass
        return self.result()


def structured(columns: Sequence[str], times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Rows as the master returns them: a structured array, ``time`` then ``columns``."""
    out = np.zeros(len(times), dtype=[("time", float)] + [(c, float) for c in columns])
    out["time"] = times
    for j, c in enumerate(columns):
        out[c] = values[:, j]
    return out


def column_units(plan, columns: Sequence[str]) -> List[str]:
    """The unit of each ``<component>.<variable>`` column of ``plan`` (``""`` without one), ``time`` first."""
    units = {}
    for cp in plan.components:
        for variable in cp.model.modelVariables:
            unit = variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None)
            units[f"{cp.component.name}.{variable.name}"] = unit or ""
    return ["s"] + [units.get(c, "") for c in columns]


def rows_in_steps(k0: int, k1: int, decimation: int) -> int:
    """How many rows macro steps ``k0 .. k1 - 1`` record (one after every ``decimation``-th step)."""
    return k1 // decimation - k0 // decimation
