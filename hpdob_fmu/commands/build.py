"""``hpdob-fmu build --dest DIR``: build the five FMUs (see :mod:`hpdob_fmu.build`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.errors import UsageError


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
    parser.add_argument("--native", action="store_true",
                        help="build the native flavour (C, no Python needed by the importer; see hpdob_fmu.native)")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                        help="FMI version of the native FMUs (default: 2)")
    parser.add_argument("--cc", default=None, metavar="CC",
                        help="C compiler of the native build: 'system' (cc), 'zig' (python -m ziglang cc) or a "
                        "command (default: system cc if present, else zig)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Build and print the path of each FMU."""
    if args.native:
        from ..native.fmu import build_native

        paths = build_native(args.dest, names=args.names or None, fmi_version=args.fmi_version, cc=args.cc)
    elif args.fmi_version != 2 or args.cc is not None:
        raise UsageError("--fmi-version 3 and --cc apply to the native flavour only: add --native")
    else:
        from ..build import build_all

        paths = build_all(args.dest, names=args.names or None)
    for path in paths:
        print(path)
    return 0
