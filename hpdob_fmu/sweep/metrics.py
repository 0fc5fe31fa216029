"""Metrics of one sweep cell: from its recorded co-simulation and its parameters to table columns.

Pure functions on numpy arrays; nothing here runs an FMU.  A cell is a mapping
``"component.parameter" -> value`` holding every parameter of every component, plus
``"schedule"``, ``"stop_time"`` and the runner's ``"status"`` (``"ok"``, ``"diverged"``,
``"refused"``, ``"failed"``), ``"reason"`` and ``"t_end"``.  The result is the master's recorded
structured array (:meth:`hpdob_fmu.cosim.master.Master.run`, columns
:data:`hpdob_fmu.loop.monolithic.MASTER_COLUMNS`), possibly shorter than the stop time when the
run stopped early, or ``None`` when no row was computed.

Samples are aligned as the paper report aligns them (:func:`hpdob_fmu.analysis.alignment.align`): for
``k = 0 .. N-1`` over the rows that exist, the true state ``q(k)``, ``qd(k)`` (``plant.q_true``,
``plant.qd_true``), the torque ``u(k)`` held over ``[t_k, t_k+1]``, ``tau_hat(k)`` and
``q_ref(t_k)``.  The metric columns (:data:`METRIC_COLUMNS`):

``rms_tracking_error``, ``max_tracking_error`` [rad]
    RMS and largest ``|q_ref(t_k) - q(k)|`` over every sample.
``rms_estimation_error_sampled`` [N.m]
    RMS of ``tau_dn(t_k) - tau_hat(k)``, with ``tau_dn`` the nominal disturbance of eq. (2) at
    ``t_k`` (true ``tau_d``, ``qd``, and ``u(k)``), over every sample; NaN without an observer.
``rms_estimation_error_mean`` [N.m]
    RMS of ``avg tau_dn(k) - tau_hat(k)``, the mean of ``tau_dn`` over ``[t_k, t_k+1]``.  It needs
    no sub-sample recording: ``tau_dn = u - Jn q'' - bn q'`` exactly (eq. 1 and 2), so the interval
    mean is ``u(k) - Jn (qd(k+1) - qd(k)) / Ts - bn (q(k+1) - q(k)) / Ts`` from the plant's true
    state at both ends (checked against Simpson quadrature along the trajectory by the paper report).
``t_divergence`` [s]
    First ``t_k`` at which ``|q_ref - q|`` exceeds :data:`TRACKING_BOUND`, ``|tau_hat|`` exceeds
    :data:`ESTIMATE_BOUND`, or either is not finite; for a run the runner stopped as diverged or
    refused without such a sample, its ``t_end``; NaN if neither.
``eig_spectral_radius``, ``eig_fast_radius``, ``eig_stable``
    The linearised prediction for the same point (:func:`hpdob_fmu.analysis.closed_loop_matrix`
    with the cell's plant ``J``, ``b``, the observer's ``Jn``, ``bn``, gains, the controller's
    ``Kp``, ``Kd``, nominal values and the cell's schedule): the spectral radius, the radius of the
    fast (observer) modes (:func:`~hpdob_fmu.analysis.fast_mode_radius`), and whether the radius
    is below 1.  The linear model has no disturbance and no sensor model.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Mapping, Optional, Union

import numpy as np

from ..analysis.alignment import align
from ..analysis.closed_loop import closed_loop_matrix, fast_mode_radius
from ..analysis.stability import SLOW_DISTANCE
from ..core.errors import ParameterError
from ..core.fmu_variables import OBSERVER_ORDERS

Metric = Union[float, bool]

TRACKING_BOUND = 1.0
"""Tracking error ``|q_ref - q_true|`` [rad] above which a run counts as diverged (twice the
reference's amplitude; a stable loop of the paper's scenario stays below a few mrad)."""

ESTIMATE_BOUND = 1.0e3
"""Disturbance estimate ``|tau_hat|`` [N.m] above which a run counts as diverged (the scenario's
nominal disturbance stays below ~20 N.m for ``Jn/J <= 8``)."""

METRIC_COLUMNS = (
    "rms_tracking_error",
    "max_tracking_error",
    "rms_estimation_error_sampled",
    "rms_estimation_error_mean",
    "t_divergence",
    "eig_spectral_radius",
    "eig_fast_radius",
    "eig_stable",
)
"""The metric columns of the result table, in order (module docstring)."""

STOPPED = ("diverged", "refused")
"""Runner statuses of a run that ended before its stop time for a numerical reason."""


def observer_order(observer_fmu: Optional[str], use_dob: bool = True) -> Optional[int]:
    """Change-model order of the loop's observer: None for PD only (or ``use_dob`` false), 0, 1, 2."""
    if observer_fmu is None or not use_dob:
        return None
    if observer_fmu not in OBSERVER_ORDERS:
        raise ParameterError(f"observer FMU = {observer_fmu!r} must be one of {sorted(OBSERVER_ORDERS)}")
    return OBSERVER_ORDERS[observer_fmu]


