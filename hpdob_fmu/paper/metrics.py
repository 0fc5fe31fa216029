"""Estimation and tracking errors of the paper runs, computed from the recorded columns alone.

The samples, and the two references for the estimate (``sampled``, ``average``), are those of
:mod:`hpdob_fmu.analysis.alignment`.

The error is ``tau_dn - tau_hat`` (the paper's ``e = z - z_hat``, eq. 9 and 20).
"""

from __future__ import annotations

import math
from typing import Dict, List, NamedTuple, Optional, Sequence

import numpy as np

from ..analysis.alignment import Aligned, align
from ..core.errors import ParameterError
from ..core.plant import PlantParams, advance, disturbance_torque, nominal_disturbance
from .scenario import (
    LOAD_STEP_EXCLUSION,
    NOMINAL,
    PLANT,
    SETTLING_FRACTION,
    TS,
    estimation_windows,
    tracking_windows,
)


def align_scenario(result: np.ndarray) -> Aligned:
    """:func:`align` with the scenario's plant and nominal values."""
    return align(result, float(PLANT["J"]), float(PLANT["b"]), float(NOMINAL["Jn"]), float(NOMINAL["bn"]), TS)


def rms_max(x: np.ndarray, mask: np.ndarray) -> Dict[str, Optional[float]]:
    """``{"rms": ..., "max": ...}`` of ``|x|`` over ``mask`` (None if the mask is empty)."""
    values = x[mask]
    if values.size == 0:
        return {"rms": None, "max": None}
    return {"rms": float(np.sqrt(np.mean(values**2))), "max": float(np.max(np.abs(values)))}


def load_step_response(t: np.ndarray, error: np.ndarray) -> Optional[Dict[str, float]]:
    """Estimation error after the step load switches on (None if it is off or outside the run).

    ``jump`` is ``(Jn/J) step_load``, the jump of ``tau_dn``; ``first_error`` the error of the
    first estimate after it, ``peak_after_first`` the largest ``|error|`` of the following samples
    of the exclusion window (the overshoot or ringing), ``settling_samples`` the samples after which
    ``|error|`` stays below ``SETTLING_FRACTION * jump`` in that window, ``sign_changes`` how often
    the error changes sign before it settles.
    """
    step_load, step_time = float(PLANT["step_load"]), float(PLANT["step_time"])
    window = (t >= step_time) & (t < step_time + LOAD_STEP_EXCLUSION)
    if not step_load or np.count_nonzero(window) < 2:
        return None
    e = error[window]
    jump = float(NOMINAL["Jn"]) / float(PLANT["J"]) * step_load
    big = np.flatnonzero(np.abs(e) >= SETTLING_FRACTION * abs(jump))
    settling = int(big[-1]) + 1 if big.size else 0
    head = e[: max(settling, 1)]
    signs = np.sign(head[head != 0])
    return {
        "jump": jump,
        "first_error": float(e[0]),
        "peak_after_first": float(np.max(np.abs(e[1:]))),
        "settling_samples": settling,
        "sign_changes": int(np.count_nonzero(np.diff(signs))),
    }


def error_metrics(al: Aligned, stop_time: float) -> Dict[str, object]:
    """The metrics of one run (keys of ``metrics.json``; estimation keys None without an observer)."""
    est = estimation_windows(stop_time)["main"].mask(al.t)
    trk = tracking_windows(stop_time)
    tracking = rms_max(al.tracking_error, trk["main"].mask(al.t))
    out: Dict[str, object] = {
        "rms_estimation_error": None, "max_estimation_error": None,
        "rms_tracking_error": tracking["rms"], "max_tracking_error": tracking["max"],
        "interval_average": {"rms_estimation_error": None, "max_estimation_error": None},
        "phases": {},
        "load_step": None,
        "sampled_minus_average": rms_max(al.tau_dn_average - al.tau_dn, est),
        "half_interval_drift": rms_max(half_interval_drift(al), est),
    }
    for name in ("regulation", "tracking"):
        phase = rms_max(al.tracking_error, trk[name].mask(al.t))
        out["phases"][name] = {"window": trk[name].describe(), "rms_tracking_error": phase["rms"],
                               "max_tracking_error": phase["max"]}
    if al.tau_hat is not None:
        sampled = rms_max(al.estimation_error, est)
        average = rms_max(al.estimation_error_average, est)
        out.update(rms_estimation_error=sampled["rms"], max_estimation_error=sampled["max"])
        out["interval_average"] = {"rms_estimation_error": average["rms"], "max_estimation_error": average["max"]}
        out["load_step"] = load_step_response(al.t, al.estimation_error)
    return out


