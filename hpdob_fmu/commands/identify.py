"""``hpdob-fmu identify LOG...``: the servo's J, b, Coulomb friction and offset from recorded logs.

Reads the logs as ``estimate`` does (columns, scales, formats: :mod:`hpdob_fmu.estimation.logs`),
fits them together (:mod:`hpdob_fmu.estimation.identification`), prints a table with standard
errors and 95 % intervals, warns about what the logs cannot separate, and writes the values as an
SSP parameter values file (``.ssv``: the ServoPlant's ``J``, ``b``, ``coulomb``, ``step_load`` for
the offset, ``gravity``, and the nominal ``Jn``, ``bn`` of the observers and the controller) and a
figure of the measured against the predicted velocity.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..core.ssv import ParameterValue, write_ssv
from ..estimation.defaults import TIME_TOLERANCE
from . import inputs
from .inputs import nonnegative, positive

if TYPE_CHECKING:  # annotations only: the command loads these when it runs
    from ..estimation.identification import Identification, ServoLog
    from ..estimation.logs import LogColumns

DEFAULT_MIN_SPEED = 0.1

EPILOG = """\
Columns, scales and formats are those of hpdob-fmu estimate.  The torque column is, by default,
commanded at each row and held until the next (--u-is-applied: the torque applied over the step
ending at the row, like plant.u_applied of a co-simulation result).  Example, two logs of one servo:

  hpdob-fmu identify run1.csv run2.csv --output-file servo.ssv --plot servo_fit.png

The model is J q'' + b q' = u - coulomb sgn(q') - offset [- gravity sin q] in its exact sampled
form; steps slower than --min-speed are left out (the Coulomb term is not sgn there).
"""


def register(subparsers) -> None:
    """Add the ``identify`` command."""
    parser = subparsers.add_parser(
        "identify",
        help="identify J, b, Coulomb friction and offset of a servo from recorded logs (.ssv out)",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("logs", type=Path, nargs="+", metavar="LOG", help="recorded logs: .csv, .mat or .parquet")
    inputs.add_log_columns(parser)
    parser.add_argument("--Ts", type=positive, help="sampling period [s] (default: the logs' sample time)")
    parser.add_argument("--time-tolerance", type=positive, default=TIME_TOLERANCE,
                        help="allowed time deviation from t_0 + k Ts, relative to Ts (default: %(default)g)")
    parser.add_argument("--gravity", action="store_true", help="fit a load gravity*sin(q) too")
    parser.add_argument("--min-speed", type=nonnegative, default=DEFAULT_MIN_SPEED,
                        help="leave out steps slower than this [rad/s] (default: %(default)g)")
    parser.add_argument("--output-file", type=Path, help="parameter values, .ssv (default: <first log>_identified.ssv)")
    parser.add_argument("--plot", type=Path, help="figure of measured vs predicted velocity (default: next to the .ssv)")
    parser.set_defaults(run=run)


def _read(path: Path, args, columns: LogColumns) -> ServoLog:
    import numpy as np  # loaded when the command runs: `hpdob-fmu --help` stays fast

    from ..estimation.identification import ServoLog
    from ..estimation.logs import parse_scales, read_log

    chunks = list(read_log(path, columns, args.Ts, time_tolerance=args.time_tolerance,
                           scales=parse_scales(args.scale), qd_from_q=args.qd_from_q))
    time, q, qd, u = (np.concatenate([getattr(c, key) for c in chunks]) for key in ("time", "q", "qd", "u"))
    if args.u_is_applied:  # u[k] is the torque over [t_(k-1), t_k]: the step from t_k has u[k+1]
        u = np.concatenate((u[1:], [np.nan]))
    return ServoLog(path.name, chunks[0].Ts, time, q, qd, u)


def table(result: Identification) -> str:
    """The identified values as a Markdown table."""
    lines = ["| parameter | value | standard error | 95 % interval | unit |", "|---|---|---|---|---|"]
    for e in result.estimates:
        lines.append(f"| {e.name} | {e.value:.6g} | {e.std_error:.3g} | [{e.low:.6g}, {e.high:.6g}] | {e.unit} |")
    return "\n".join(lines)


def ssv_values(result: Identification) -> dict:
    """The ServoPlant's and the nominal parameters of the identified servo (``b`` clipped at 0)."""
    v = {e.name: e for e in result.estimates}

    def entry(name, unit, value=None):
        e = v[name]
        return ParameterValue(e.value if value is None else value, unit,
                              f"identified {name}: {e.value:.6g} +- {e.std_error:.3g} (standard error)")

    b = max(v["b"].value, 0.0)
    values = {"ServoPlant.J": entry("J", "kg.m2"), "ServoPlant.b": entry("b", "N.m.s/rad", b),
              "ServoPlant.coulomb": entry("coulomb", "N.m", max(v["coulomb"].value, 0.0)),
              "ServoPlant.step_load": entry("offset", "N.m"), "ServoPlant.step_time": ParameterValue(0.0, "s",
                                                                                                    "the offset acts from the start"),
              "Jn": entry("J", "kg.m2"), "bn": entry("b", "N.m.s/rad", b), "Ts": ParameterValue(result.Ts, "s")}
    if result.gravity:
        values["ServoPlant.gravity"] = entry("gravity", "N.m")
    return values


