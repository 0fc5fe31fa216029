"""Writing co-simulation results: one writer for every format, streamed, never left half-written.

The format follows the file's extension (:mod:`.result_formats`: CSV as FMPy writes it, Parquet,
MATLAB).  A :class:`ResultWriter` takes the rows in chunks while a run goes on and encodes them
on a background thread (the master's C loop releases the interpreter while it runs, so the two
overlap), so a long run needs no more memory than a few chunks.  A regular file is written to
``<name>.partial`` and renamed when complete: over the target (:meth:`ResultWriter.close`), or,
after a failed or interrupted run, to another name that says so (``close(kept=...)``), with
every row received until then; a reader never sees a truncated file under either name.  A device
or a pipe (``/dev/stdout``) is written in place, since renaming over it would replace it by a
regular file.  A failed write raises an :class:`OSError` whose message names the target and says
what became of it.

:func:`write_result` writes a whole structured array (``time`` first) through the same writer;
:func:`read_result` reads any of the formats back into one.
"""

from __future__ import annotations

import contextlib
import queue
import threading
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np
from fmpy.util import write_csv as fmpy_write_csv

from ..atomic import partial_path, rename_into_place
from .result_formats import encoder, format_of

QUEUED_CHUNKS = 4
"""Chunks that may wait for the writer thread; :meth:`ResultWriter.append` blocks beyond (flat memory)."""

class ResultWriter:
    """Rows to the result file ``path``, chunk by chunk (module docstring).

    Parameters
    ----------
    path : path
        The result file; its extension chooses the format (:func:`~.result_formats.format_of`).
    columns : sequence of str
        Column names, ``time`` first.
    units : sequence of str, optional
        One unit per column (``""`` for none), kept by the formats that have metadata.
    background : bool
        Encode on a writer thread (a run that streams) or in the calling thread.
    """

    def __init__(self, path: Union[str, Path], columns: Sequence[str], units: Optional[Sequence[str]] = None,
                 background: bool = True) -> None:
        self.path = Path(path)
        self.suffix = format_of(self.path)
        self.columns = list(columns)
        self.rows = 0
        self.in_place = self.path.exists() and not self.path.is_file() and not self.path.is_dir()  # a device, a pipe
        self.target = self.path if self.in_place else partial_path(self.path)
        self._error: Optional[BaseException] = None
        try:
            self.file = open(self.target, "wb")
        except OSError as error:
            raise self._os_error(error) from error
        try:
            self.encoder = encoder(self.suffix, self.file, self.columns, units)
        except BaseException as error:
            self._discard()
            raise self._os_error(error) if isinstance(error, OSError) else error
        self.queue: Optional[queue.Queue] = None
        if background:
            self.queue = queue.Queue(maxsize=QUEUED_CHUNKS)
            self.thread = threading.Thread(target=self._drain, name=f"result writer {self.path.name}", daemon=True)
            self.thread.start()
        else:
            self._run(self.encoder.prepare)
            self._raise_if_failed()

    def append(self, times: np.ndarray, values: np.ndarray) -> None:
        """Queue the rows ``times`` (n,) and ``values`` (n, columns - 1), which the writer now owns.

        Raises the :class:`OSError` of an earlier chunk that could not be written.
        """
        self._raise_if_failed()
        if self.queue is None:
            self._encode(times, values)
            self._raise_if_failed()
        else:
            self.queue.put((times, values))
        self.rows += len(times)

    def close(self, kept: Optional[Union[str, Path]] = None) -> Path:
        """Write what is queued, finish the file and give it its name: ``path``, or ``kept`` (the
        rows of a failed or interrupted run, whose ``path`` is then left as it was).  The name."""
        self._stop()
        if self._error is None:
            try:
                self.encoder.close()
                self.file.close()
            except BaseException as error:  # noqa: BLE001 - reported below, as a chunk's error would be
                self._error = error
        if self._error is not None:
            self._discard()
            error = self._error
            raise self._os_error(error) if isinstance(error, OSError) else error
        if self.in_place:
            return self.path
        return rename_into_place(self.target, self.path if kept is None else Path(kept))

    def discard(self) -> None:
        """Stop and delete the partial file (an error outside the writer ended the run)."""
        self._stop()
        self._discard()

    # -- inside ------------------------------------------------------------------------------------

    def _drain(self) -> None:
        self._run(self.encoder.prepare)
        while True:
            item = self.queue.get()
            if item is None:
                return
            self._encode(*item)  # after a failure, chunks are dropped so that append never blocks

    def _encode(self, times: np.ndarray, values: np.ndarray) -> None:
        self._run(self.encoder.write, times, values)

    def _run(self, step, *args) -> None:
        if self._error is None:
            try:
                step(*args)
            except BaseException as error:  # noqa: BLE001 - handed to the caller by append / close
                self._error = error

    def _stop(self) -> None:
        if self.queue is not None:
            self.queue.put(None)
            self.thread.join()
            self.queue = None

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            error = self._error
            raise self._os_error(error) if isinstance(error, OSError) else error

    def _discard(self) -> None:
        with contextlib.suppress(OSError):
            self.file.close()
        if not self.in_place:
            with contextlib.suppress(OSError):
                self.target.unlink()

    def _os_error(self, error: OSError) -> OSError:
        fate = "what it received is incomplete" if self.in_place else f"{self.path.name} was left as it was"
        return OSError(error.errno, f"cannot write {self.path}: {error.strerror or error}; {fate}")


