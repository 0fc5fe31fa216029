"""Files that are never seen half-written: written under ``<name>.partial``, renamed when complete.

A reader of ``path`` sees either the old file (or none) or the complete new one: the writer writes
``<path>.partial`` beside it, which :func:`os.replace` then renames over ``path`` in one step (same
folder, same file system).  On any failure, an interruption included, the partial file is deleted
and ``path`` is left as it was.  Used for FMUs, co-simulation results and offline estimates.

Every file renamed into place is noted (:func:`take_completed`), with Ctrl-C held back from the
rename to the note, so that a command interrupted later can say which results are complete.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from pathlib import Path
from typing import Iterator, List, Union

PARTIAL_SUFFIX = ".partial"
_completed: List[Path] = []


def take_completed() -> List[Path]:
    """The files :func:`rename_into_place` renamed into place since the last call (then forgotten)."""
    files = list(_completed)
    _completed.clear()
    return files


@contextlib.contextmanager
def _ctrl_c_held() -> Iterator[None]:
    """SIGINT blocked in the block (in the main thread, where Python handles it), delivered after it."""
    hold = hasattr(signal, "pthread_sigmask") and threading.current_thread() is threading.main_thread()
    if hold:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        if hold:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def partial_path(path: Union[str, Path]) -> Path:
    """``<path>.partial``: where :func:`replaced_when_complete` has ``path`` written."""
    path = Path(path)
    return path.with_name(path.name + PARTIAL_SUFFIX)


def rename_into_place(partial: Union[str, Path], path: Union[str, Path]) -> Path:
    """Rename the complete file ``partial`` to ``path`` and note it (:func:`take_completed`), Ctrl-C held
    back from the rename to the note: a complete file is never unmentioned."""
    path = Path(path)
    with _ctrl_c_held():
        os.replace(partial, path)
        _completed.append(path)
    return path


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
        rename_into_place(partial, path)
    except BaseException:
        with contextlib.suppress(OSError):
            partial.unlink()
        raise
