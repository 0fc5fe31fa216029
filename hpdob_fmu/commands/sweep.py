"""``hpdob-fmu sweep SPEC --dest DIR``: co-simulate every cell of a sweep file into a result table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_FAILED = 1
"""The exit status of a sweep with failed cells (as of any failed run)."""


def register(subparsers) -> None:
    """Add the ``sweep`` command."""
    parser = subparsers.add_parser(
        "sweep",
        help="co-simulate a grid (and random samples) of parameters: one table row per cell",
        description="Run every cell of a sweep file (TOML: system, stop time, axes) through the FMUs, on a "
                    "local process pool or a Dask cluster; write DIR/sweep.csv as cells finish (a second run "
                    "skips the cells it has) and DIR/sweep.parquet at the end.",
    )
    parser.add_argument("spec", type=Path, help="sweep file (.toml)")
    parser.add_argument("--dest", type=Path, required=True, help="output folder (created if missing)")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: the core count; 0: serially in this process)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask distributed cluster at this scheduler address (or scheduler "
                             "file) instead; the workers need only this package, the FMUs are sent to them "
                             "(needs the extra: pip install 'hpdob-fmu[dask]')")
    parser.add_argument("--fmu-dir", type=Path, help="take the FMUs from this folder (default: build into DIR/fmus)")
    from ..fmus.flavours import FLAVOURS, add_option

    add_option(parser, choices=FLAVOURS, what="flavour of the FMUs built into DIR/fmus when no --fmu-dir is given")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar (default: when stderr is a terminal)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep; print the counts by status and where the table is.  Diverged and refused
    cells are results; cells that failed are errors: their count and distinct reasons go to
    stderr and the exit status is 1 (the table keeps what completed; the same command runs the rest)."""
    from ..sweep.driver import run_sweep  # loaded when the command runs: `hpdob-fmu --help` stays fast

    out = run_sweep(args.spec, args.dest, workers=args.workers, scheduler=args.scheduler, fmu_dir=args.fmu_dir,
                    progress=args.progress, log=lambda line: print(line, flush=True), flavour=args.flavour)
    counts = ", ".join(f"{n} {status}" for status, n in sorted(out.statuses.items())) or "nothing run"
    print(f"{out.cells} cells ({out.skipped} skipped, {counts}; {out.executor}, {out.flavour or '-'} FMUs, "
          f"{out.seconds:.1f} s) -> {out.csv}, {out.parquet}")
    if not out.failures:
        return 0
    print(f"hpdob-fmu sweep: error: {out.failure_summary()}", file=sys.stderr)
    return EXIT_FAILED
