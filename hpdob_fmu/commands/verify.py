"""``hpdob-fmu verify``: run the verification matrix of docs/design.md section 5 and print its table."""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from ..core.errors import UsageError
from ..verification.groups import GROUPS
from . import inputs

EXIT_FAILED = 1


def register(subparsers) -> None:
    """Add the ``verify`` command."""
    parser = subparsers.add_parser(
        "verify",
        help="run the verification matrix (validate, replay, closed loops, isolation, oracles)",
        description="Build the FMUs of every flavour (PythonFMU FMI 2.0, native FMI 2.0 and 3.0; unless "
        "--fmu-dir is given) and run the tool-independent verification matrix of docs/design.md section 5 on "
        "each through fmpy, libcosim and ecos; print one row per check and flavour and exit non-zero if any check "
        "fails.",
    )
    parser.add_argument("--fmu-dir", type=Path, action="append", default=[],
                        help="verify the FMUs in this folder; repeat it for several flavours (the flavour of each "
                        "folder is read from its FMUs; default: build every flavour into a temporary folder)")
    parser.add_argument("--flavour", metavar="LIST",
                        help="comma-separated flavours to verify: pythonfmu, native2 (FMI 2.0, C), native3 (FMI 3.0, "
                        "C), or all; native3-clocked (FMI 3.0 clocks: validate and the clocked master's rows) only "
                        "by name; those not given by --fmu-dir are built (default: every unclocked flavour that can "
                        "be built here, or only the --fmu-dir folders)")
    parser.add_argument("--stop-time", type=inputs.positive,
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
    """Build or find the FMUs of every flavour, run the matrix, print the table; 1 if a check failed."""
    from ..fmus import flavours  # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..verification.matrix import FAIL, SKIPPED, failed, format_table, run_flavours

    started = time.perf_counter()

    def progress(group: str) -> None:
        print(f"hpdob-fmu verify: [{time.perf_counter() - started:5.1f} s] {group} ...", file=sys.stderr, flush=True)

    for folder in args.fmu_dir:
        inputs.existing_folder("--fmu-dir", folder)
    isolated = "skip" if args.skip_isolated else args.isolated
    given = flavours.labelled_dirs(args.fmu_dir)
    asked = flavours.parse(args.flavour) if args.flavour else None
    wanted = asked or (list(given) if given else list(flavours.FLAVOURS))
    with tempfile.TemporaryDirectory(prefix="hpdob-verify-fmus-") as tmp:
        dirs, unbuilt = {}, {}
        for flavour in wanted:
            if flavour in given:
                dirs[flavour] = given[flavour]
                continue
            progress(f"building the {flavour} FMUs")
            try:
                dirs[flavour] = flavours.build(flavour, Path(tmp) / flavour)
            except UsageError as error:  # looked for: skipped; asked for: failed
                unbuilt[flavour] = (FAIL if asked else SKIPPED, str(error))
        rows = run_flavours(dirs, unbuilt, stop_time=args.stop_time, quick=args.quick, isolated=isolated,
                            groups=args.checks, progress=progress)
    print(format_table(rows))
    print(f"({time.perf_counter() - started:.1f} s)")
    return EXIT_FAILED if failed(rows) else 0
