"""``hpdob-fmu analyze --dest DIR``: stability map, error/noise magnitudes and their numbers.

Writes ``stability_map.png``, ``error_magnitude.png``, ``noise_gain.png``, ``analysis.json`` and
``stability_boundary.csv`` (see :mod:`hpdob_fmu.analysis.report`).  Defaults are the paper's
section IV parameters; the real plant keeps ``J``, ``b`` while the nominal inertia ``Jn = ratio * J``
sweeps the map.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..core.parameters import DEFAULTS


def register(subparsers) -> None:
    """Add the ``analyze`` sub-command to ``subparsers``."""
    parser = subparsers.add_parser(
        "analyze",
        help="closed-loop stability map and observer transfer functions (PNG, JSON, CSV)",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--dest", type=Path, required=True, help="output directory (created if missing)")
    parser.add_argument("--J", type=float, default=DEFAULTS["J"], help="real inertia [kg.m2]")
    parser.add_argument("--b", type=float, default=DEFAULTS["b"], help="real viscous friction [N.m.s/rad]")
    parser.add_argument("--bn", type=float, default=DEFAULTS["bn"], help="nominal viscous friction [N.m.s/rad]")
    parser.add_argument("--Ts", type=float, default=DEFAULTS["Ts"], help="sampling period [s]")
    parser.add_argument("--Kp", type=float, default=DEFAULTS["Kp"], help="PD proportional gain [1/s2]")
    parser.add_argument("--Kd", type=float, default=DEFAULTS["Kd"], help="PD derivative gain [1/s]")
    parser.add_argument("--resolution", type=int, default=80, help="observer gains in the stability map (>= 4)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Write the report; print one line per stage (stderr) and per file (stdout)."""
    from ..analysis.report import AnalysisSetup, write_report

    setup = AnalysisSetup(J=args.J, b=args.b, bn=args.bn, Ts=args.Ts, Kp=args.Kp, Kd=args.Kd)

    def stage(line: str) -> None:  # the maps take 10-60 s: say what is being computed
        print(f"analyze: {line}", file=sys.stderr, flush=True)

    for path in write_report(args.dest, setup, args.resolution, log=stage):
        print(path)
    return 0
