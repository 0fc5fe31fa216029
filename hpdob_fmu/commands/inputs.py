"""The one validation layer of the command line's inputs, applied before anything runs.

Option values are checked as argparse parses them (``type=`` of each option): a bad one ends the
command with exit status 2 and one line naming the option, the value and what was expected
(:class:`OneLineParser`); a value that can only be checked against the run's inputs (a component
of the system and its FMU) is refused the same way, with exit status 2, by :class:`OptionError`.  Paths are checked when the command starts, before any work, by
:func:`input_file`, :func:`output_file` and :func:`dest_folder`; their errors are
:class:`~hpdob_fmu.core.errors.UsageError` (exit status 1, as for every failed run).

The rules, written once here and listed in docs/reliability.md:

- numbers are finite; times and intervals > 0; counts integers in their range; the FMU
  parameters' bounds are those of :mod:`hpdob_fmu.core.parameters`;
- Booleans have one spelling, :data:`~hpdob_fmu.core.parameters.BOOLEAN_TEXTS`, read by
  :func:`~hpdob_fmu.core.parameters.parse_text` wherever a Boolean comes as text (``--start-values``,
  SSP files);
- an input file exists, is a file (not a folder) and has the right format (a zip that is not an
  FMU or an SSP package says so);
- an output file lies in an existing folder, has a known extension and is none of the run's
  inputs; a ``--dest`` is a folder or does not exist yet.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import zipfile
from pathlib import Path
from typing import Callable, Iterable, List, Optional, Tuple

from ..atomic import take_completed
from ..core.errors import UsageError
from ..core.interfaces import INTERFACES
from ..core.parameters import BOUNDS, bound_text, check


class OptionError(UsageError):
    """An option whose value can only be checked against the run's inputs (a component of the system, its
    FMU): refused, like a bad value at parsing, with exit status :attr:`exit_status` (usage)."""

    exit_status = 2

    def __init__(self, option: str, value: str, why: str) -> None:
        super().__init__(f"argument {option}: {value}: {why}")


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: the command, the option, the value, the rule."""

    def error(self, message: str):  # argparse's own prints the usage first: two lines and more
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def finite(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number")
    return value


def positive(text: str) -> float:
    """A finite number > 0 (times, intervals, tolerances)."""
    value = finite(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def nonnegative(text: str) -> float:
    """A finite number >= 0."""
    value = finite(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


def fraction(text: str) -> float:
    """A number in ``[0, 1)``."""
    value = finite(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must satisfy 0 <= value < 1")
    return value


def tolerance(text: str) -> float:
    """A relative tolerance: a number in ``(0, 1)``."""
    value = finite(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must satisfy 0 < value < 1")
    return value


def interface_choice(text: str) -> Tuple[str, str]:
    """``COMPONENT=me`` (or ``=cs``) -> ``("COMPONENT", "me")``."""
    name, equals, interface = text.partition("=")
    if not equals or not name or interface not in INTERFACES:
        raise argparse.ArgumentTypeError(f"{text!r} must be COMPONENT=INTERFACE, INTERFACE one of {', '.join(INTERFACES)}")
    return name, interface


def parameter(name: str) -> Callable[[str], float]:
    """A Real FMU parameter ``name`` inside its declared bound (:data:`~hpdob_fmu.core.parameters.BOUNDS`)."""
    def convert(text: str) -> float:
        value = finite(text)
        if name in BOUNDS:
            try:
                check(name, value)
            except ValueError:
                raise argparse.ArgumentTypeError(f"{text!r} must be {bound_text(name)}") from None
        return value

    return convert


class OrderedPair(argparse.Action):
    """Two numbers ``MIN MAX`` with ``MIN <= MAX``."""

    def __call__(self, parser, namespace, values, option_string=None):
        low, high = values
        if not low <= high:
            parser.error(f"argument {option_string}: {low!r} {high!r} must satisfy MIN <= MAX")
        setattr(namespace, self.dest, (low, high))


def count(low: int, high: Optional[int] = None) -> Callable[[str], int]:
    """An integer in ``[low, high]``."""

    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text!r} must be >= {low}" + (f" and <= {high}" if high else ""))
        return value

    return convert


# -- files ------------------------------------------------------------------------------------------

def add_log_columns(parser) -> None:
    """The options that map a recorded log's columns (``estimate``, ``identify``): which column holds
    time, ``q``, ``qd`` and ``u``, unit factors, a velocity from ``q``, and whether ``u`` is shifted."""
    for key, meaning in (("time", "time [s]"), ("q", "position [rad]"), ("qd", "velocity [rad/s]"),
                         ("u", "torque [N.m]")):
        parser.add_argument(f"--{key}", dest=f"column_{key}", metavar="COLUMN",
                            help=f"column of the {meaning}: name, 0-based index or VARIABLE:INDEX (default: {key})")
    parser.add_argument("--columns", nargs="+", default=[], metavar="KEY=NAME",
                        help="the columns as a list, KEY one of time, q, qd, u (--time etc. take precedence)")
    parser.add_argument("--scale", nargs="+", default=[], metavar="KEY=FACTOR",
                        help="unit factors applied as read, e.g. q=<rad per count> u=<torque constant> (default: 1)")
    parser.add_argument("--qd-from-q", action="store_true",
                        help="no velocity column: qd(k) = (q(k) - q(k-1))/Ts (backward difference)")
    parser.add_argument("--u-is-applied", action="store_true",
                        help="the u column is the torque applied over the step ending at its row (no shift)")


ZIP_MEMBERS = {".fmu": ("modelDescription.xml", "an FMU"), ".ssp": ("SystemStructure.ssd", "an SSP package")}
"""What a zip of each kind must hold, and what the kind is called in messages."""
PLOT_EXTENSIONS = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp")
"""The figure files a ``--plot`` may name: those :func:`hpdob_fmu.plotting.plot_result` writes (matplotlib's
Agg, PDF, SVG and PS backends).  Here, not in :mod:`hpdob_fmu.plotting`, which loads matplotlib: the
commands read it when they register their options, and ``hpdob-fmu --help`` does not load matplotlib."""


def input_file(option: str, path: Path, suffixes: Optional[Iterable[str]] = None) -> Path:
    """``path`` if it is an existing file (of one of ``suffixes``; an .fmu or .ssp a real one)."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder, not a file")
    if not path.exists():
        raise UsageError(f"{option} {path}: no such file")
    if suffixes is not None and path.suffix.lower() not in tuple(suffixes):
        raise UsageError(f"{option} {path}: unknown extension {path.suffix or '(none)'!r}: expected "
                         f"{', '.join(suffixes)}")
    member = ZIP_MEMBERS.get(path.suffix.lower())
    if member is not None and path.is_file():
        name, kind = member
        if not zipfile.is_zipfile(path):
            raise UsageError(f"{option} {path}: not {kind}: not a zip file")
        with zipfile.ZipFile(path) as archive:
            if name not in archive.namelist():
                raise UsageError(f"{option} {path}: a zip file but not {kind}: it has no {name}")
    return path


def output_file(option: str, path: Path, suffixes: Iterable[str], inputs: Iterable[Path] = ()) -> Path:
    """``path`` if its folder exists, its extension is one of ``suffixes`` and it is none of ``inputs``."""
    path = Path(path)
    suffixes = tuple(suffixes)
    if path.suffix.lower() not in suffixes and not _is_device(path):
        raise UsageError(f"{option} {path}: unknown extension {path.suffix or '(none)'!r}: expected "
                         f"{', '.join(suffixes)}")
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder; give a file name")
    folder = path.resolve().parent
    if not folder.is_dir():
        raise UsageError(f"{option} {path}: the folder {folder} does not exist or is not a folder")
    for given in inputs:
        if given is not None and same_file(path, Path(given)):
            raise UsageError(f"{option} {path}: is an input of this run ({given}); it would be overwritten")
    return path


def existing_folder(option: str, path: Optional[Path], hint: str = "") -> Optional[Path]:
    """``path`` if it is None or an existing folder (a folder to read from, e.g. ``--fmu-dir``); ``hint``
    follows the message when there is no such folder (how to make it)."""
    if path is not None and not Path(path).is_dir():
        raise UsageError(f"{option} {path}: " + ("is a file, not a folder" if Path(path).exists() else
                                                  "no such folder" + (f"; {hint}" if hint else "")))
    return path


def dest_folder(option: str, path: Path) -> Path:
    """``path`` if it is a folder or does not exist yet (it will be created), before any work."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {path}: is a file, not a folder")
    for parent in path.resolve().parents:
        if parent.exists():
            if not parent.is_dir():
                raise UsageError(f"{option} {path}: {parent} is a file, not a folder")
            break
    return path


def _is_device(path: Path) -> bool:
    return path.exists() and not path.is_file() and not path.is_dir()


def same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` both exist and are one file."""
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


# -- results that a late Ctrl-C must not hide -------------------------------------------------------

_announced: List[Path] = []


def announced(path: Path) -> Path:
    """Note that the command has itself told where the file ``path`` is (not said again after Ctrl-C)."""
    _announced.append(Path(path))
    return Path(path)


def complete_unannounced() -> List[Path]:
    """The files completed since the last call that the command has not named (and forget both lists)."""
    files = [p for p in take_completed() if p not in _announced]
    _announced.clear()
    return files


def say(command: str, line: str) -> None:
    """One line on stderr, prefixed by the command."""
    print(f"hpdob-fmu {command}: {line}", file=sys.stderr)
