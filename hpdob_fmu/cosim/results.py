"""Writing co-simulation results: FMPy's CSV format, never left half-written.

The CSV is FMPy's own (:func:`fmpy.util.write_csv`: quoted header, ``time`` first).  A regular
file is written to ``<name>.partial`` and renamed over the target only when complete, so a reader
never sees a truncated file under the final name; a device or a pipe (``/dev/stdout``) is written
in place, since renaming over it would replace it by a regular file.  A failed write raises an
:class:`OSError` whose message names the target and says what became of it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Union

import numpy as np
from fmpy.util import write_csv as fmpy_write_csv

from ..atomic import replaced_when_complete

RESULT_EXTENSIONS = (".csv",)
"""The extensions of the result files ``hpdob-fmu simulate --output-file`` can write: the one list the
command line checks (a writer for another format adds its extension here)."""


def write_csv(path: Union[str, Path], result: np.ndarray) -> Path:
    """Write ``result`` (structured array, ``time`` first) to ``path``, atomically if it is a file.

    Raises
    ------
    OSError
        If it cannot be written (no space left, no such folder, ...): a regular file is then left
        as it was, with no ``.partial`` file beside it.
    """
    path = Path(path)
    if path.exists() and not path.is_file() and not path.is_dir():  # a device or a pipe
        try:
            fmpy_write_csv(str(path), result)
        except OSError as error:
            raise OSError(error.errno, f"cannot write {path}: {error.strerror or error}; "
                                       f"what it received is incomplete") from error
        return path
    try:
        with replaced_when_complete(path) as partial:
            fmpy_write_csv(str(partial), result)
    except OSError as error:
        raise OSError(error.errno, f"cannot write {path}: {error.strerror or error}; "
                                   f"{path.name} was left as it was") from error
    return path
