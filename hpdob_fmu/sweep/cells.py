"""Expand a sweep into cells: every grid combination, times the seeded random draws.

A cell is a plain dict: ``"component.parameter"`` -> value for **every** parameter of every
component (the system's value where no axis sets it), the value of each axis under its name (a
linked axis such as ``Jn/J`` has no parameter column of its own), ``schedule`` and ``stop_time``.
Cells are ordered grid-major (the first axis varies slowest), then by sample; the random draws of
sample ``s`` are the same at every grid point (common random numbers: two gains meet the same
plants and noise seeds), drawn with NumPy's PCG64 from the file's ``seed``.  Every cell value is
checked against its parameter's bound here, before any run, by :func:`.spec.check_value`.

:func:`cell_id` is a hash of the cell's values: the same cell has the same id in every sweep, which
is what a resumed sweep compares.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from typing import Dict, List, Mapping, Sequence, Tuple

import numpy as np

from .spec import Axis, SweepError, SweepSpec, Value, check_value

Cell = Dict[str, Value]


def expand(spec: SweepSpec) -> List[Cell]:
    """The cells of ``spec``, in order (:class:`~.spec.SweepError` if a value is out of bounds)."""
    draws = random_draws(spec)
    cells, seen = [], {}
    for grid_point in itertools.product(*(axis.values for axis in spec.axes)):
        for s, sample in enumerate(draws or [()]):
            cell = make_cell(spec, tuple(zip(spec.axes, grid_point)) + sample)
            identity = cell_id(cell)
            if identity in seen:  # e.g. two equal integer draws: one cell_id, two rows
                raise SweepError(f"{spec.source}: {seen[identity]} and {_where(spec, grid_point, s)} are the same "
                                 "cell: make the axes' values (or the random draws) distinct")
            seen[identity] = _where(spec, grid_point, s)
            cells.append(cell)
    return cells


def _where(spec: SweepSpec, grid_point: Sequence[Value], sample: int) -> str:
    point = ", ".join(f"{axis.name} = {value!r}" for axis, value in zip(spec.axes, grid_point))
    return f"the cell at {point or 'the one grid point'}" + (f", sample {sample}" if spec.random else "")


def random_draws(spec: SweepSpec) -> List[Tuple[Tuple[Axis, Value], ...]]:
    """``samples`` tuples of ``(random axis, drawn value)`` (empty without random axes)."""
    if not spec.random:
        return []

    rng = np.random.Generator(np.random.PCG64(spec.seed))
    draws = []
    for _ in range(spec.samples):
        sample = []
        for axis in spec.random:
            if axis.integers is not None:
                value: Value = int(rng.integers(axis.integers[0], axis.integers[1], endpoint=True))
            else:
                low, high = axis.uniform
                value = float(low + (high - low) * rng.random())
            sample.append((axis, value))
        draws.append(tuple(sample))
    return draws


def make_cell(spec: SweepSpec, settings: Sequence[Tuple[Axis, Value]]) -> Cell:
    """The cell of ``spec`` where each ``(axis, value)`` of ``settings`` applies (direct axes first,
    then the linked ones, which multiply by the cell's value of their ``times`` parameter)."""
    where = str(spec.source)
    cell: Cell = dict(spec.base)
    for axis, value in settings:
        if axis.times is None:
            for p in axis.parameters:
                cell[p] = check_value(p, value, spec.components, f"{where}: axis {axis.name!r}")
    for axis, value in settings:
        if axis.times is not None:
            for p in axis.parameters:
                cell[p] = check_value(p, float(value) * float(cell[axis.times]), spec.components,
                                      f"{where}: axis {axis.name!r} ({value!r} * {axis.times} = {cell[axis.times]!r})")
    for axis, value in settings:
        if axis.name not in spec.base:
            cell[axis.name] = value
    cell["schedule"] = spec.schedule
    cell["stop_time"] = spec.stop_time
    return cell


def cell_id(cell: Mapping[str, Value]) -> str:
    """A stable 16-hex-digit hash of the cell's names and values (``repr`` of each, sorted by name)."""
    text = json.dumps(sorted((k, type(v).__name__, repr(v)) for k, v in cell.items()))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def start_values(spec: SweepSpec, cell: Mapping[str, Value]) -> Dict[str, Value]:
    """The master's start values of ``cell``: the parameters that the axes set."""
    return {p: cell[p] for p in spec.swept}
