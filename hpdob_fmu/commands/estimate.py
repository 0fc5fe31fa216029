"""``hpdob-fmu estimate LOG --observer dob,hpdob1,hpdob2``: run observers over a recorded log.

Reads the columns time, q, qd and u of a CSV, ``.mat`` or Parquet log (see :mod:`hpdob_fmu.estimation.logs`),
runs the vectorised observers (:mod:`hpdob_fmu.estimation.offline`) chunk by chunk in bounded memory and writes
their estimates to one CSV or Parquet table; ``--report DIR`` adds the accuracy-against-noise report
of :mod:`hpdob_fmu.estimation.noise_report`.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path

from ..core.errors import ParameterError
from ..core.parameters import DEFAULTS
from ..estimation.defaults import DEFAULT_CHUNK_ROWS, TIME_TOLERANCE
from . import inputs

OBSERVERS = {"dob": 0, "hpdob1": 1, "hpdob2": 2}
ESTIMATE_EXTENSIONS = (".csv", ".parquet", ".pq")
"""The table formats of ``--output-file`` (CSV, or Parquet by :mod:`hpdob_fmu.estimation.log_formats`)."""

EPILOG = """\
Columns are header names, 0-based indices, or for a .mat file VARIABLE:INDEX (the 0-based column
of a matrix; data:2 is MATLAB's data(:,3)).  A lab servo's MATLAB matrix (time, reference,
position in encoder counts, velocity, input torque, measured torque, motor current), the position
differentiated, the current times the torque constant, three observers compared, with a report:

  hpdob-fmu estimate servo.mat --time data:0 --q data:2 --u data:6 --qd-from-q \\
      --scale q=1.5339807878856412e-3 u=0.12 --observer dob,hpdob1,hpdob2 \\
      --output-file est.parquet --report servo_report

The torque column u is, by default, the torque commanded at each sample and held until the next
one, so the observer's input at sample k is u of row k-1 (docs/design.md section 2).  With --u-is-applied
the column already is the torque applied over the interval ending at its row, used unshifted:
that is plant.u_applied in a co-simulation result (hpdob-fmu simulate), e.g.

  hpdob-fmu estimate closed_loop_out.csv --observer hpdob2 \\
      --columns q=plant.q qd=plant.qd u=plant.u_applied --u-is-applied --output-file est.csv

(controller.u in such a result is shifted too under Gauss-Seidel but not under Jacobi: prefer
plant.u_applied).  The time column must be uniform (t_0 + k Ts within --time-tolerance Ts);
Ts defaults to its spacing.  Row k of the output holds tau_hat(k), the estimate after sample k.
--qd-from-q uses the backward difference (q(k) - q(k-1))/Ts: causal, half a sample of delay, and
white noise s on q becomes sqrt(2) s/Ts on qd, largest near the Nyquist frequency.
"""


def _names(text: str) -> list:
    names = [name.strip() for name in text.split(",")]
    for name in names:
        if name not in OBSERVERS:
            raise argparse.ArgumentTypeError(f"observer {name!r} must be one of {', '.join(OBSERVERS)}")
    return list(dict.fromkeys(names))


def _floats(text: str) -> list:
    try:
        values = [float(value) for value in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} must be a number or a comma-separated list of numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: every value must be a finite number")
    repeated = [v for i, v in enumerate(values) if v in values[:i]]
    if repeated:  # two estimates of one name
        raise argparse.ArgumentTypeError(f"{text!r}: {repeated[0]:g} is given twice")
    return values


def register(subparsers) -> None:
    """Add the ``estimate`` command."""
    parser = subparsers.add_parser(
        "estimate",
        help="run DObs/HPDObs over a recorded servo log (CSV, .mat, Parquet)",
        description="Run the conventional DOb and/or HPDObs over a recorded servo log and write their "
        "disturbance estimates to one CSV or Parquet table, optionally with an accuracy-against-noise report.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("log", type=Path, metavar="LOG", help="recorded log: .csv (header line), .mat or .parquet")
    parser.add_argument("--observer", type=_names, metavar="dob,hpdob1,hpdob2",
                        help="observers, comma-separated: dob (conventional), hpdob1 (eq. 18), hpdob2 (eq. 19, corrected)")
    parser.add_argument("--order", type=inputs.count(0),
                        help="order N of the disturbance-change model, instead of --observer (0 = DOb)")
    parser.add_argument("--Jn", type=inputs.finite, default=DEFAULTS["Jn"],
                        help="nominal inertia [kg.m2] (default: %(default)s)")
    parser.add_argument("--bn", type=inputs.finite, default=DEFAULTS["bn"],
                        help="nominal viscous friction [N.m.s/rad] (default: %(default)s)")
    parser.add_argument("--Ts", type=inputs.finite, help="sampling period [s] (default: the log's sample time)")
    parser.add_argument("--g", type=_floats, help=f"DOb gains, 0 < g < 2, comma-separated (default: {DEFAULTS['g']})")
    parser.add_argument("--g-p", type=_floats, help=f"HPDOb predictor gains (default: {DEFAULTS['g_p']})")
    parser.add_argument("--g-o", type=_floats, help=f"HPDOb observer gains (default: {DEFAULTS['g_o']}); "
                        "every g_p with every g_o")
    parser.add_argument("--tau-hat-start", type=inputs.finite, default=DEFAULTS["tau_hat_start"],
                        help="tau_hat(0) [N.m] (default: %(default)s)")
    inputs.add_log_columns(parser)
    parser.add_argument("--time-tolerance", type=inputs.finite, default=TIME_TOLERANCE,
                        help="allowed time deviation from t_0 + k Ts, relative to Ts (default: %(default)g)")
    parser.add_argument("--output-file", type=Path,
                        help="result table, .csv or .parquet (default: <log>_<observers>.csv)")
    parser.add_argument("--report", type=Path, metavar="DIR",
                        help="write report.md, report.json and figures there: means and noise over steady "
                        "windows, the noise the analysis predicts, the lag at steps")
    parser.add_argument("--steady", nargs="+", metavar="START:STOP",
                        help="steady windows of the report, in seconds (default: found automatically)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="show a progress bar on stderr (default: when stderr is a terminal)")
    parser.add_argument("--chunk-rows", type=inputs.count(1), default=DEFAULT_CHUNK_ROWS, help=argparse.SUPPRESS)
    parser.set_defaults(run=run)


def observer_orders(observers, order) -> list:
    """The change-model orders from ``--observer`` and/or ``--order`` (they must agree)."""
    if observers is None and order is None:
        raise ParameterError("no observer: give --observer dob|hpdob1|hpdob2 (or --order N)")
    if order is None:
        return [OBSERVERS[name] for name in observers]
    if observers is not None and [OBSERVERS[name] for name in observers] != [order]:
        raise ParameterError(f"--observer {','.join(observers)} is order "
                             f"{','.join(str(OBSERVERS[n]) for n in observers)} but --order = {order}")
    return [order]


def observer_specs(orders, g, g_p, g_o) -> list:
    """One :class:`~hpdob_fmu.estimation.logs.ObserverSpec` per observer and gain: the DOb takes ``--g``, an HPDOb ``--g-p``, ``--g-o``."""
    from ..estimation.logs import ObserverSpec  # loaded when the command runs: `hpdob-fmu --help` stays fast

    if all(order == 0 for order in orders) and (g_p is not None or g_o is not None):
        raise ParameterError("--g-p/--g-o are the HPDOb's gains; the DOb takes --g")
    if all(order > 0 for order in orders) and g is not None:
        raise ParameterError("--g is the DOb's gain; an HPDOb takes --g-p and --g-o")
    g, g_p, g_o = ([DEFAULTS[key]] if values is None else values
                   for key, values in (("g", g), ("g_p", g_p), ("g_o", g_o)))
    several = max(len(g), len(g_p), len(g_o)) > 1
    specs = []
    for order in orders:
        name = "dob" if order == 0 else f"hpdob{order}"
        if order == 0:
            specs += [ObserverSpec(f"{name}_g{v:g}" if several else name, 0, v, v) for v in g]
        else:
            specs += [ObserverSpec(f"{name}_gp{p:g}_go{o:g}" if several else name, order, o, p)
                      for p, o in itertools.product(g_p, g_o)]
    return specs


def run(args: argparse.Namespace) -> int:
    """Estimate, write the report if asked, and print one summary line."""
    # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..estimation.logs import LogColumns, estimate_log, parse_column_mapping, parse_scales

    inputs.input_file("LOG", args.log)
    if args.report is not None:
        inputs.dest_folder("--report", args.report)
    specs = observer_specs(observer_orders(args.observer, args.order), args.g, args.g_p, args.g_o)
    columns = parse_column_mapping(args.columns)._asdict()
    columns.update({key: getattr(args, f"column_{key}") for key in LogColumns._fields
                    if getattr(args, f"column_{key}") is not None})
    labels = "_".join(dict.fromkeys(spec.label.partition("_")[0] for spec in specs))
    output = args.output_file or Path(f"{args.log.stem}_{labels}.csv")
    if output.exists() and inputs.same_file(output, args.log):
        raise ParameterError(f"output file {output} is the log itself")
    inputs.output_file("--output-file", output, ESTIMATE_EXTENSIONS, [args.log])
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    collector = None
    if args.steady and args.report is None:
        raise ParameterError("--steady sets the report's windows: give --report DIR too")
    if args.report is not None:
        # the report draws with matplotlib: loaded only with --report
        from ..estimation.noise_report import Collector, parse_window_times, parse_windows, write_report

        parse_window_times(args.steady or [])  # refuse bad syntax before the pass over the log
        collector = Collector()
    result = estimate_log(
        args.log, output, Jn=args.Jn, bn=args.bn, Ts=args.Ts, observers=specs,
        tau_hat_start=args.tau_hat_start, columns=LogColumns(**columns), scales=parse_scales(args.scale),
        qd_from_q=args.qd_from_q, u_is_applied=args.u_is_applied, chunk_rows=args.chunk_rows,
        time_tolerance=args.time_tolerance, progress=progress, sink=collector,
    )
    names = ",".join(spec.label for spec in specs)
    print(f"{result.rows} rows, Ts = {result.Ts!r} s, {names} -> {result.output}")
    if collector is not None:
        arrays = collector.arrays()
        windows = None if args.steady is None else parse_windows(args.steady, arrays[0])
        params = [spec.params(args.Jn, args.bn, result.Ts) for spec in specs]
        report = write_report(args.report, arrays, [spec.label for spec in specs], params,
                              qd_from_q=args.qd_from_q, windows=windows, log_name=args.log.name)
        print(f"report -> {report}")
    return 0
