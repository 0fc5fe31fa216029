"""Command-line interface: ``hpdob-fmu <command> ...``.

Each command lives in its own module, which exposes ``register(subparsers)``; this module only
collects them and turns every error into one line on stderr and a non-zero exit, without a
traceback: a bad option value exits with 2 (:class:`~hpdob_fmu.commands.inputs.OneLineParser`),
:class:`~hpdob_fmu.core.errors.HpdobError` and OS errors with 1 (an option refused against the run's
inputs, :class:`~hpdob_fmu.commands.inputs.OptionError`, with 2), Ctrl-C with 130 (naming the files
already complete), and any other exception, a bug, with 1 and the line saying where the full
report (the traceback) was written (:func:`crash_report`).
"""

from __future__ import annotations

import datetime
import importlib
import os
import signal
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Optional, Sequence

from . import __version__
from .commands.inputs import OneLineParser, complete_unannounced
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
CRASH_DIR_VARIABLE = "HPDOB_FMU_CRASH_DIR"
"""Environment variable naming the folder of the crash reports (default: the temporary folder)."""


def make_parser() -> OneLineParser:
    """Build the argument parser with every available command."""
    parser = OneLineParser(
        prog="hpdob-fmu",
        description="Disturbance observers (DOb, HPDOb1, HPDOb2) as FMI 2.0 and 3.0 Co-Simulation FMUs (PythonFMU or "
        "native C), a co-simulation master on fmpy, sweeps, checks and offline estimation.",
    )

    parser.add_argument("--version", action="version", version=f"hpdob-fmu {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def crash_report(command: str, argv: Sequence[str]) -> Path:
    """Write the current exception's traceback, the command line and the versions to a new file."""
    folder = Path(os.environ.get(CRASH_DIR_VARIABLE) or tempfile.gettempdir())
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    fd, name = tempfile.mkstemp(prefix=f"hpdob-fmu-{command}-{stamp}-", suffix=".log", dir=folder)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(f"hpdob-fmu {__version__}, Python {sys.version.split()[0]}, {sys.platform}\n")
        f.write(f"command line: hpdob-fmu {' '.join(argv)}\n\n")
        f.write(traceback.format_exc())
    return Path(name)


def one_line(text: str) -> str:
    """``text`` on one line: its lines joined by ``'; '``."""
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


def _interrupted(own: bool) -> int:
    """130.  For the process's own command line the process ends here, its streams flushed: every
    ``finally`` block has run, and a library that handles SIGINT itself (pyarrow's reader) may raise it
    again during the interpreter's shutdown, which then ended the process as killed by the signal
    (status -2) after the message."""
    if own:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        os._exit(EXIT_INTERRUPTED)
    return EXIT_INTERRUPTED


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``hpdob-fmu`` console script; returns the exit code."""
    own = argv is None  # this process's command line (not a call from Python code)
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = make_parser().parse_args(argv)
    except KeyboardInterrupt:  # while the commands' modules are imported
        print("hpdob-fmu: interrupted", file=sys.stderr)
        return _interrupted(own)
    complete_unannounced()  # files noted by an earlier command in this process
    try:
        return int(args.run(args) or 0)
    except (HpdobError, OSError) as error:  # a message may quote a file: no raw bytes to the terminal
        print(f"hpdob-fmu {args.command}: error: {one_line(printable(error))}", file=sys.stderr)
        return getattr(error, "exit_status", EXIT_ERROR)  # 2 for an option refused against the inputs
    except KeyboardInterrupt:
        done = complete_unannounced()
        kept = f"; complete before it: {', '.join(map(str, done))}" if done else ""
        print(f"hpdob-fmu {args.command}: interrupted{kept}", file=sys.stderr)
        return _interrupted(own)
    except Exception as error:  # a bug: one line, the traceback in a file
        try:
            where = f"full report in {crash_report(args.command, argv)}"
        except OSError as report_error:
            where = f"the report could not be written: {report_error}"
        print(f"hpdob-fmu {args.command}: internal error: {type(error).__name__}: {one_line(printable(error))} ({where}; "
              "please report it)", file=sys.stderr)
        return EXIT_ERROR
