"""Heat maps of sweep metrics over two axes, the eigenvalue boundary over them, and disagreements.

Skeleton: signatures and docstrings first, so that the runner side can code against them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence

import numpy as np

Columns = Dict[str, np.ndarray]


def columns_of(table: Any) -> Columns:
    """The table (dict of arrays, polars or pyarrow table) as ``{column: numpy array}``."""
    raise NotImplementedError


def write_maps(table: Any, dest: Path, axes: Sequence[str], metrics: Optional[Sequence[str]] = None,
               observer_fmu: Optional[str] = None) -> Sequence[Path]:
    """One heat map per metric over ``axes`` (two names: columns, ``"gain"`` or ``"Jn/J"``) with the
    eigenvalue boundary drawn over it, plus ``disagreement.md``; returns the written paths."""
    raise NotImplementedError


def disagreement_markdown(table: Any) -> str:
    """Where the co-simulation and the eigenvalues disagree on stability, with counts (markdown)."""
    raise NotImplementedError
