"""The rows a run records: the whole run in memory, or blocks handed to a sink as the run goes on.

The master's loops (Python and C) write row ``r`` of :attr:`Recording.times` and
:attr:`Recording.values` directly.  Without a sink the arrays hold every row of the run.  With a
sink (a :class:`~.results.ResultWriter`) they hold one block of :data:`BLOCK_ROWS` rows; before
the loop would write past it (a block holds at least one chunk of the C loop,
:data:`~.kernel.CHUNK` macro steps), :meth:`Recording.flush` hands the rows so far to the sink (copies:
the block is reused) and recording starts again at row 0, so a run of any length needs the memory
of a few blocks.
"""

from __future__ import annotations

from typing import List, Optional, Sequence

import numpy as np

from .kernel import CHUNK

BLOCK_ROWS = 1 << 16
"""Rows per block when the rows go to a sink (about 7 MB for the paper's 13 outputs and time)."""


class Recording:
    """Row buffers of one run (module docstring); ``rows`` is the number of rows in the buffers."""

    def __init__(self, n_rows: int, columns: Sequence[str], sink=None, block_rows: Optional[int] = None) -> None:
        self.columns = list(columns)
        self.sink = sink
        block = max(BLOCK_ROWS if block_rows is None else block_rows, CHUNK)  # a C-loop chunk fits in a block
        capacity = n_rows if sink is None else min(n_rows, block)
        self.times = np.zeros(capacity)
        self.values = np.zeros((capacity, len(self.columns)))
        self.capacity = capacity
        self.flushed = 0  # rows handed to the sink

    def room(self, rows: int, needed: int) -> int:
        """Make room for ``needed`` more rows after the first ``rows``; the new row count (0 after a flush)."""
        if rows + needed > self.capacity:
            rows = self.flush(rows)
            if needed > self.capacity:  # the loops would write past the buffers
                raise ValueError(f"{needed} rows do not fit in a block of {self.capacity}")
        return rows

    def flush(self, rows: int) -> int:
        """Hand the first ``rows`` rows to the sink (nothing without one); the new row count."""
        if self.sink is None or rows == 0:
            return rows
        self.sink.append(self.times[:rows].copy(), self.values[:rows].copy())
        self.flushed += rows
        return 0

    def result(self, rows: int) -> np.ndarray:
        """The first ``rows`` rows as a structured array (``time`` first); with a sink, the rows
        not handed to it yet (none after a final :meth:`flush`)."""
        return structured(self.columns, self.times[:rows], self.values[:rows])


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

