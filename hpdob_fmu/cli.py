"""Command-line interface: ``hpdob-fmu <command> ...``.

Each command lives in its own module, which exposes ``register(subparsers)``; this module only
collects them and turns :class:`~hpdob_fmu.core.errors.HpdobError` (and OS errors) into one clear
line on stderr and a non-zero exit, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Optional, Sequence

from .core.errors import HpdobError
from .core.formatting import printable

# One list of command modules; each defines register(subparsers) -> None.
COMMAND_MODULES = (
    "hpdob_fmu.commands.analyze",
    "hpdob_fmu.commands.build",
    "hpdob_fmu.commands.check",
    "hpdob_fmu.commands.cross_check",
    "hpdob_fmu.commands.estimate",
    "hpdob_fmu.commands.identify",
    "hpdob_fmu.commands.paper",
    "hpdob_fmu.commands.simulate",
    "hpdob_fmu.commands.sweep",
    "hpdob_fmu.commands.sweep_maps",
    "hpdob_fmu.commands.tune",
    "hpdob_fmu.commands.verify",
)

EXIT_ERROR = 1
EXIT_INTERRUPTED = 130


def make_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available command."""
    parser = argparse.ArgumentParser(
        prog="hpdob-fmu",
        description="Disturbance observers (DOb, HPDOb1, HPDOb2) as FMI 2.0 Co-Simulation FMUs.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"hpdob-fmu {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``hpdob-fmu`` console script; returns the exit code."""
    parser = make_parser()
    args = parser.parse_args(list(argv) if argv is not None else None)
    try:
        return int(args.run(args) or 0)
    except (HpdobError, OSError) as error:  # a message may quote a file: no raw bytes to the terminal
        print(f"hpdob-fmu {args.command}: error: {printable(error)}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print(f"hpdob-fmu {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
