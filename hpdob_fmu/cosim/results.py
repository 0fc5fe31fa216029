"""Writing co-simulation results: FMPy's CSV format, never left half-written.

The CSV is FMPy's own (:func:`fmpy.util.write_csv`: quoted header, ``time`` first); it is written
to ``<name>.partial`` and renamed over the target only when complete, so a reader never sees a
truncated file under the final name.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Union

import numpy as np

PARTIAL_SUFFIX = ".partial"


def write_csv(path: Union[str, Path], result: np.ndarray) -> Path:
    """Write ``result`` (structured array, ``time`` first) to ``path`` atomically."""
    from fmpy.util import write_csv as fmpy_write_csv

    path = Path(path)
    partial = path.with_name(path.name + PARTIAL_SUFFIX)
    try:
        fmpy_write_csv(str(partial), result)
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return path
