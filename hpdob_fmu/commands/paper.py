"""``hpdob-fmu paper --dest DIR``: the paper's simulations through the FMUs, with figures and report.

Builds the FMUs (or takes ``--fmu-dir``), runs the seven configurations of section IV (and the five
observer runs again with the sensor model on) through the co-simulation master, and writes
``report.md``, ``metrics.json``, ``scenario.json``, the figures and every run's CSV into ``DIR``
(see :mod:`hpdob_fmu.paper`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..loop.configurations import STOP_TIME
from ..paper import BACKEND_ALIASES, BACKENDS
from . import inputs


def register(subparsers) -> None:
    """Add the ``paper`` command."""
    parser = subparsers.add_parser(
        "paper",
        help="reproduce the paper's simulations (Figs. 1-4) through the FMUs: figures, metrics, report",
        description="Run the paper's seven configurations (and the five observer runs with the sensor model "
                    "on) through the FMUs and the co-simulation master; write report.md, metrics.json, "
                    "scenario.json, the figures and every run's CSV into --dest.",
    )
    parser.add_argument("--dest", type=Path, required=True, help="output folder (created if missing)")
    parser.add_argument("--fmu-dir", type=Path, help="take the FMUs from this folder instead of building them into DIR/fmus")
    from ..fmus.flavours import FLAVOURS, add_option

    add_option(parser, choices=FLAVOURS, what="flavour of the FMUs built into DIR/fmus for the scenario (the plane runs on native2)")
    parser.add_argument("--stop-time", type=inputs.positive, default=STOP_TIME,
                        help=f"simulated time of every run in s (default: {STOP_TIME:g})")
    parser.add_argument("--backend", choices=BACKENDS + tuple(BACKEND_ALIASES), default="fmu",
                        help="fmu: FMUs + master, checked against the monolithic loop (default); "
                             "monolithic: the monolithic loop only (the same numbers, faster; 'reference' is its "
                             "former name)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar of each co-simulation run (default: when stderr is a terminal)")
    parser.add_argument("--plane", action=argparse.BooleanOptionalAction, default=True,
                        help="also co-simulate each observer over the (gain, Jn/J) plane on the native FMUs "
                             "(built if needed; skipped without a C compiler) for the report's plane figure "
                             "(default: on, with --backend fmu)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the pipeline; print one line per run and the report's location."""
    from ..paper import make_paper  # loaded when the command runs: `hpdob-fmu --help` stays fast

    inputs.dest_folder("--dest", args.dest)
    inputs.existing_folder("--fmu-dir", args.fmu_dir, f"build the FMUs with `hpdob-fmu build --dest {args.fmu_dir}`, "
                           "or leave out --fmu-dir to build them into the destination")
    progress = sys.stderr.isatty() if args.progress is None else args.progress

    def log(line: str) -> None:
        print(line, flush=True)

    out = make_paper(args.dest, stop_time=args.stop_time, fmu_dir=args.fmu_dir, backend=args.backend,
                     progress=progress, log=log, plane=args.plane, flavour=args.flavour)
    print(f"report: {out.report} ({len(out.files)} files in {args.dest}, {out.seconds:.0f} s)")
    return 0
