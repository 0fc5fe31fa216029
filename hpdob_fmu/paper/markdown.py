"""The text of ``report.md``: scenario, margins, metrics, claims, the estimation-error account, figures."""

from __future__ import annotations

import os
from pathlib import Path
from typing import List, Mapping, Optional, Sequence

from .metrics import Claim
from .run import Run

OBSERVERS = ("dob_g0.15", "dob_g0.25", "dob_g0.35", "hpdob1_g0.15", "hpdob2_g0.15")

CAPTIONS = {
    "fig1_pd.png": "Fig. 1 - PD control alone and with 10x gains: (a) position and (a') tracking error, "
                   "(b) the external disturbance tau_d acting on the servo.",
    "fig2_dob.png": "Fig. 2 - PD + conventional DOb at g = 0.15 / 0.25 / 0.35: (a) tracking error, (b) nominal "
                    "disturbance and its estimates, (c) estimation error, (d) per-sample error after the load "
                    "step: at g = 0.35 (green) the estimate over-corrects and alternates from sample to sample.",
    "fig3_hpdob1.png": "Fig. 3 - PD + first-order HPDOb (eq. 18), g_p = g_o = 0.15; the DOb at 0.15 in grey.",
    "fig4_hpdob2.png": "Fig. 4 - PD + second-order HPDOb (corrected eq. 19), g_p = g_o = 0.15; the DOb at 0.15 "
                       "in grey.",
    "fig5_estimation_errors.png": "Estimation errors of all observers against the interval average: (a) whole "
                                  "run, (b) around a velocity reversal, (c) after the load step, (d) RMS against "
                                  "both references.",
    "fig6_sensor.png": "Sensor model on: (a) RMS estimation errors with the sensor off and on, (b) error traces "
                       "with the sensor on.",
}


TRUE_STATE_SOURCES = {
    "fmu": "the ServoPlant FMU's own outputs",
    "reference": "the monolithic reference run at the same settings (this ServoPlant FMU has no true-state "
                 "outputs; the reference's measured columns are bit-identical to the co-simulation's, so its "
                 "true state is the co-simulation's)",
}


def fmt(value: Optional[float], digits: int = 3) -> str:
    """``1.23e-03`` style, ``-`` for missing values."""
    if value is None:
        return "-"
    return f"{value:.{digits - 1}e}"


def _mrad(value: Optional[float]) -> str:
    return "-" if value is None else f"{1e3 * value:.3g}"


def _step(m: Mapping, name: str) -> str:
    step = m.get("load_step")
    return "-" if not step else str(step[name])


def _ratio(a: Optional[float], b: Optional[float]) -> str:
    return "-" if a is None or b is None or b == 0 else f"{a / b:.2f}"


def scenario_section(s: Mapping) -> List[str]:
    plant, ref = s["plant"], s["reference"]
    ratio = s["inertia_ratio"]
    sensor = s["sensor_on"]
    return [
        "## Scenario (the paper gives only J, b, Ts, Kp, Kd and the observer gains)",
        "",
        "| quantity | value | source / reason |",
        "|---|---|---|",
        f"| servo | J = {s['paper']['J']} kg.m2, b = {s['paper']['b']} N.m.s/rad, Ts = {s['paper']['Ts'] * 1e3:g} ms | paper, section IV |",
        "| PD gains | Kp = 100, Kd = 10 (`pd_x10`: 1000, 100) | paper |",
        "| observer gains | DOb g = 0.15, 0.25, 0.35; HPDOb1/2 g_p = g_o = 0.15; L of eq. (21) | paper |",
        f"| nominal model | Jn = {ratio:g} J = {s['nominal']['Jn']:g} kg.m2, bn = b | chosen from the stability analysis (next section) |",
        f"| reference | q_ref = {ref['q_set']:g} rad for t < {ref['t_track']:g} s (regulation at the start position), then "
        f"{ref['q_set']:g} + {ref['track_amplitude']:g} s(tau) sin(2 pi {ref['track_frequency']:g} Hz tau), tau = t - {ref['t_track']:g} s, "
        f"with a quintic fade-in s over {ref['blend_time']:g} s | ours: the paper shows regulation then tracking without formulas; starting at the set point avoids a start-up transient that would dominate every plot |",
        f"| disturbance tau_d | {plant['coulomb']:g} tanh(qd / {plant['coulomb_velocity']:g}) + {plant['gravity']:g} sin(q) + "
        f"{plant['periodic_amplitude']:g} sin(2 pi {plant['periodic_frequency']:g} Hz t) + {plant['step_load']:g} [t >= {plant['step_time']:g} s] N.m "
        "| ours: Coulomb friction (a fast nonlinear change at every velocity reversal), a position-dependent load, a "
        "periodic load at 4x the tracking frequency and a load step during regulation; each of the order of the "
        "peak inertial torque of the tracking motion (J x 0.5 (pi)^2 = 0.62 N.m) |",
        "| initial state | q0 = qd0 = 0, tau_hat_start = 0 | at rest at the set point |",
        f"| sensor model (\"sensor on\" runs) | {sensor['encoder_counts']} counts/rev (a 20-bit encoder), velocity noise "
        f"{sensor['velocity_noise']:g} rad/s, seed {sensor['seed']} | ours: makes the noise part of the error comparable "
        "to the disturbance part at g = 0.15 |",
        f"| simulated time | {s['stop_time']:g} s ({round(s['stop_time'] / s['paper']['Ts'])} samples per run) | |",
        "",
    ]


