"""``hpdob-fmu tune``: per observer the largest gain robust over a ``Jn/J`` range and within a noise budget.

The analysis is :mod:`hpdob_fmu.analysis.tuning`; the co-simulated check at both ends of the range
is :mod:`hpdob_fmu.sweep.gain_check`.  Writes ``tuned.ssv`` (the nominal values and the chosen
gains, qualified by FMU), ``report.md`` (one page: the requirements, the candidate table, the
check) and ``tune.png`` (fast-mode radius and predicted noise against the gain) into ``--dest``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from ..analysis import tuning
from ..core.errors import ParameterError, UsageError
from ..loop.configurations import TS
from ..core.parameters import DEFAULTS
from ..core.ssv import ParameterValue, read_ssv, write_ssv
from ..sweep.gain_check import by_observer, run_check
from .option_types import OrderedPair, fraction, nonnegative, parameter, positive

EPILOG = """\
Example, from the .ssv of identify and the noise measured by estimate --report:

  hpdob-fmu tune --parameters servo.ssv --ratio 0.5 2 --noise-report servo_report/report.json \\
      --noise-budget 0.05 --dest servo_tune

A gain is admissible when at every Jn/J of the range (real J = Jn / ratio) the loop of PD
controller and observer is stable with every fast mode inside |z| <= 1 - margin, and the predicted
standard deviation of tau_hat for the velocity noise is within the budget.
"""


def register(subparsers) -> None:
    """Add the ``tune`` command."""
    parser = subparsers.add_parser(
        "tune",
        help="choose the largest robust, quiet enough gain of DOb, HPDOb1, HPDOb2 (.ssv and report out)",
        description=__doc__.split("\n\n")[0].split(": ", 1)[1],
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--parameters", type=Path, metavar="FILE.ssv",
                        help="nominal values from identify (Jn, bn, Ts; overridden by --Jn, --bn, --Ts)")
    parser.add_argument("--Jn", type=parameter("Jn"), help=f"nominal inertia [kg.m2] (default: {DEFAULTS['Jn']})")
    parser.add_argument("--bn", type=parameter("bn"), help=f"nominal viscous friction [N.m.s/rad] (default: {DEFAULTS['bn']})")
    parser.add_argument("--b", type=parameter("b"), help="real viscous friction over the range (default: bn)")
    parser.add_argument("--Ts", type=parameter("Ts"), help=f"sampling period [s] (default: {DEFAULTS['Ts']})")
    parser.add_argument("--Kp", type=positive, default=DEFAULTS["Kp"], help="PD gain [1/s2] (default: %(default)s)")
    parser.add_argument("--Kd", type=positive, default=DEFAULTS["Kd"], help="PD gain [1/s] (default: %(default)s)")
    parser.add_argument("--ratio", type=positive, nargs=2, action=OrderedPair, metavar=("MIN", "MAX"), default=(0.5, 2.0),
                        help="range of Jn/J to be robust against (default: 0.5 2)")
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("--qd-noise", type=nonnegative, help="standard deviation of the velocity noise [rad/s]")
    noise.add_argument("--noise-report", type=Path, metavar="report.json",
                       help="take it from the report.json of estimate --report (sensor qd)")
    parser.add_argument("--noise-budget", type=positive, help="largest standard deviation of tau_hat [N.m] (default: none)")
    parser.add_argument("--margin", type=fraction, default=tuning.DEFAULT_MARGIN,
                        help="every fast mode within |z| <= 1 - margin (default: %(default)s)")
    parser.add_argument("--jacobi", action="store_true", help="require stability under the Jacobi schedule too")
    parser.add_argument("--check", action=argparse.BooleanOptionalAction, default=True,
                        help="co-simulate the chosen gains at both ends of the range (default: yes)")
    parser.add_argument("--check-time", type=positive, default=1.5, help="length of each checked run [s] (default: %(default)s)")
    parser.add_argument("--fmu-dir", type=Path, help="FMUs of the check (default: built into DEST/check)")
    parser.add_argument("--dest", type=Path, default=Path("tune"), help="output folder (default: tune)")
    parser.set_defaults(run=run)


def _nominal(args) -> dict:
    values = {"Jn": DEFAULTS["Jn"], "bn": DEFAULTS["bn"], "Ts": DEFAULTS["Ts"]}
    if args.parameters is not None:
        given = read_ssv(args.parameters)
        for key in values:
            for name in (key, {"Jn": "ServoPlant.J", "bn": "ServoPlant.b"}.get(key, "")):
                if name in given:
                    values[key] = float(given[name].value)
                    break
    for key in values:
        if getattr(args, key) is not None:
            values[key] = getattr(args, key)
    return values


def _qd_noise(args) -> float:
    if args.qd_noise is not None:
        return args.qd_noise
    if args.noise_report is None:
        return 0.0
    report = json.loads(args.noise_report.read_text())
    if report.get("sensor") != "qd" or report.get("sensor_noise_std") is None:
        raise ParameterError(f"{args.noise_report}: no velocity noise measured (sensor = {report.get('sensor')!r}, "
                             f"sensor_noise_std = {report.get('sensor_noise_std')!r}); give --qd-noise")
    return float(report["sensor_noise_std"])


def run(args: argparse.Namespace) -> int:
    """Tune, check, write the .ssv, the report and the figure."""
    nominal = _nominal(args)
    setup = tuning.check_setup(tuning.TuneSetup(
        nominal["Jn"], nominal["bn"], nominal["Ts"], args.Kp, args.Kd, args.ratio[0], args.ratio[1], b=args.b,
        qd_noise=_qd_noise(args), noise_budget=args.noise_budget, margin=args.margin,
        schedules=("gauss-seidel", "jacobi") if args.jacobi else ("gauss-seidel",)))
    if args.check and setup.Ts != TS:
        raise UsageError(f"--check co-simulates the paper's loop at its Ts = {TS!r} s, but Ts = {setup.Ts!r} s: "
                         "give --no-check (or a log sampled at that Ts)")
    args.dest.mkdir(parents=True, exist_ok=True)
    chosen, checks = {}, {}
    for fmu, order in tuning.OBSERVERS:
        g = tuning.largest_gain(order, setup)
        if not math.isnan(g):
            chosen[fmu] = g
            checks[fmu] = tuning.check_gain(order, g, setup)
    rows = []
    if args.check and chosen:
        rows = run_check(chosen, Jn=setup.Jn, bn=setup.bn, b=setup.bn if setup.b is None else setup.b, Kp=setup.Kp,
                         Kd=setup.Kd, ratios=(setup.ratio_min, setup.ratio_max), dest=args.dest / "check",
                         stop_time=args.check_time, fmu_dir=args.fmu_dir, log=lambda text: None)
    text = report_text(setup, chosen, checks, rows)
    (args.dest / "report.md").write_text(text)
    figure(setup, chosen, args.dest / "tune.png")
    ssv = write_ssv(args.dest / "tuned.ssv", ssv_values(setup, chosen), name="tuned",
                    description="chosen by hpdob-fmu tune")
    print(candidate_table(setup, chosen, checks, rows))
    for fmu, _ in tuning.OBSERVERS:
        if fmu not in chosen:
            print(f"hpdob-fmu tune: warning: no admissible gain for {fmu} (range or budget too demanding)")
    print(f"-> {ssv}, {args.dest / 'report.md'}, {args.dest / 'tune.png'}")
    failed = [r for r in rows if not r.simulated_stable]
    return 1 if failed else 0


def ssv_values(setup: tuning.TuneSetup, chosen: dict) -> dict:
    """The nominal values (unqualified: observers and controller) and each observer's gains."""
    values = {"Jn": ParameterValue(setup.Jn, "kg.m2"), "bn": ParameterValue(setup.bn, "N.m.s/rad"),
              "Ts": ParameterValue(setup.Ts, "s"), "Kp": ParameterValue(setup.Kp, "1/s2"),
              "Kd": ParameterValue(setup.Kd, "1/s")}
    for fmu, g in chosen.items():
        names = ("g",) if fmu == "ConventionalDOb" else ("g_p", "g_o")
        for name in names:
            values[f"{fmu}.{name}"] = ParameterValue(g, "", f"largest admissible gain for Jn/J in "
                                                          f"[{setup.ratio_min:g}, {setup.ratio_max:g}]")
    return values


