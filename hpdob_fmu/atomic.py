"""Files that are never seen half-written: written under ``<name>.partial``, renamed when complete.

A reader of ``path`` sees either the old file (or none) or the complete new one: the writer writes
``<path>.partial`` beside it, which :func:`os.replace` then renames over ``path`` in one step (same
folder, same file system).  On any failure, an interruption included, the partial file is deleted
and ``path`` is left as it was.  Used for FMUs, co-simulation results and offline estimates.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator, Union

PARTIAL_SUFFIX = ".partial"


def partial_path(path: Union[str, Path]) -> Path:
    """``<path>.partial``: where :func:`replaced_when_complete` has ``path`` written."""
    path = Path(path)
    return path.with_name(path.name + PARTIAL_SUFFIX)


@contextlib.contextmanager
def replaced_when_complete(path: Union[str, Path]) -> Iterator[Path]:
    """Yield the partial path to write; when the block succeeds, rename it over ``path``.

    If the block raises (or the rename fails), the partial file is deleted and the exception
    propagates; ``path`` is untouched.
    """
    path = Path(path)
    partial = partial_path(path)
    try:
        yield partial
        os.replace(partial, path)
    except BaseException:
        with contextlib.suppress(OSError):
            partial.unlink()
        raise
