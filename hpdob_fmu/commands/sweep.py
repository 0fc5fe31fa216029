"""``hpdob-fmu sweep SPEC --dest DIR``: co-simulate every cell of a sweep file into a result table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import inputs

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
    parser.add_argument("--workers", type=inputs.count(0), default=None,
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
    parser.add_argument("--max-cells", type=inputs.count(1), default=None, metavar="N",
                        help="refuse a sweep of more cells than this, before anything is made (default: 1000000)")
    parser.add_argument("--new-table", action="store_true",
                        help="if DIR holds the table of another sweep file (or of other FMUs), rename it to "
                        "sweep.old<N>.csv and start a new one (default: refuse)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep; print the counts by status and where the table is.  Diverged and refused
    cells are results; cells that failed are errors: their count and distinct reasons go to
    stderr and the exit status is 1 (the table keeps what completed; the same command runs the rest)."""
    from ..sweep import table  # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..sweep.driver import run_sweep
    from ..sweep.spec import MAX_CELLS

    inputs.input_file("SPEC", args.spec, (".toml",))
    inputs.dest_folder("--dest", args.dest)
    inputs.existing_folder("--fmu-dir", args.fmu_dir)
    try:
        out = run_sweep(args.spec, args.dest, workers=args.workers, scheduler=args.scheduler, fmu_dir=args.fmu_dir,
                        progress=args.progress, log=lambda line: print(line, flush=True),
                        max_cells=args.max_cells or MAX_CELLS, new_table=args.new_table, flavour=args.flavour)
    except KeyboardInterrupt:  # every finished cell is a row of the table: say so
        csv_path = args.dest / table.CSV_NAME
        if csv_path.is_file():
            inputs.say("sweep", f"{len(table.done_ids(csv_path))} finished cells are rows of "
                       f"{inputs.announced(csv_path)}: the same command resumes the sweep")
        raise
    counts = ", ".join(f"{n} {status}" for status, n in sorted(out.statuses.items())) or "nothing run"
    print(f"{out.cells} cells ({out.skipped} skipped, {counts}; {out.executor}, {out.flavour or '-'} FMUs, "
          f"{out.seconds:.1f} s) -> {out.csv}, {out.parquet}")
    if not out.failures:
        return 0
    print(f"hpdob-fmu sweep: error: {out.failure_summary()}", file=sys.stderr)
    return EXIT_FAILED