def candidate_table(setup, chosen, checks, rows) -> str:
    """The candidates as a Markdown table, with the co-simulated check if it ran."""
    checked = by_observer(rows)
    lines = ["| observer | gain | bandwidth [Hz] | predicted noise std [N.m] | worst spectral radius | "
             "worst fast radius (at Jn/J) | co-simulated at Jn/J = min, max |", "|---|---|---|---|---|---|---|"]
    for fmu, _ in tuning.OBSERVERS:
        if fmu not in chosen:
            lines.append(f"| {fmu} | none admissible | | | | | |")
            continue
        c = checks[fmu]
        runs = checked.get(fmu, [])
        sim = ", ".join(("stable" if r.simulated_stable else "UNSTABLE") + ("" if r.simulated_stable == r.eig_stable
                                                                           else " (eigenvalues disagree)")
                        for r in runs) or "not run"
        lines.append(f"| {fmu} | {c.g:.6g} | {c.bandwidth_hz:.4g} | {c.noise_std:.3g} | {c.spectral_radius:.6f} | "
                     f"{c.fast_radius:.4f} ({c.worst_ratio:.3g}) | {sim} |")
    return "\n".join(lines)


def report_text(setup, chosen, checks, rows) -> str:
    """The one-page report."""
    budget = "none" if setup.noise_budget is None else f"{setup.noise_budget:g} N.m"
    lines = ["# Observer gains from hpdob-fmu tune", "",
             f"Nominal model Jn = {setup.Jn:.6g} kg.m2, bn = {setup.bn:.6g} N.m.s/rad, Ts = {setup.Ts:g} s; PD gains "
             f"Kp = {setup.Kp:g}, Kd = {setup.Kd:g}. Robust over Jn/J in [{setup.ratio_min:g}, {setup.ratio_max:g}] "
             f"({setup.n_ratios} ratios, real J = Jn / ratio), schedules {', '.join(setup.schedules)}, every fast mode "
             f"within |z| <= {1 - setup.margin:g}; velocity noise {setup.qd_noise:.3g} rad/s, noise budget {budget}. "
             "HPDOb gains are g_p = g_o = g.", "", candidate_table(setup, chosen, checks, rows), "",
             "Bandwidth: -3 dB frequency of the estimate's response to the disturbance. Noise: standard deviation "
             "of tau_hat for white velocity noise (H2 norm). The co-simulated check runs the paper's closed loop "
             "(disturbances, reference) with the chosen values through the sweep machinery at both ends of the range.",
             "", "![fast-mode radius and noise against the gain](tune.png)", ""]
    return "\n".join(lines)


def figure(setup, chosen, path: Path) -> Path:
    """Worst fast-mode radius and predicted noise against the gain, the chosen gains marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gains = np.linspace(0.01, 1.99, 34)  # step 0.06: enough for the figure's curves
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for fmu, order in tuning.OBSERVERS:
        _, fast, _ = tuning.radii(order, gains, setup)
        line, = top.plot(gains, fast, label=fmu)
        bottom.plot(gains, [tuning.predicted_noise(order, g, setup) if f < 1 else np.nan for g, f in zip(gains, fast)],
                    color=line.get_color())
        if fmu in chosen:
            top.axvline(chosen[fmu], color=line.get_color(), ls=":")
            bottom.axvline(chosen[fmu], color=line.get_color(), ls=":")
    top.axhline(1.0 - setup.margin, color="k", lw=0.8, ls="--", label="1 - margin")
    top.set_ylabel("worst fast-mode radius")
    top.set_ylim(0.0, 1.5)
    top.legend(fontsize="small")
    if setup.noise_budget is not None:
        bottom.axhline(setup.noise_budget, color="k", lw=0.8, ls="--")
    bottom.set_ylabel("predicted std of tau_hat [N.m]")
    bottom.set_xlabel("gain g (g_p = g_o for the HPDOb)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
