"""``hpdob-fmu build --dest DIR [--flavour F]``: build the five FMUs of a flavour (:mod:`hpdob_fmu.fmus.flavours`).

``--native [--fmi-version 3] [--clocked]``, the spellings from before ``--flavour``, stay as
aliases of ``native2``, ``native3`` and ``native3-clocked``.  The flavour line goes to stderr:
stdout is the list of the FMUs built.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..core.errors import UsageError
from ..core.fmu_variables import FMU_NAMES, fmu_names
from ..core.ssv import read_ssv, starts_for_fmus
from . import inputs


def register(subparsers) -> None:
    """Add the ``build`` command."""
    parser = subparsers.add_parser(
        "build",
        help="build the FMUs (ConventionalDOb, HPDOb1, HPDOb2, ServoPlant, PDController)",
        description="Build the FMUs of one flavour: native C (FMI 2.0 or 3.0, Co-Simulation and Model Exchange "
        "in one FMU; no Python needed by the importer) or PythonFMU (FMI 2.0 Co-Simulation, the Python core "
        "inside). Each carries the results of its default experiment and validates in fmpy with no problem.",
    )
    from ..fmus.flavours import add_option

    parser.add_argument("--dest", type=Path, default=Path("fmus"), help="output folder (default: fmus)")
    parser.add_argument("names", nargs="*", metavar="NAME", help="FMUs to build (default: all)")
    add_option(parser)
    parser.add_argument("--native", action="store_true",
                        help="old spelling of --flavour native2 (with --fmi-version 3: native3; with --clocked: "
                        "native3-clocked)")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), default=None,
                        help="with --native: FMI version of the native FMUs (default: 2)")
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
    """Build and print the path of each FMU (the flavour line first, on stderr)."""
    from ..fmus.flavours import FMI_VERSION, build_here, choose  # loaded when the command runs: `--help` stays fast

    inputs.dest_folder("--dest", args.dest)
    fmu_names(args.names or None)  # unknown names refused before the flavour line
    starts = None
    if args.parameters is not None:
        starts = {name: {} for name in FMU_NAMES}
        for path in args.parameters:
            for name, values in starts_for_fmus(read_ssv(path), FMU_NAMES, str(path)).items():
                starts[name].update(values)

    flavour, line = choose(_flavour_asked(args))
    if flavour == "pythonfmu" and (args.cc is not None or args.platforms or args.all_platforms):
        raise UsageError("--cc, --platforms and --all-platforms apply to the native flavours only "
                         f"(the flavour is pythonfmu: {line.split('(', 1)[1].rstrip(')')})")
    print(line, file=sys.stderr, flush=True)
    platforms = None
    if flavour != "pythonfmu":
        from ..fmus.native.platforms import parse_platforms

        platforms = parse_platforms(args.platforms, args.all_platforms, FMI_VERSION[flavour])
    for path in build_here(flavour, args.dest, names=args.names, cc=args.cc, platforms=platforms, starts=starts):
        print(path)
    return 0


def _flavour_asked(args: argparse.Namespace):
    """The flavour the options ask for (``None``: the default), old spellings included."""
    old = args.native or args.fmi_version == 3 or args.clocked
    if args.flavour is not None:
        if old:
            raise UsageError(f"--flavour {args.flavour} says it all: leave out --native, --fmi-version and --clocked")
        return args.flavour
    if not args.native:
        if old:
            raise UsageError("--fmi-version 3 and --clocked apply to the native flavour only: add --native "
                             "(or give --flavour native3 / native3-clocked)")
        return None
    if args.clocked and args.fmi_version != 3:
        raise UsageError("--clocked needs --fmi-version 3 (the clocks are FMI 3.0's): or give --flavour native3-clocked")
    return "native3-clocked" if args.clocked else "native3" if args.fmi_version == 3 else "native2"
