"""``hpdob-fmu estimate LOG.csv --observer dob|hpdob1|hpdob2``: run an observer over a recorded log.

Reads the columns ``time, q, qd, u`` (see :mod:`hpdob_fmu.logs`), runs the vectorised observer
(:mod:`hpdob_fmu.offline`) chunk by chunk in bounded memory and writes ``time, tau_hat`` (and
``tau_hat_p, delta_hat`` for an HPDOb) to the output CSV.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..core.errors import ParameterError
from ..core.parameters import DEFAULTS

OBSERVERS = {"dob": 0, "hpdob1": 1, "hpdob2": 2}

EPILOG = """\
The torque column u is, by default, the torque commanded at each sample and held until the next
one, so the observer's input at sample k is u of row k-1 (docs/design.md section 2).  With --u-is-applied
the column already is the torque applied over the interval ending at its row, used unshifted:
that is plant.u_applied in a co-simulation result (hpdob-fmu simulate), e.g.

  hpdob-fmu estimate closed_loop_out.csv --observer hpdob2 \\
      --columns q=plant.q qd=plant.qd u=plant.u_applied --u-is-applied --output-file est.csv

(controller.u in such a result is shifted too under Gauss-Seidel but not under Jacobi: prefer
plant.u_applied).  The time column must be uniform (t_0 + k Ts within --time-tolerance Ts);
Ts defaults to its spacing.  Row k of the output holds tau_hat(k), the estimate after sample k.
"""


def register(subparsers) -> None:
    """Add the ``estimate`` command."""
    from ..logs import DEFAULT_CHUNK_ROWS, TIME_TOLERANCE

    parser = subparsers.add_parser(
        "estimate",
        help="run a DOb/HPDOb over a recorded servo log (CSV: time, q, qd, u)",
        description="Run the conventional DOb or an HPDOb over a recorded servo log and write its "
        "disturbance estimate to a CSV file.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("log", type=Path, metavar="LOG.csv", help="recorded log with a header line")
    parser.add_argument("--observer", choices=tuple(OBSERVERS),
                        help="dob (conventional), hpdob1 (eq. 18), hpdob2 (eq. 19, corrected)")
    parser.add_argument("--order", type=int,
                        help="order N of the disturbance-change model, instead of --observer (0 = DOb)")
    parser.add_argument("--Jn", type=float, default=DEFAULTS["Jn"],
                        help="nominal inertia [kg.m2] (default: %(default)s)")
    parser.add_argument("--bn", type=float, default=DEFAULTS["bn"],
                        help="nominal viscous friction [N.m.s/rad] (default: %(default)s)")
    parser.add_argument("--Ts", type=float, help="sampling period [s] (default: the log's sample time)")
    parser.add_argument("--g", type=float, help=f"DOb gain, 0 < g < 2 (default: {DEFAULTS['g']})")
    parser.add_argument("--g-p", type=float, help=f"HPDOb predictor gain (default: {DEFAULTS['g_p']})")
    parser.add_argument("--g-o", type=float, help=f"HPDOb observer gain (default: {DEFAULTS['g_o']})")
    parser.add_argument("--tau-hat-start", type=float, default=DEFAULTS["tau_hat_start"],
                        help="tau_hat(0) [N.m] (default: %(default)s)")
    parser.add_argument("--columns", nargs="+", default=[], metavar="KEY=NAME",
                        help="header names of the columns, KEY one of time, q, qd, u (default: the keys)")
    parser.add_argument("--u-is-applied", action="store_true",
                        help="the u column is the torque applied over the step ending at its row (no shift)")
    parser.add_argument("--time-tolerance", type=float, default=TIME_TOLERANCE,
                        help="allowed time deviation from t_0 + k Ts, relative to Ts (default: %(default)g)")
    parser.add_argument("--output-file", type=Path, help="result CSV (default: <log>_<observer>.csv)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="show a progress bar on stderr (default: when stderr is a terminal)")
    parser.add_argument("--chunk-rows", type=int, default=DEFAULT_CHUNK_ROWS, help=argparse.SUPPRESS)
    parser.set_defaults(run=run)


def observer_order(observer, order) -> int:
    """The change-model order from ``--observer`` and/or ``--order`` (they must agree)."""
    if observer is None and order is None:
        raise ParameterError("no observer: give --observer dob|hpdob1|hpdob2 (or --order N)")
    if observer is not None and order is not None and OBSERVERS[observer] != order:
        raise ParameterError(f"--observer {observer} is order {OBSERVERS[observer]} but --order = {order}")
    return OBSERVERS[observer] if order is None else order


def gains(order: int, g, g_p, g_o) -> tuple:
    """``(g_o, g_p)``: the DOb takes ``--g``, an HPDOb ``--g-p`` and ``--g-o``."""
    if order == 0:
        if g_p is not None or g_o is not None:
            raise ParameterError("--g-p/--g-o are the HPDOb's gains; the DOb takes --g")
        g = DEFAULTS["g"] if g is None else g
        return g, g
    if g is not None:
        raise ParameterError("--g is the DOb's gain; an HPDOb takes --g-p and --g-o")
    return (DEFAULTS["g_o"] if g_o is None else g_o), (DEFAULTS["g_p"] if g_p is None else g_p)


def run(args: argparse.Namespace) -> int:
    """Estimate and print one summary line."""
    from ..logs import estimate_log, parse_column_mapping

    order = observer_order(args.observer, args.order)
    g_o, g_p = gains(order, args.g, args.g_p, args.g_o)
    label = args.observer or ("dob" if order == 0 else f"hpdob{order}")
    output = args.output_file or Path(f"{args.log.stem}_{label}.csv")
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    result = estimate_log(
        args.log, output, order=order, Jn=args.Jn, bn=args.bn, g_o=g_o, g_p=g_p, Ts=args.Ts,
        tau_hat_start=args.tau_hat_start, columns=parse_column_mapping(args.columns),
        u_is_applied=args.u_is_applied, chunk_rows=args.chunk_rows, time_tolerance=args.time_tolerance,
        progress=progress,
    )
    print(f"{result.rows} rows, Ts = {result.Ts!r} s, {label} -> {result.output}")
    return 0