def _value(cell: Mapping[str, Any], name: str) -> float:
    if name not in cell:
        raise ParameterError(f"cell has no {name!r} (it needs every parameter of every component)")
    return float(cell[name])


def eigen_prediction(cell: Mapping[str, Any], observer_fmu: Optional[str]) -> Dict[str, Metric]:
    """``eig_spectral_radius``, ``eig_fast_radius``, ``eig_stable`` of the cell's loop (module docstring)."""
    use_dob = bool(cell.get("controller.use_dob", observer_fmu is not None)) and observer_fmu is not None
    order = observer_order(observer_fmu, use_dob)
    observer = "observer" if observer_fmu is not None else "controller"
    if order is None:
        g, g_p = 0.0, None
    elif order == 0:
        g, g_p = _value(cell, "observer.g"), None
    else:
        g, g_p = _value(cell, "observer.g_o"), _value(cell, "observer.g_p")
    m = closed_loop_matrix(
        order, _value(cell, "plant.J"), _value(cell, "plant.b"), _value(cell, f"{observer}.Jn"),
        _value(cell, f"{observer}.bn"), _value(cell, "controller.Ts"), g, _value(cell, "controller.Kp"),
        _value(cell, "controller.Kd"), str(cell.get("schedule", "gauss-seidel")), g_p=g_p,
        controller_Jn=_value(cell, "controller.Jn"), controller_bn=_value(cell, "controller.bn"),
    )
    radius = float(np.max(np.abs(np.linalg.eigvals(m))))
    return {"eig_spectral_radius": radius, "eig_fast_radius": fast_mode_radius(m, SLOW_DISTANCE),
            "eig_stable": bool(radius < 1.0)}


def divergence_mask(tracking_error: np.ndarray, tau_hat: Optional[np.ndarray]) -> np.ndarray:
    """Samples past a divergence bound (:data:`TRACKING_BOUND`, :data:`ESTIMATE_BOUND`) or not finite."""
    with np.errstate(invalid="ignore"):
        out = ~(np.abs(tracking_error) <= TRACKING_BOUND)
        if tau_hat is not None:
            out |= ~(np.abs(tau_hat) <= ESTIMATE_BOUND)
    return out


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else math.nan


def cell_metrics(result: Optional[np.ndarray], cell: Mapping[str, Any],
                 observer_fmu: Optional[str] = None) -> Dict[str, Metric]:
    """The metric columns of one cell (:data:`METRIC_COLUMNS`, module docstring).

    Parameters
    ----------
    result : numpy.ndarray or None
        The master's recorded rows (``time`` first, ``"component.variable"`` columns), as many as
        were computed; ``None`` (or fewer than two rows) gives NaN for every simulated metric.
    cell : mapping
        Every ``"component.parameter"`` of the cell, ``"schedule"``, and the runner's
        ``"status"`` and ``"t_end"``.
    observer_fmu : str, optional
        FMU of the ``observer`` component (``"ConventionalDOb"``, ``"HPDOb1"``, ``"HPDOb2"``), None
        for a loop without one; the parameters alone cannot tell HPDOb1 from HPDOb2.

    Never raises for the numerical fate of the run: a diverged or refused run gives its metrics over
    the rows that exist.
    """
    out: Dict[str, Metric] = dict.fromkeys(METRIC_COLUMNS[:5], math.nan)
    if result is not None and len(result) >= 2:
        J, b = _value(cell, "plant.J"), _value(cell, "plant.b")
        has_observer = observer_fmu is not None and "observer.tau_hat" in result.dtype.names
        nominal = "observer" if has_observer else "controller"
        with np.errstate(all="ignore"):
            al = align(result, J, b, _value(cell, f"{nominal}.Jn"), _value(cell, f"{nominal}.bn"),
                       _value(cell, "controller.Ts"))
            e = al.tracking_error
            out["rms_tracking_error"], out["max_tracking_error"] = _rms(e), _max_abs(e)
            tau_hat = al.tau_hat if has_observer else None
            if tau_hat is not None:
                out["rms_estimation_error_sampled"] = _rms(al.tau_dn - tau_hat)
                out["rms_estimation_error_mean"] = _rms(al.tau_dn_average - tau_hat)
        beyond = np.flatnonzero(divergence_mask(e, tau_hat))
        if beyond.size:
            out["t_divergence"] = float(al.t[beyond[0]])
    if math.isnan(out["t_divergence"]) and cell.get("status") in STOPPED:
        out["t_divergence"] = float(cell.get("t_end", math.nan))
    out.update(eigen_prediction(cell, observer_fmu))
    return out