def half_interval_drift(al: Aligned) -> np.ndarray:
    """Half the change of ``tau_dn`` within each interval, with ``u(k)`` held (the last sample: 0).

    With ``u`` held, ``tau_dn(t) = (Jn/J)(tau_d + b qd) + (1 - Jn/J) u - bn qd`` drifts by
    ``(Jn/J) dtau_d + ((Jn/J) b - bn) dqd`` over the interval; for a linear drift the interval mean
    exceeds the value at ``t_k`` by half of it.  The step load, which switches on at the end of an
    interval (``step_time`` is a sampling instant here), is not part of that interval's drift.
    """
    r = float(NOMINAL["Jn"]) / float(PLANT["J"])
    b, bn = float(PLANT["b"]), float(NOMINAL["bn"])
    d_tau = np.diff(al.tau_d)
    step_time = float(PLANT["step_time"])
    switching = (al.t[:-1] < step_time) & (al.t[1:] >= step_time)
    d_tau = d_tau - float(PLANT["step_load"]) * switching
    drift = np.zeros_like(al.tau_dn)
    drift[:-1] = r * d_tau + (r * b - bn) * np.diff(al.qd)
    return 0.5 * drift


def interval_average_by_quadrature(
    plant: PlantParams, Jn: float, bn: float, t0: float, h: float, q: float, qd: float, u: float,
    tau_in: float = 0.0, n: int = 16,
) -> float:
    """Mean of ``tau_dn(t)`` over ``[t0, t0 + h]`` by composite Simpson quadrature (``n`` even).

    The state is marched with :func:`~hpdob_fmu.core.plant.advance` over ``n`` sub-intervals from
    ``x(t0) = (q, qd)`` with ``u`` held; ``tau_dn`` is eq. (2) at each node.  Independent of the
    momentum-balance formula of :func:`align`.
    """
    if n < 2 or n % 2:
        raise ParameterError(f"n = {n!r} must be an even number >= 2")
    values = []
    for i in range(n + 1):
        t = t0 + i * h / n
        if i:
            q, qd = advance(plant, t0 + (i - 1) * h / n, h / n, q, qd, u, tau_in)
        tau_d = disturbance_torque(plant.disturbance, t, q, qd, tau_in)
        values.append(nominal_disturbance(plant.J, plant.b, Jn, bn, qd, u, tau_d))
    weights = [1.0] + [4.0 if i % 2 else 2.0 for i in range(1, n)] + [1.0]
    return sum(w * v for w, v in zip(weights, values)) / (3.0 * n)


def quadrature_check(al: Aligned, plant: PlantParams, samples: Sequence[int]) -> float:
    """Largest ``|momentum-balance average - Simpson average|`` over the intervals ``samples``."""
    worst = 0.0
    Jn, bn = float(NOMINAL["Jn"]), float(NOMINAL["bn"])
    for k in samples:
        value = interval_average_by_quadrature(plant, Jn, bn, float(al.t[k]), TS, float(al.q[k]),
                                               float(al.qd[k]), float(al.u[k]))
        worst = max(worst, abs(value - float(al.tau_dn_average[k])))
    return worst


class Claim(NamedTuple):
    """A qualitative statement of the report and whether the numbers support it."""

    text: str
    holds: bool


def _get(metrics: Dict[str, Dict], key: str, *path: str) -> float:
    value = metrics[key]
    for p in path:
        value = value[p]
    return math.nan if value is None else float(value)


