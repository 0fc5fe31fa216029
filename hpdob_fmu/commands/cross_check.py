"""``hpdob-fmu cross-check --dest DIR``: the FMUs in the FMI cross-check layout (see
:mod:`hpdob_fmu.verification.cross_check`)."""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from . import inputs


def register(subparsers) -> None:
    """Add the ``cross-check`` command."""
    parser = subparsers.add_parser(
        "cross-check",
        help="write the FMUs with _in.csv, _ref.csv, _ref.opt and a ReadMe in the FMI cross-check layout",
        description="Write fmus/<FMI version>/cs/<platform>/hpdob-fmu/<version>/<Model>/ folders below DEST, "
        "following the FMI cross-check rules (FMI 1.0/2.0 only, at most 10 reference variables, files under 1 MB).",
    )
    parser.add_argument("--dest", type=Path, required=True, help="root of the bundle (its fmus/ folder is written)")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--fmu-dir", type=Path, help="take the five FMUs from this folder (default: build them)")
    from ..fmus.flavours import add_option

    add_option(source, choices=("pythonfmu", "native2"), what="flavour to build when no --fmu-dir is given (FMI 2.0: "
               "the cross-check rules know no FMI 3.0; native2 needs no Python on the importing side, as the rules ask)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Write the bundle and print each model folder."""
    from ..fmus.flavours import build, choose  # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..verification.cross_check import check_fmus, write_bundle

    inputs.dest_folder("--dest", args.dest)
    inputs.existing_folder("--fmu-dir", args.fmu_dir)

    def stage(line: str) -> None:  # building and running the FMUs takes tens of seconds
        print(f"hpdob-fmu cross-check: {line}", file=sys.stderr, flush=True)

    if args.fmu_dir is not None:
        check_fmus(args.fmu_dir)  # a renamed FMU refused before the first stage line
        stage(f"writing the bundle from the FMUs in {args.fmu_dir} (each run on its default experiment) ...")
        folders = write_bundle(args.fmu_dir, args.dest)
    else:
        flavour, line = choose(args.flavour)
        print(line, file=sys.stderr, flush=True)  # stdout is the list of the model folders
        with tempfile.TemporaryDirectory(prefix="hpdob_fmu_cross_check_") as tmp:
            stage(f"building the {flavour} FMUs ...")
            fmus = build(flavour, Path(tmp))
            stage("writing the bundle (each FMU run on its default experiment) ...")
            folders = write_bundle(fmus, args.dest)
    for folder in folders:
        print(folder)
    return 0
