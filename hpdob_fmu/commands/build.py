"""``hpdob-fmu build --dest DIR``: build the five FMUs (see :mod:`hpdob_fmu.build`)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    """Add the ``build`` command."""
    parser = subparsers.add_parser(
        "build",
        help="build the FMUs (ConventionalDOb, HPDOb1, HPDOb2, ServoPlant, PDController)",
        description="Build the FMI 2.0 Co-Simulation FMUs with PythonFMU and post-process them "
        "so that fmpy validate finds no problem.",
    )
    parser.add_argument("--dest", type=Path, default=Path("fmus"), help="output folder (default: fmus)")
    parser.add_argument("names", nargs="*", metavar="NAME", help="FMUs to build (default: all)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Build and print the path of each FMU."""
    from ..build import build_all

    for path in build_all(args.dest, names=args.names or None):
        print(path)
    return 0