def claims(metrics: Dict[str, Dict], margins: Dict[str, Dict]) -> List[Claim]:
    """The report's qualitative claims, each evaluated on ``metrics`` (and ``margins``)."""
    dobs = ["dob_g0.15", "dob_g0.25", "dob_g0.35"]
    hps = ["hpdob1_g0.15", "hpdob2_g0.15"]
    keys = list(metrics)
    trk = {k: _get(metrics, k, "rms_tracking_error") for k in keys}
    est = {k: _get(metrics, k, "rms_estimation_error") for k in dobs + hps}
    avg = {k: _get(metrics, k, "interval_average", "rms_estimation_error") for k in dobs + hps}
    out = [
        Claim("PD control alone tracks worst (largest RMS tracking error of all runs).",
              all(trk["pd"] > trk[k] for k in keys if k != "pd")),
        Claim("10x PD gains track better than PD alone, but worse than every observer-based run.",
              trk["pd"] > trk["pd_x10"] > max(trk[k] for k in dobs + hps)),
        Claim("Raising the DOb gain 0.15 -> 0.25 -> 0.35 lowers the RMS estimation error (both references) "
              "and the RMS tracking error.",
              est[dobs[0]] > est[dobs[1]] > est[dobs[2]] and avg[dobs[0]] > avg[dobs[1]] > avg[dobs[2]]
              and trk[dobs[0]] > trk[dobs[1]] > trk[dobs[2]]),
        Claim("... but the DOb loop deteriorates: at g = 0.35 its fast mode is an alternating (negative real) "
              "pole farther out than at g = 0.15, and its load-step estimate takes longer to settle.",
              margins[dobs[2]]["fast_mode_radius"] > margins[dobs[0]]["fast_mode_radius"]
              and margins[dobs[2]]["least_damping_ratio"] < 0.5
              and _step(metrics, dobs[2], "settling_samples") > _step(metrics, dobs[0], "settling_samples")),
        Claim("HPDOb1 and HPDOb2 estimate with a smaller RMS error than the DOb at the same gain 0.15 "
              "(both references, sensor off).",
              all(est[h] < est[dobs[0]] and avg[h] < avg[dobs[0]] for h in hps)),
        Claim("Against the interval average, HPDOb1 and HPDOb2 estimate better than the DOb at every gain.",
              all(avg[h] < min(avg[d] for d in dobs) for h in hps)),
        Claim("Against the sampled value tau_dn(k Ts) instead, the DOb at 0.35 looks more accurate than both "
              "HPDObs: the sampled reference favours a lagging estimate (section 'Against what the error is measured').",
              all(est[dobs[2]] < est[h] for h in hps)),
        Claim("HPDOb1 and HPDOb2 track better than the DOb at every gain.",
              all(trk[h] < min(trk[d] for d in dobs) for h in hps)),
        Claim("HPDOb1 and HPDOb2 perform alike (RMS errors within 10 % of each other).",
              abs(avg[hps[0]] - avg[hps[1]]) <= 0.1 * avg[hps[0]]
              and abs(trk[hps[0]] - trk[hps[1]]) <= 0.1 * trk[hps[0]]),
        Claim("After the load step, the HPDObs' estimates ring longer than every DOb's (more samples to settle): "
              "their lightly damped modes (margins table).",
              all(_step(metrics, h, "settling_samples") > max(_step(metrics, d, "settling_samples") for d in dobs)
                  for h in hps)),
        Claim("All observer runs are stable (fast-mode radius < 1).",
              all(margins[k]["fast_mode_radius"] < 1.0 for k in dobs + hps)),
    ]
    if all(metrics[k].get("sensor_on") for k in dobs + hps):
        noisy = {k: _get(metrics, k, "sensor_on", "interval_average", "rms_estimation_error") for k in dobs + hps}
        out += [
            Claim("With the sensor model on, HPDOb2 estimates worse than the DOb at 0.15 (its higher noise gain).",
                  noisy[hps[1]] > noisy[dobs[0]]),
            Claim("With the sensor model on, raising the DOb gain makes the estimate worse (noise gain grows).",
                  noisy[dobs[0]] < noisy[dobs[1]] < noisy[dobs[2]]),
        ]
    return out


def _step(metrics: Dict[str, Dict], key: str, name: str) -> float:
    step = metrics[key].get("load_step")
    return math.nan if not step else float(step[name])
