"""Vectorised observers over whole recorded sequences (same maths as :mod:`hpdob_fmu.core.observers`).

Every observer is a linear time-invariant filter of its inputs ``q(k)``, ``qd(k)``, ``u(k-1)``:
each auxiliary variable obeys the first-order recursion ``z(k) = a z(k-1) + v(k-1)`` of eq. (7),
(12) and (17), which :func:`scipy.signal.lfilter` evaluates in C, and the change model of eq.
(18)-(19) is a short FIR filter of the predictor's estimate.  Sequences may be processed in chunks:
:func:`estimate` takes and returns the core's :class:`~hpdob_fmu.core.observers.ObserverState`,
so a chunked run continues exactly where the previous chunk stopped, and its end state can be
handed to the per-sample core (or an FMU) and back.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np
from scipy.signal import lfilter

from ..core.errors import NonFiniteError, ParameterError
from ..core.observers import LoopCoefficients, ObserverParams, ObserverState, start


class Estimates(NamedTuple):
    """Per-sample outputs; ``tau_hat_p`` and ``delta_hat`` are zeros for the conventional DOb."""

    tau_hat: np.ndarray
    tau_hat_p: np.ndarray
    delta_hat: np.ndarray


def _auxiliary(
    c: LoopCoefficients, z0: float, q_prev: np.ndarray, qd_prev: np.ndarray, u_prev: np.ndarray,
    extra: Optional[np.ndarray] = None,
) -> np.ndarray:
    """``z(k) = a z(k-1) + c'x(k-1) + L'B u(k-1) [+ extra(k-1)]`` for the new samples, eq. (7)."""
    drive = c.c1 * q_prev + c.c2 * qd_prev + c.lb * u_prev
    if extra is not None:
        drive += extra
    z, _ = lfilter([1.0], [1.0, -c.a], drive, zi=[c.a * z0])
    return z


def _as_inputs(q, qd, u_prev) -> tuple:
    arrays = []
    for name, values in (("q", q), ("qd", qd), ("u_prev", u_prev)):
        array = np.asarray(values, dtype=float)
        if array.ndim != 1:
            raise ParameterError(f"{name} must be one-dimensional, got shape {array.shape}")
        arrays.append(array)
    if not len(arrays[0]) == len(arrays[1]) == len(arrays[2]):
        raise ParameterError(
            f"q, qd and u_prev must have the same length, got {len(arrays[0])}, {len(arrays[1])}, {len(arrays[2])}"
        )
    for name, array in zip(("q", "qd", "u_prev"), arrays):
        bad = np.flatnonzero(~np.isfinite(array))
        if bad.size:
            raise NonFiniteError(f"{name}[{bad[0]}] = {float(array[bad[0]])!r} is not finite")
    return tuple(arrays)


def estimate(
    p: ObserverParams,
    q,
    qd,
    u_prev,
    state: Optional[ObserverState] = None,
    tau_hat_start: float = 0.0,
) -> tuple[Estimates, ObserverState]:
    """Run the observer ``p`` over sequences, in the per-sample core's timing (docs/design.md section 2).

    Parameters
    ----------
    p : ObserverParams
        From :func:`~hpdob_fmu.core.observers.make_observer_params`.
    q, qd : array_like
        Measured ``x(k)``.
    u_prev : array_like
        ``u_prev[i] = u(k-1)`` for the sample ``k`` of ``q[i]``: the torque applied over the
        interval that ends at that sample.  When ``state`` is None, ``q[0]`` is sample 0 and
        ``u_prev[0]`` is not used.
    state : ObserverState, optional
        State after the last sample of a previous chunk; the arrays then continue from it.
    tau_hat_start : float
        ``tau_hat(0)`` when starting (``state`` is None).

    Returns
    -------
    (Estimates, ObserverState)
        The outputs for every given sample and the state after the last one.
    """
    q, qd, u_prev = _as_inputs(q, qd, u_prev)
    if state is not None:
        return _continue(p, state, q, qd, u_prev)
    if q.size == 0:
        raise ParameterError("q is empty: a start needs at least sample 0")
    state = start(p, float(q[0]), float(qd[0]), tau_hat_start)
    head = (state.tau_hat, state.tau_hat_p, state.delta_hat)
    rest, final = _continue(p, state, q[1:], qd[1:], u_prev[1:])
    return Estimates(*(np.concatenate(([h], r)) for h, r in zip(head, rest))), final


def _continue(p: ObserverParams, state: ObserverState, q, qd, u_prev) -> tuple[Estimates, ObserverState]:
    """The samples after ``state``, on validated arrays (see :func:`estimate`)."""
    n = q.size
    if n == 0:
        empty = np.empty(0)
        return Estimates(empty, empty.copy(), empty.copy()), state
    q_prev = np.concatenate(([state.q], q[:-1]))
    qd_prev = np.concatenate(([state.qd], qd[:-1]))
    if p.order == 0:
        tau_hat_p = delta_hat = np.zeros(n)
        delta_prev = None
        z_p_last, history = 0.0, ()
    else:
        pr = p.predictor
        z_p = _auxiliary(pr, state.z_p, q_prev, qd_prev, u_prev)  # eq. (12)
        tau_hat_p = z_p - pr.l1 * q - pr.l2 * qd
        # eq. (18)/(19): Delta_hat(k) = sum_j w_j tau_hat_p(k-j), with the stored history before k.
        past = np.concatenate((state.history[::-1], [state.tau_hat_p]))[-p.order:]
        extended = np.concatenate((past, tau_hat_p))
        delta_hat = np.convolve(extended, np.asarray(p.weights), mode="valid")
        delta_prev = np.concatenate(([state.delta_hat], delta_hat[:-1]))
        z_p_last = float(z_p[-1])
        history = tuple(float(v) for v in extended[-2::-1][: p.order])
    o = p.observer
    z = _auxiliary(o, state.z, q_prev, qd_prev, u_prev, delta_prev)  # eq. (7)/(17)
    tau_hat = z - o.l1 * q - o.l2 * qd  # eq. (8)
    bad = np.flatnonzero(~np.isfinite(tau_hat))
    if bad.size:
        raise NonFiniteError(f"sample {state.k + 1 + bad[0]}: the estimate is not finite")
    final = ObserverState(
        k=state.k + n,
        z=float(z[-1]),
        z_p=z_p_last,
        tau_hat=float(tau_hat[-1]),
        tau_hat_p=float(tau_hat_p[-1]),
        delta_hat=float(delta_hat[-1]),
        history=history,
        q=float(q[-1]),
        qd=float(qd[-1]),
    )
    return Estimates(tau_hat, tau_hat_p, delta_hat), final
