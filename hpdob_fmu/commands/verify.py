"""``hpdob-fmu verify``: run the verification matrix of docs/design.md section 5 and print its table."""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

EXIT_FAILED = 1


def register(subparsers) -> None:
    """Add the ``verify`` command."""
    from ..verify import GROUPS

    parser = subparsers.add_parser(
        "verify",
        help="run the verification matrix (validate, replay, closed loops, isolation, oracles)",
        description="Build the FMUs (unless --fmu-dir is given) and run the tool-independent "
        "verification matrix of docs/design.md section 5 through fmpy, libcosim and ecos; print one row per "
        "check and exit non-zero if any check fails.",
    )
    parser.add_argument("--fmu-dir", type=Path,
                        help="verify the FMUs in this folder (default: build them into a temporary one)")
    parser.add_argument("--stop-time", type=float,
                        help="closed-loop duration and replay length in s (default: 0.25 with --quick, else 1)")
    parser.add_argument("--quick", action="store_true",
                        help="one configuration per observer FMU, offline isolation (links the installed fmpy)")
    parser.add_argument("--isolated", choices=("pip", "link"),
                        help="how item 5 gets fmpy into its fresh venv: pip install (default) or link the installed "
                        "one (default with --quick)")
    parser.add_argument("--skip-isolated", action="store_true", help="skip item 5 (e.g. offline, without --quick)")
    parser.add_argument("--checks", nargs="+", choices=GROUPS, default=list(GROUPS), metavar="GROUP",
                        help=f"run only these groups ({', '.join(GROUPS)}; default: all)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Build or find the FMUs, run the matrix, print the table; 1 if a check failed."""
    from ..verify import failed, format_table, run_matrix

    started = time.perf_counter()

    def progress(group: str) -> None:
        print(f"hpdob-fmu verify: [{time.perf_counter() - started:5.1f} s] {group} ...", file=sys.stderr, flush=True)

    isolated = "skip" if args.skip_isolated else args.isolated
    with tempfile.TemporaryDirectory(prefix="hpdob-verify-fmus-") as tmp:
        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            from ..build import build_all

            fmu_dir = Path(tmp)
            build_all(fmu_dir)
            print(f"hpdob-fmu verify: built the FMUs into {fmu_dir}", file=sys.stderr)
        rows = run_matrix(fmu_dir, stop_time=args.stop_time, quick=args.quick, isolated=isolated,
                          groups=args.checks, progress=progress)
    print(format_table(rows))
    print(f"({time.perf_counter() - started:.1f} s)")
    return EXIT_FAILED if failed(rows) else 0
