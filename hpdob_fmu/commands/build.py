"""``hpdob-fmu build --dest DIR``: build the five FMUs, PythonFMU (:mod:`hpdob_fmu.fmus.pythonfmu`) or native C
(:mod:`hpdob_fmu.fmus.native`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.errors import UsageError
from ..core.fmu_variables import FMU_NAMES
from ..core.ssv import read_ssv, starts_for_fmus
from . import inputs


def register(subparsers) -> None:
    """Add the ``build`` command."""
    parser = subparsers.add_parser(
        "build",
        help="build the FMUs (ConventionalDOb, HPDOb1, HPDOb2, ServoPlant, PDController)",
        description="Build the five Co-Simulation FMUs into --dest: by default the PythonFMU flavour (FMI 2.0, "
        "the Python core inside), with --native the C flavour (FMI 2.0 or, with --fmi-version 3, FMI 3.0; no Python "
        "needed by the importer). Each carries the results of its default experiment and validates in fmpy.",
    )
    parser.add_argument("--dest", type=Path, default=Path("fmus"), help="output folder (default: fmus)")
    parser.add_argument("names", nargs="*", metavar="NAME", help="FMUs to build (default: all)")
    parser.add_argument("--native", action="store_true",
                        help="build the native flavour (C, no Python needed by the importer; see hpdob_fmu.fmus.native)")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                        help="FMI version of the native FMUs (default: 2)")
    parser.add_argument("--cc", default=None, metavar="CC",
                        help="C compiler of the native build: 'system' (cc), 'zig' (python -m ziglang cc) or a "
                        "command (default: system cc if present, else zig)")
    parser.add_argument("--platforms", metavar="LIST",
                        help="native: also cross-compile with zig for these comma-separated platforms of "
                        "linux64, win64, darwin64, darwin-arm64, linux-arm64 (default: this machine only; "
                        "FMI 2.0 has no arm64 folders, see hpdob_fmu.fmus.native.platforms)")
    parser.add_argument("--all-platforms", action="store_true",
                        help="native: --platforms with every platform the FMI version has a folder for")
    parser.add_argument("--clocked", action="store_true",
                        help="native FMI 3.0: the observers and the controller with Event Mode and a periodic input "
                        "clock 'tick' of interval Ts (same names; the ServoPlant stays unclocked; see "
                        "fmu_src/native/fmi/README.md)")
    parser.add_argument("--parameters", type=Path, action="append", metavar="FILE.ssv",
                        help="SSP parameter values (e.g. from identify or tune) as the FMUs' start values: NAME sets "
                        "that parameter of every FMU that has it, FMU.NAME of that FMU only; repeated, a later file wins")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Build and print the path of each FMU."""
    from ..fmus.native.fmu import build_native  # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..fmus.native.platforms import parse_platforms
    from ..fmus.pythonfmu import build_all

    inputs.dest_folder("--dest", args.dest)
    starts = None
    if args.parameters is not None:
        starts = {name: {} for name in FMU_NAMES}
        for path in args.parameters:
            for name, values in starts_for_fmus(read_ssv(path), FMU_NAMES, str(path)).items():
                starts[name].update(values)
    if args.native:
        paths = build_native(args.dest, names=args.names or None, fmi_version=args.fmi_version, cc=args.cc,
                             targets=parse_platforms(args.platforms, args.all_platforms, args.fmi_version),
                             clocked=args.clocked, starts=starts)
    elif args.fmi_version != 2 or args.cc is not None or args.platforms or args.all_platforms or args.clocked:
        raise UsageError("--fmi-version 3, --cc, --platforms, --all-platforms and --clocked apply to the native "
                         "flavour only: add --native")
    else:
        paths = build_all(args.dest, names=args.names or None, starts=starts)
    for path in paths:
        print(path)
    return 0
