"""The master's recording: which outputs are kept, at which macro steps, and the rows kept so far.

A :class:`Recorder` samples the system's output buffer (component by component, as the plan lays
it out) into preallocated arrays: ``times`` and ``values`` (one row per recorded point, the
recorded columns in order).  The Python loop calls :meth:`Recorder.sample` for each row; the C
loop writes rows into the same arrays and reports them with :meth:`Recorder.filled_to` after each
chunk of macro steps.  :meth:`Recorder.result` is the structured
NumPy array of the rows so far (``time`` first, columns ``<component>.<variable>``), also on a
failure, so that nothing computed is lost.
"""

from __future__ import annotations

from typing import List, Optional, Sequence

import numpy as np

from ..core.errors import SystemDefinitionError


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
    """

    def __init__(self, output_names: Sequence[str], outputs: np.ndarray, record: Optional[Sequence[str]],
                 n_steps: int, decimation: int) -> None:
        self.columns: List[str] = list(output_names) if record is None else list(record)
        unknown = [c for c in self.columns if c not in output_names]
        if unknown:
            raise SystemDefinitionError(f"cannot record {unknown}: not outputs of the system ({list(output_names)})")
        self.index = np.array([list(output_names).index(c) for c in self.columns], dtype=np.int64)
        self.outputs = outputs
        self.decimation = decimation
        n_rows = n_steps // decimation + 1
        self.values = np.zeros((n_rows, len(self.columns)))
        self.times = np.zeros(n_rows)
        self.rows = 0

    def sample(self, time: float) -> None:
        """Record the outputs as they are now, at ``time``."""
        self.times[self.rows] = time
        np.take(self.outputs, self.index, out=self.values[self.rows])
        self.rows += 1

    def filled_to(self, rows: int) -> None:
        """The C loop wrote rows ``self.rows .. rows - 1`` into :attr:`times` and :attr:`values`."""
        self.rows = rows

    def result(self) -> np.ndarray:
        """The rows recorded so far as a structured array (``time`` first)."""
        rows = self.rows
        out = np.zeros(rows, dtype=[("time", float)] + [(c, float) for c in self.columns])
        out["time"] = self.times[:rows]
        for j, c in enumerate(self.columns):
            out[c] = self.values[:rows, j]
        return out