def plot(result: Identification, logs, path: Path) -> Path:
    """Measured velocity, the model's free run and its one-step residual, one column per log."""
    from ..estimation.identification import predict  # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..plotting import plt

    fig, axes = plt.subplots(2, len(logs), figsize=(7 * len(logs), 5.5), squeeze=False, sharex="col")
    for i, log in enumerate(logs):
        one_step, free = predict(result, log)
        top, bottom = axes[0, i], axes[1, i]
        top.plot(log.time, log.qd, lw=0.8, label="measured")
        top.plot(log.time, free, lw=0.8, ls="--", label="identified model, free run")
        top.set_ylabel("velocity [rad/s]")
        top.set_title(log.name)
        top.legend(loc="best", fontsize="small")
        bottom.plot(log.time[1:], (log.qd - one_step)[1:], lw=0.5)
        bottom.set_ylabel("one-step residual [rad/s]")
        bottom.set_xlabel("time [s]")
    fig.suptitle(f"identify: residual RMS {result.residual_rms:.3g} rad/s over {result.rows_used} steps")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    """Identify, print the table and warnings, write the .ssv and the figure."""
    from ..estimation.identification import identify  # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..estimation.logs import LogColumns, parse_column_mapping

    for path in args.logs:
        inputs.input_file("LOG", path)
    output = args.output_file or Path(f"{args.logs[0].stem}_identified.ssv")
    inputs.output_file("--output-file", output, (".ssv",), args.logs)
    inputs.output_file("--plot", args.plot or output.with_suffix(".png"), inputs.PLOT_EXTENSIONS, args.logs + [output])
    columns = parse_column_mapping(args.columns)._asdict()
    columns.update({key: getattr(args, f"column_{key}") for key in LogColumns._fields
                    if getattr(args, f"column_{key}") is not None})
    logs = [_read(path, args, LogColumns(**columns)) for path in args.logs]
    result = identify(logs, gravity=args.gravity, min_speed=args.min_speed, qd_from_q=args.qd_from_q)
    print(table(result))
    print(f"\n{result.rows_used} of {result.rows_total} steps used, Ts = {result.Ts!r} s, residual RMS "
          f"{result.residual_rms:.3g} rad/s, condition number {result.condition_number:.3g}")
    for warning in result.warnings:
        print(f"hpdob-fmu identify: warning: {warning}", file=sys.stderr)
    write_ssv(output, ssv_values(result), name="identified",
              description=f"identified by hpdob-fmu identify from {', '.join(p.name for p in args.logs)}")
    figure = plot(result, logs, args.plot or output.with_suffix(".png"))
    print(f"-> {output}, {figure}")
    return 0
