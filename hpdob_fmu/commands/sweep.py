"""``hpdob-fmu sweep SPEC --dest DIR``: co-simulate every cell of a sweep file into a result table."""

from __future__ import annotations

import argparse
from pathlib import Path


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
                        help="run on the Dask distributed cluster at this scheduler address instead")
    parser.add_argument("--fmu-dir", type=Path, help="take the FMUs from this folder (default: build into DIR/fmus)")
    from ..fmus.flavours import FLAVOURS, add_option

    add_option(parser, choices=FLAVOURS, what="flavour of the FMUs built into DIR/fmus when no --fmu-dir is given")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar (default: when stderr is a terminal)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep; print the counts by status and where the table is."""
    from ..sweep.driver import run_sweep

    out = run_sweep(args.spec, args.dest, workers=args.workers, scheduler=args.scheduler, fmu_dir=args.fmu_dir,
                    progress=args.progress, log=lambda line: print(line, flush=True), flavour=args.flavour)
    counts = ", ".join(f"{n} {status}" for status, n in sorted(out.statuses.items())) or "nothing run"
    print(f"{out.cells} cells ({out.skipped} skipped, {counts}; {out.executor}, {out.flavour or '-'} FMUs, "
          f"{out.seconds:.1f} s) -> {out.csv}, {out.parquet}")
    return 0
