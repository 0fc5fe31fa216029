"""``hpdob-fmu check X.fmu [...]``: run each FMU on its embedded input and compare with its embedded result
(see :mod:`hpdob_fmu.verification.embedded`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.formatting import printable
from ..verification.embedded import IMPORTERS


def register(subparsers) -> None:
    """Add the ``check`` command."""
    parser = subparsers.add_parser(
        "check",
        help="check FMUs against the reference results they carry (extra/org.fmi-standard.fmi-ls-ref)",
        description="Validate each FMU's model description, run its default experiment on its embedded input "
        "in fmpy (and in libcosim or ecos with --importer) and compare every output with its embedded result "
        "under the FMI cross-check band. Exit 0 only if every output of every FMU lies inside the band.",
    )
    parser.add_argument("fmus", nargs="+", type=Path, metavar="FMU", help="FMU files to check")
    parser.add_argument("--importer", action="append", choices=IMPORTERS, default=[],
                        help="also run in this importer (repeatable): libcosim (FMI 2.0) or ecos (FMI 2.0 and 3.0); "
                        "fmpy always runs")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Print one line per output and importer (worst deviation, samples outside the band); 1 if any fails."""
    from ..verification.embedded import check_fmu, validation_problems

    failed = False
    for fmu in args.fmus:
        try:
            if not fmu.is_file():
                raise FileNotFoundError("no such file")
            runs = check_fmu(fmu, args.importer)
            problems = validation_problems(fmu)
        except Exception as error:  # one clear line per unusable FMU (damaged, foreign, unloadable), no traceback
            text = printable(error)  # most messages start with the file's name: do not repeat it
            print(f"{fmu}: error: {text[len(f'{fmu}: '):] if text.startswith(f'{fmu}: ') else text}", flush=True)
            failed = True
            continue
        print(f"{fmu}: model description: " + ("valid" if not problems else "INVALID: " + "; ".join(problems)))
        failed = failed or bool(problems)
        for outcome in runs:
            if outcome.skipped:
                print(f"{fmu} [{outcome.importer}]: skipped: {outcome.skipped}")
                continue
            if outcome.short:
                print(f"{fmu} [{outcome.importer}]: FAIL: {outcome.short}")
            for row in outcome.rows:
                print(f"{fmu} [{outcome.importer}] {row.line()}")
            failed = failed or not outcome.ok
    return 1 if failed else 0