def margins_section(metrics: Mapping[str, Mapping], ratio: float) -> List[str]:
    lines = [
        f"## Stability margins of each run (Jn/J = {ratio:g})",
        "",
        "Linearised closed loop (real plant J, b; observer and controller Jn, bn; Gauss-Seidel, no delay), "
        "from `hpdob_fmu.analysis.closed_loop`. The PD poles fix the spectral radius near 0.9995 for every loop; "
        "the *fast* modes (|z - 1| > 0.005: the observer modes, and the fast PD pole of `pd_x10`) show how close a "
        "loop is to instability. The damping ratio of a pole z is that of s = ln(z)/Ts (1 for a positive real "
        "pole; a negative real pole alternates from sample to sample). The critical Jn/J is the first unstable "
        "nominal-to-real inertia ratio; the margin is critical / used. The noise gain is the open-loop RMS gain "
        "from white velocity noise to tau_hat (`analysis.transfer`).",
        "",
        "| run | spectral radius | fast-mode radius | least damping ratio (pole) | critical Jn/J | margin | qd-noise RMS gain [N.m/(rad/s)] |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, m in metrics.items():
        s = m["stability"]
        pole = s["least_damped_pole"]
        crit = "stable to 100" if s["critical_ratio"] is None or s["critical_ratio"] == float("inf") else f"{s['critical_ratio']:.2f}"
        margin = "-" if s["ratio_margin"] is None or s["ratio_margin"] == float("inf") else f"{s['ratio_margin']:.2f}"
        gain = "-" if m["noise_rms_gain_qd"] is None else f"{m['noise_rms_gain_qd']:.0f}"
        lines.append(f"| `{key}` | {s['spectral_radius']:.6f} | {s['fast_mode_radius']:.3f} | "
                     f"{s['least_damping_ratio']:.3f} ({pole['modulus']:.3f} at {pole['angle_deg']:.0f} deg) | {crit} | {margin} | {gain} |")
    lines += ["", *why_ratio(metrics, ratio), ""]
    return lines


def why_ratio(metrics: Mapping[str, Mapping], ratio: float) -> List[str]:
    """The paragraph that explains the inertia ratio, with the numbers of the analysis."""
    from .scenario import BY_KEY, stability_margins

    crit = {k: metrics[k]["stability"]["critical_ratio"] for k in OBSERVERS}
    at4 = {k: stability_margins(BY_KEY[k], 4.0).fast_mode_radius for k in ("dob_g0.15", "dob_g0.35")}
    observer_margins = {k: metrics[k]["stability"]["ratio_margin"] for k in OBSERVERS}
    smallest = min(observer_margins, key=observer_margins.get)
    hp2 = metrics["hpdob2_g0.15"]["stability"]
    return [
        f"Why Jn/J = {ratio:g}: with a mismatched nominal inertia the DOb's inner-loop pole is about 1 - g Jn/J. "
        f"Above Jn/J = 1/0.35 = {1 / 0.35:.2f} the DOb at g = 0.35 over-corrects (a negative real pole); from "
        f"Jn/J ~ 4.0 on its fast mode is farther out than the one at g = 0.15 ({at4['dob_g0.35']:.3f} vs "
        f"{at4['dob_g0.15']:.3f} at 4.0), so raising the gain costs damping while it still lowers the estimation "
        f"error: the paper's Fig. 2 effect. The HPDOb2 at 0.15 is unstable from Jn/J = {crit['hpdob2_g0.15']:.2f} on "
        f"(HPDOb1 {crit['hpdob1_g0.15']:.2f}, DOb 0.35 {crit['dob_g0.35']:.2f}), so the effect exists with both "
        f"HPDObs stable only for Jn/J in (4.0, {crit['hpdob2_g0.15']:.2f}); {ratio:g} is its middle. The table also "
        f"says that the HPDObs carry lightly damped complex modes of their own (HPDOb2: damping ratio "
        f"{hp2['least_damping_ratio']:.3f}, a pole at {hp2['least_damped_pole']['angle_deg']:.0f} deg, i.e. ringing "
        f"near {hp2['least_damped_pole']['angle_deg'] / 360:.2f} fs), and the smallest margin of the observer runs "
        f"is `{smallest}`'s ({observer_margins[smallest]:.2f}). The paper's 'the HPDOb at 0.15 stays stable' "
        "holds here; 'it is better damped than the DOb at 0.35' would not.",
    ]


def metrics_section(metrics: Mapping[str, Mapping]) -> List[str]:
    any_m = next(iter(metrics.values()))
    lines = [
        "## Metrics (sensor off)",
        "",
        f"Estimation error tau_dn - tau_hat over **{any_m['estimation_window']}** (the first estimate after the "
        "load step misses the whole jump whatever the observer; the step response has its own columns). Tracking "
        f"error q_ref - q over **{any_m['tracking_window']}**. Torques in N.m, positions in mrad. 'sampled' is the "
        "paper's reference tau_dn(k Ts), 'average' the mean over [t_k, t_k+1] (section below). Load step: samples "
        "until |error| stays below 2 % of the jump (Jn/J) x step_load, and the sign changes before that. "
        "Estimation columns are empty for the PD runs (no estimate).",
        "",
        "| run | RMS est. (sampled) | max est. (sampled) | RMS est. (average) | max est. (average) | RMS tracking | max tracking | RMS tracking, regulation / tracking phase | load step: settling samples / sign changes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for key, m in metrics.items():
        avg = m["interval_average"]
        ph = m["phases"]
        lines.append(
            f"| `{key}` | {fmt(m['rms_estimation_error'])} | {fmt(m['max_estimation_error'])} | "
            f"{fmt(avg['rms_estimation_error'])} | {fmt(avg['max_estimation_error'])} | "
            f"{_mrad(m['rms_tracking_error'])} | {_mrad(m['max_tracking_error'])} | "
            f"{_mrad(ph['regulation']['rms_tracking_error'])} / {_mrad(ph['tracking']['rms_tracking_error'])} | "
            f"{_step(m, 'settling_samples')} / {_step(m, 'sign_changes')} |")
    lines.append("")
    return lines


def claims_section(found: Sequence[Claim]) -> List[str]:
    lines = ["## Claims, checked on the numbers above", ""]
    for c in found:
        lines.append(f"- {'**holds**' if c.holds else '**DOES NOT HOLD**'}: {c.text}")
    lines.append("")
    return lines


def measurement_section(metrics: Mapping[str, Mapping], s: Mapping) -> List[str]:
    d = metrics["dob_g0.15"]
    diff, drift = d["sampled_minus_average"], d["half_interval_drift"]
    lines = [
        "## Against what the estimation error is measured",
        "",
        "The paper measures the error against the nominal disturbance at the sampling instants, tau_dn(k Ts) "
        "(eq. 2, evaluated here from the plant's true velocity and true disturbance at t_k and the torque u(k) "
        "that acts from t_k on). But the estimate tau_hat(k) enters the torque u(k), which the zero-order hold "
        "keeps constant over [t_k, t_k+1]: what the controller can cancel is the disturbance *averaged over that "
        "interval*. Both are reported.",
        "",
        "*How the average is computed.* Eq. (1)-(2) give tau_dn = u - Jn q'' - bn q' exactly, so its mean over "
        "the interval follows from the true state at both ends: avg tau_dn(k) = u(k) - Jn (qd(k+1) - qd(k))/Ts - "
        "bn (q(k+1) - q(k))/Ts, with no sub-sample recording. As an independent check, composite Simpson "
        "quadrature of tau_dn(t) along a trajectory sub-sampled with the plant's integrator "
        f"(`core.plant.advance`, 16 sub-intervals) on {s['quadrature_check_intervals']} intervals of the `dob_g0.15` "
        f"run agrees to {fmt(s['quadrature_check_max_difference'], 2)} N.m.",
        "",
        "*The difference between the two references.* With u(k) held, tau_dn(t) = (Jn/J)(tau_d + b qd) + (1 - "
        "Jn/J) u(k) - bn qd drifts within the interval with Jn/J = "
        f"{s['inertia_ratio']:g} times the change of the true disturbance, and jumps at t_k+1 when u(k+1) - which "
        "contains the new estimate - is applied. The sample tau_dn(k Ts) is the start of that drift, the average "
        f"half a drift later: measured RMS(average - sampled) = {fmt(diff['rms'])} N.m (max {fmt(diff['max'])}), "
        f"half the drift computed from the samples = {fmt(drift['rms'])} N.m RMS (same window). An observer whose estimate lags - the DOb, whose error to a ramp is "
        "Ts x rate / g against the average - is closer to the earlier sample, and the more so the higher its "
        "gain; an observer that predicts the change over the interval - the HPDOb - is closer to the average. "
        "So the sampled reference flatters the DOb and penalises the HPDOb:",
        "",
        "| run | RMS sampled | RMS average | sampled / average | RMS tracking [mrad] |",
        "|---|---|---|---|---|",
    ]
    for key in OBSERVERS:
        m = metrics[key]
        a = m["interval_average"]["rms_estimation_error"]
        lines.append(f"| `{key}` | {fmt(m['rms_estimation_error'])} | {fmt(a)} | "
                     f"{_ratio(m['rms_estimation_error'], a)} | {_mrad(m['rms_tracking_error'])} |")
    lines += [
        "",
        "The tracking error - which depends on what the held torque actually cancels - follows the "
        "interval-average ranking, not the sampled one.",
        "",
    ]
    return lines


def sensor_section(metrics: Mapping[str, Mapping], s: Mapping) -> List[str]:
    keys = [k for k in OBSERVERS if metrics[k].get("sensor_on")]
    if not keys:
        return []
    sensor = s["sensor_on"]
    lines = [
        "## With the sensor model on",
        "",
        f"The same observer runs with the ServoPlant's sensor model on ({sensor['encoder_counts']} counts/rev "
        f"quantisation of q, white velocity noise {sensor['velocity_noise']:g} rad/s on qd, seed {sensor['seed']}: "
        "the same noise sequence for every run). The observers and the controller see the measured q, qd; "
        "tau_dn and the tracking error use the true state (see Assumptions). Same windows as above.",
        "",
        "| run | RMS sampled, off | RMS average, off | RMS sampled, on | RMS average, on | on / off (average) | RMS tracking on [mrad] |",
        "|---|---|---|---|---|---|---|",
    ]
    for key in keys:
        m, on = metrics[key], metrics[key]["sensor_on"]
        off_a, on_a = m["interval_average"]["rms_estimation_error"], on["interval_average"]["rms_estimation_error"]
        lines.append(f"| `{key}` | {fmt(m['rms_estimation_error'])} | {fmt(off_a)} | {fmt(on['rms_estimation_error'])} | "
                     f"{fmt(on_a)} | {_ratio(on_a, off_a)} | {_mrad(on['rms_tracking_error'])} |")
    lines += [
        "",
        "The measurement noise reaches the estimate through the observer's noise gain (the last column of the "
        "margins table: the HPDOb's Taylor prediction differentiates the predictor's estimate and raises it, "
        "HPDOb2 the most) and, in the closed loop, through the noisy torque that enters tau_dn via the inertia "
        "mismatch (1 - Jn/J) u. With the sensor on the noise dominates the disturbance part for the high-gain DOb and "
        "for the HPDOb2, the two references nearly agree (the half-interval offset is small beside the noise), and "
        "the tracking error barely changes (the noise is at high frequency, filtered by the servo).",
        "",
    ]
    return lines


def assumptions_section(s: Mapping, runs: Sequence[Run]) -> List[str]:
    sources = sorted({r.true_state_source for r in runs if r.variant.sensor})
    return [
        "## Assumptions",
        "",
        "- The servo is eq. (1) with the physically correct A_C = [[0, 1], [0, -b/J]] (docs/design.md section 1); eq. (2) "
        "with the missing D_Cn^T; HPDOb2 uses the corrected eq. (19) weights 3/2, -2, +1/2.",
        "- The plant is integrated with classical RK4 (2 sub-steps per sample, split at the load step), u and tau_in "
        "held over each sample (zero-order hold); tau_in = 0.",
        "- Schedule Gauss-Seidel, observer -> controller -> plant: the paper's zero-delay digital controller "
        "(docs/design.md section 4). Every co-simulation run is compared with the monolithic reference "
        "(`hpdob_fmu.loop.monolithic`), column by column.",
        "- The observers get the measured q(k), qd(k) and the torque applied over the previous sample "
        "(`plant.u_applied`); tau_hat_start = 0.",
        "- The controller is u = Jn (qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)) + bn qd + tau_hat (docs/design.md section 3). "
        "It uses the nominal Jn also in the PD-only runs, so their effective gains on the real servo are Jn/J "
        f"= {s['inertia_ratio']:g} times Kp and Kd.",
        "- bn = b: the only model error is the inertia.",
        "- Row alignment (rows = outputs read at each communication point t_k, row 0 after initialisation): for "
        "sample k, q(k), qd(k), tau_d(k) are row k; u(k) = `plant.u_applied` of row k+1; tau_hat(k) = "
        "`observer.tau_hat` of row k+1; q_ref(t_k) = `controller.q_ref` of row k+1. Row 0 of `controller.u` is never used.",
        "- tau_dn(k Ts) is eq. (2) with the true qd(k) and tau_d(k) and the torque u(k) acting from t_k on (tau_dn "
        "jumps at t_k with u).",
        "- With the sensor off, the measured q, qd are the true state. With it on, the true state "
        "(`plant.q_true`, `plant.qd_true` in the CSV) comes from "
        + " and ".join(TRUE_STATE_SOURCES.get(src, src) for src in sources) + ".",
        f"- Estimation metrics leave out {s['load_step_exclusion_s'] * 1e3:g} ms after the load step; tracking metrics "
        "cover the whole run (there is no start-up transient).",
        "",
    ]


def report_text(metrics: Mapping[str, Mapping], s: Mapping, found: Sequence[Claim], runs: Sequence[Run],
                figures: Sequence[Path], dest: Path, plane: Sequence[str] = ()) -> str:
    """The Markdown of ``report.md`` (figures linked relative to ``dest``; ``plane``: the lines of the
    reference plane's section, :func:`~.plane.plane_section`)."""
    fmu_runs = [r for r in runs if r.backend == "fmu"]
    if fmu_runs:
        worst = max(r.reference_difference for r in fmu_runs)
        check = ("every co-simulation run is bit-identical to the monolithic reference" if worst == 0 else
                 f"largest difference between co-simulation and monolithic reference: {worst:.3g}")
        how = ("through the FMUs (`fmus/`) and the FMPy-driven master on the SSP systems `models/*.ssd`, "
               f"schedule Gauss-Seidel; {check}")
    else:
        how = "with the monolithic reference (`--backend reference`), not through the FMUs"
    sim = sum(r.seconds for r in runs)
    lines = [
        "# The paper's simulations (section IV), reproduced",
        "",
        f"Generated by `hpdob-fmu paper` ({len(runs)} runs of {s['stop_time']:g} s, {how}). Simulation "
        f"{sim:.0f} s, total {s['total_seconds']:.0f} s.",
        "",
    ]
    lines += scenario_section(s)
    lines += margins_section(metrics, s["inertia_ratio"])
    lines += metrics_section(metrics)
    lines += claims_section(found)
    lines += measurement_section(metrics, s)
    lines += sensor_section(metrics, s)
    lines += ["## Figures", ""]
    for path in figures:
        rel = os.path.relpath(path, dest)
        lines += [f"![{path.name}]({rel})", "", CAPTIONS.get(path.name, ""), ""]
    lines += list(plane)
    lines += assumptions_section(s, runs)
    lines += [
        "## Files",
        "",
        "- `metrics.json`: per run (keys " + ", ".join(f"`{k}`" for k in metrics) + "): `rms_estimation_error`, "
        "`max_estimation_error` (sampled reference), `rms_tracking_error`, `max_tracking_error`, with "
        "`interval_average`, `phases`, `load_step`, `sensor_on`, `stability` and `run` details; windows are stated "
        "in each entry.",
        "- `scenario.json`: the scenario, windows, claims and checks.",
        "- `csv/<run>.csv` (`<run>_sensor.csv` with the sensor on): the recorded columns of every run at every "
        "sample, FMPy's CSV format; the metrics can be recomputed from them alone.",
        "- `models/*.ssd` and `fmus/*.fmu` (unless `--fmu-dir` was given): the systems and FMUs that ran; "
        "re-run one with `hpdob-fmu simulate models/dob_g0.35.ssd` from this folder.",
        "- `fig*.png`: the figures above.",
        "- `sweeps/<observer>/sweep.csv` (and `.parquet`), `sweeps/<observer>.toml`: the reference plane's sweeps and "
        "their tables, when it ran (re-run one with `hpdob-fmu sweep sweeps/dob.toml --dest sweeps/dob`).",
        "",
    ]
    return "\n".join(lines)
