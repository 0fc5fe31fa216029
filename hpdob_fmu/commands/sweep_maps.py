"""``hpdob-fmu sweep-maps SPEC --dest DIR``: heat maps of a sweep's metrics, the eigenvalue boundary over them.

Reads the table that ``hpdob-fmu sweep SPEC --dest DIR`` wrote and writes ``DIR/maps/map_<metric>.png``
for each metric over two axes, and ``DIR/maps/disagreement.md``: where the co-simulation and the
eigenvalues disagree on stability, with counts (see :mod:`hpdob_fmu.sweep.maps`).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def _names(text: str) -> list:
    return [n.strip() for n in text.split(",") if n.strip()]


def register(subparsers) -> None:
    """Add the ``sweep-maps`` command."""
    parser = subparsers.add_parser(
        "sweep-maps",
        help="heat maps of a sweep's metrics over two axes, with the eigenvalue stability boundary",
        description="Draw each metric of the sweep table in DIR over two axes (PNG, one per metric) with the "
                    "eigenvalue stability boundary, and summarise where simulation and eigenvalues disagree "
                    "(DIR/maps/disagreement.md).",
    )
    parser.add_argument("spec", type=Path, help="the sweep file (.toml) the table was run from")
    parser.add_argument("--dest", type=Path, required=True, help="the sweep's output folder (holds sweep.csv)")
    parser.add_argument("--axes", type=_names, metavar="AXIS1,AXIS2",
                        help="two axes: axis names of the file, columns (observer.g_o), ratios (observer.Jn/plant.J), "
                             "or gain, Jn/J (default: the file's first two axes)")
    parser.add_argument("--metrics", type=_names, metavar="M1,M2,...",
                        help="metric columns to draw (default: the error, divergence and fast-radius metrics)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Write the maps; print one line per file."""
    from ..sweep.maps import write_sweep_maps

    written = write_sweep_maps(args.spec, args.dest, args.axes, args.metrics, log=lambda p: print(p, flush=True))
    print(written[-1])  # disagreement.md
    return 0
