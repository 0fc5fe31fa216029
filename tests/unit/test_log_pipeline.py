"""The estimate pipeline's threads: the read-ahead of log blocks and the background table writer keep
the order of the rows, hand on every error after the rows before it, stop when the caller stops, and
leave no thread behind."""

import threading

import numpy as np
import pytest

from hpdob_fmu.estimation.log_formats import TableWriter, read_ahead


def _reader_threads():
    return [t for t in threading.enumerate() if t.name.startswith("hpdob-log-reader")]


def test_read_ahead_keeps_order_and_raises_after_the_rows_before_the_error():
    def blocks():
        for i in range(5):
            yield np.full((3, 2), float(i))
        raise ValueError("row 16: broken")

    seen = []
    with pytest.raises(ValueError, match="row 16: broken"):
        for block in read_ahead(blocks()):
            seen.append(float(block[0, 0]))
    assert seen == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert not _reader_threads()


def test_read_ahead_closed_early_stops_its_source():
    closed = threading.Event()
    produced = []

    def blocks():
        try:
            for i in range(1000):
                produced.append(i)
                yield np.array([[float(i)]])
        finally:
            closed.set()

    stream = read_ahead(blocks(), depth=2)
    assert float(next(stream)[0, 0]) == 0.0
    stream.close()
    assert closed.wait(5) and len(produced) <= 5  # at most depth blocks (and one in hand) read ahead
    assert not _reader_threads()


def test_table_writer_writes_chunks_in_order(tmp_path):
    path = tmp_path / "out.csv"
    writer = TableWriter(path, ("time", "x"), parquet=False)
    for first in range(0, 40, 7):
        t = np.arange(first, min(first + 7, 40), dtype=float)
        writer.write((t, t / 3))
    writer.close()
    lines = path.read_text().splitlines()
    assert lines[0] == '"time","x"'
    values = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert np.array_equal(values[:, 0], np.arange(40.0)) and np.array_equal(values[:, 1], np.arange(40.0) / 3)


def test_table_writer_error_of_the_background_write_reaches_the_caller(tmp_path):
    writer = TableWriter(tmp_path / "out.csv", ("time", "x"), parquet=False)
    writer.write((np.arange(3.0), np.arange(3.0)))
    writer.write((np.arange(3.0), np.arange(4.0)))  # columns of unequal length: polars refuses the frame
    with pytest.raises(Exception, match="length|height|shape"):
        writer.close()
    assert not [t for t in threading.enumerate() if t.name.startswith("hpdob-table-writer")]
