"""The per-sample signals of a recorded closed-loop run, aligned on the sample ``k``.

Row alignment (master convention, :mod:`hpdob_fmu.loop.monolithic`): row ``k`` holds the outputs read at
the communication point ``t_k``.  For the sample ``k = 0 .. N-1`` of a run of ``N`` steps:

==========================  ================================================================
``q(k)``, ``qd(k)``          row ``k`` of ``plant.q_true``/``plant.qd_true`` (``plant.q``/``plant.qd``
                             when the sensor model is off: then they are the true state)
``tau_d(k)``                 row ``k`` of ``plant.tau_d`` (true disturbance at ``t_k``)
``u(k)``                     row ``k+1`` of ``plant.u_applied`` (torque held over ``[t_k, t_k+1]``)
``tau_hat(k)``               row ``k+1`` of ``observer.tau_hat`` (computed in the step from ``t_k``)
``q_ref(t_k)``               row ``k+1`` of ``controller.q_ref`` (row 0 is never used)
==========================  ================================================================

Two references for the estimate:

``sampled``
    ``tau_dn(k Ts) = (Jn/J)(tau_d(k) + b qd(k) - u(k)) + u(k) - bn qd(k)``, eq. (2) corrected
    (:func:`~hpdob_fmu.core.plant.nominal_disturbance`) at ``t_k`` with the torque ``u(k)`` that acts
    from ``t_k`` on.  This is the paper's quantity.
``average``
    the mean of ``tau_dn(t)`` over ``[t_k, t_k+1]``, which is what a zero-order-hold controller can
    cancel.  Since ``tau_dn = u - Jn q'' - bn q'`` exactly (eq. 1 and 2), integrating over the
    interval gives it from the true state at the two ends, with no sub-sample recording::

        avg tau_dn(k) = u(k) - Jn (qd(k+1) - qd(k)) / Ts - bn (q(k+1) - q(k)) / Ts.

    :func:`hpdob_fmu.paper.metrics.interval_average_by_quadrature` evaluates the same mean by composite
    Simpson quadrature along a sub-sampled trajectory (:func:`~hpdob_fmu.core.plant.advance`); the
    paper report gives the largest difference found on a sample of intervals.

The error is ``tau_dn - tau_hat`` (the paper's ``e = z - z_hat``, eq. 9 and 20).  The paper report
(:mod:`hpdob_fmu.paper.metrics`) and the sweeps (:mod:`hpdob_fmu.sweep.metrics`) both measure on these
samples.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np

from ..core.plant import nominal_disturbance


class Aligned(NamedTuple):
    """Per-sample signals of one run, ``k = 0 .. N-1`` (module docstring)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    tau_d: np.ndarray
    tau_dn: np.ndarray  # sampled reference
    tau_dn_average: np.ndarray  # interval-average reference
    tau_hat: Optional[np.ndarray]
    q_ref: np.ndarray

    @property
    def estimation_error(self) -> Optional[np.ndarray]:
        """``tau_dn(k Ts) - tau_hat(k)`` (None without an observer)."""
        return None if self.tau_hat is None else self.tau_dn - self.tau_hat

    @property
    def estimation_error_average(self) -> Optional[np.ndarray]:
        """``avg tau_dn(k) - tau_hat(k)`` (None without an observer)."""
        return None if self.tau_hat is None else self.tau_dn_average - self.tau_hat

    @property
    def tracking_error(self) -> np.ndarray:
        """``q_ref(t_k) - q(k)`` with the true position [rad]."""
        return self.q_ref - self.q


def _true(result: np.ndarray, name: str) -> np.ndarray:
    true_name = f"plant.{name}_true"
    return result[true_name] if true_name in result.dtype.names else result[f"plant.{name}"]


def align(result: np.ndarray, J: float, b: float, Jn: float, bn: float, Ts: float) -> Aligned:
    """Aligned samples of a recorded run (master columns, :mod:`hpdob_fmu.paper.run`); ``J, b`` real, ``Jn, bn`` nominal."""
    q, qd = _true(result, "q"), _true(result, "qd")
    u = result["plant.u_applied"][1:]
    tau_d = result["plant.tau_d"][:-1]
    tau_dn = nominal_disturbance(J, b, Jn, bn, qd[:-1], u, tau_d)
    average = u - Jn * np.diff(qd) / Ts - bn * np.diff(q) / Ts
    tau_hat = result["observer.tau_hat"][1:] if "observer.tau_hat" in result.dtype.names else None
    return Aligned(result["time"][:-1], q[:-1], qd[:-1], u, tau_d, tau_dn, average, tau_hat,
                   result["controller.q_ref"][1:])