def write_result(path: Union[str, Path], result: np.ndarray, units: Optional[Sequence[str]] = None,
                 kept: Optional[Union[str, Path]] = None) -> Path:
    """Write ``result`` (structured array, ``time`` first) to ``path`` in the format of its extension.

    ``kept``: the name to give the file instead of ``path`` (see :meth:`ResultWriter.close`).

    Raises
    ------
    UsageError
        The extension is not a known result format.
    OSError
        If it cannot be written (no space left, no such folder, ...): a regular file is then left
        as it was, with no ``.partial`` file beside it.
    """
    names = list(result.dtype.names)
    if format_of(path) == ".csv" and any(result.dtype[n] != np.float64 for n in names):
        return _write_fmpy_csv(Path(path), result, kept)
    writer = ResultWriter(path, names, units, background=False)
    try:
        table = np.column_stack([np.asarray(result[n], dtype=np.float64) for n in names]) if len(result) else \
            np.zeros((0, len(names)))
        writer.append(table[:, 0], table[:, 1:])
    except BaseException:
        writer.discard()
        raise
    return writer.close(kept)


def _write_fmpy_csv(path: Path, result: np.ndarray, kept: Optional[Union[str, Path]]) -> Path:
    """A result with columns that are not float64 (booleans, integers, vectors): FMPy's own writer."""
    from fmpy.util import write_csv

    partial = partial_path(path)
    try:
        write_csv(str(partial), result)
        final = rename_into_place(partial, path if kept is None else Path(kept))
    except OSError as error:
        with contextlib.suppress(OSError):
            partial.unlink()
        raise OSError(error.errno, f"cannot write {path}: {error.strerror or error}; "
                                   f"{path.name} was left as it was") from error
    return final


def read_result(path: Union[str, Path]) -> np.ndarray:
    """The structured array (``time`` first) of a result file of any format of :mod:`.result_formats`
    (the CSV through :func:`fmpy.util.read_csv`)."""
    path = Path(path)
    suffix = format_of(path, option="result")
    if suffix == ".csv":
        from fmpy.util import read_csv

        return read_csv(str(path))
    if suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        columns = table.column_names
        data = np.column_stack([table.column(c).to_numpy() for c in columns]) if table.num_rows else \
            np.zeros((0, len(columns)))
    else:
        from scipy.io import loadmat

        mat = loadmat(str(path))
        columns = [str(np.asarray(name).ravel()[0]) for name in mat["names"].ravel()]
        data = mat["data"].reshape(-1, len(columns))
    out = np.zeros(len(data), dtype=[(c, float) for c in columns])
    for j, c in enumerate(columns):
        out[c] = data[:, j]
    return out
