"""What the sweep tests share: a sweep with refused cells, the tables sorted by cell, and the checks
that two tables are equal bit for bit and that each row's reason is its own cell's."""

from __future__ import annotations

import math
import re
import textwrap

import numpy as np

from hpdob_fmu.sweep import table

REFUSING = textwrap.dedent("""
    system = "dob_g0.15"
    stop_time = 0.08

    [[axis]]
    parameter = "observer.g"
    values = [0.15, 0.6, 0.9]

    [[axis]]
    name = "Jn/J"
    parameters = ["observer.Jn", "controller.Jn"]
    times = "plant.J"
    values = [1.0, 6.0, 12.0]
""")
"""9 cells of which the plant refuses 4 (g >= 0.6 with Jn/J >= 6: the state overflows before 0.075 s),
two of them one after the other in the file's order and in the reverse order."""
REFUSED = 4


def sorted_rows(path):
    """The CSV table at ``path`` (a file or a sweep's folder) as ``{column: values}``, by cell_id."""
    path = path / table.CSV_NAME if path.is_dir() else path
    columns = table.read_columns(path)
    order = np.argsort(columns["cell_id"])
    return {name: [values[i] for i in order] for name, values in columns.items()}


def same(a, b):
    """Equal values, NaN equal to NaN (the tables are compared bit for bit otherwise)."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def assert_same_table(first, second):
    """Same columns in the same order, same cells, every value equal (``reason`` included)."""
    assert list(first) == list(second)
    for name in first:
        assert len(first[name]) == len(second[name]), name
        assert all(same(a, b) for a, b in zip(first[name], second[name])), name


def assert_own_messages(rows):
    """Every refused row's reason is about its own run: one refused step, at the row's ``t_end``."""
    refused = [i for i, status in enumerate(rows["status"]) if status == "refused"]
    assert len(refused) == REFUSED, rows["status"]
    for i in refused:
        reason, t_end = rows["reason"][i], rows["t_end"][i]
        times = [float(t) for t in re.findall(r"doStep\(t = ([^ ]+) s", reason)]
        assert times == [t_end], (t_end, reason)
