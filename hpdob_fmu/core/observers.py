"""The conventional DOb and the high-performance DOb (HPDOb), paper eq. (5)-(21), per sample.

One recursion serves every observer. For a gain vector ``L`` (eq. 21) and the nominal ZOH model
``(A_D, B_D, D_D)`` of :func:`~.discretization.zoh_servo`, an auxiliary-variable observer is

    z(k) = (1 - L'D) z(k-1) + L'(A + D L' - I) x(k-1) + L'B u(k-1) [+ Delta_hat(k-1)]   eq. (7)/(12)/(17)
    tau_hat(k) = z(k) - L' x(k)                                                        eq. (8)

The conventional DOb is that recursion alone.  The HPDOb runs it twice: a predictor (gain
``g_p``, eq. 10-12) whose estimate ``tau_hat_p`` feeds the disturbance-change model

    Delta_hat(k) = sum_{m=1..N} nabla^m tau_hat_p(k) / m!                              eq. (13)-(14)

(``nabla`` the backward difference), and the observer proper (gain ``g_o``, eq. 15-17) that adds
``Delta_hat`` to its update.  ``N = 1`` is eq. (18); ``N = 2`` gives ``3/2, -2, +1/2``, the corrected
eq. (19) (the paper prints ``+3/2`` for the last weight; see docs/design.md section 1).  ``N = 0`` is the
conventional DOb.

Timing follows docs/design.md section 2: the sample-``k`` update receives ``q(k)``, ``qd(k)`` and ``u(k-1)``.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import NamedTuple, Optional, Tuple

from .discretization import DiscreteServo, zoh_servo
from .errors import NonFiniteError, ParameterError, UsageError, require_finite
from .parameters import check

MAX_ORDER = 8


class LoopCoefficients(NamedTuple):
    """Coefficients of one auxiliary-variable recursion, eq. (7).

    ``a = 1 - L'D``, ``c = L'(A + D L' - I)``, ``lb = L'B`` and the gain ``L`` itself.
    """

    a: float
    c1: float
    c2: float
    lb: float
    l1: float
    l2: float


class ObserverParams(NamedTuple):
    """Everything a DOb/HPDOb needs per sample; build it with :func:`make_observer_params`."""

    order: int
    Jn: float
    bn: float
    Ts: float
    g_o: float
    g_p: float
    model: DiscreteServo
    observer: LoopCoefficients
    predictor: LoopCoefficients
    weights: Tuple[float, ...]  # Delta_hat(k) = sum_j weights[j] * tau_hat_p(k - j), j = 0..order


class ObserverState(NamedTuple):
    """State after sample ``k`` (see module docstring); ``history`` is newest first."""

    k: int
    z: float
    z_p: float
    tau_hat: float
    tau_hat_p: float
    delta_hat: float
    history: Tuple[float, ...]  # tau_hat_p(k-1), ..., tau_hat_p(k-order)
    q: float
    qd: float


def gain_names(order: int) -> Tuple[str, Optional[str]]:
    """FMU parameter names of the observer and predictor gains of an observer of ``order``.

    The conventional DOb has one gain, ``g`` (its predictor is unused); an HPDOb has ``g_o`` and
    ``g_p``.  This is the only place that knows it: the interface declaration, the adapter from
    FMU values and the messages of :func:`make_observer_params` ask here.

    >>> gain_names(0), gain_names(2)
    (('g', None), ('g_o', 'g_p'))
    """
    return ("g", None) if order == 0 else ("g_o", "g_p")


def gain_vector(model: DiscreteServo, g: float) -> Tuple[float, float]:
    """Observer gain ``L = g / |D_Dn|_1 [1, 1]^T``, eq. (21), so that ``L'D_Dn = g``."""
    norm1 = abs(model.b1) + abs(model.b2)
    return g / norm1, g / norm1


def loop_coefficients(model: DiscreteServo, g: float) -> LoopCoefficients:
    """Coefficients of the recursion eq. (7) for gain ``g`` (eq. 21) on ``model``."""
    l1, l2 = gain_vector(model, g)
    d1, d2 = model.b1, model.b2  # D_D = B_D
    ld = l1 * d1 + l2 * d2
    # L'(A + D L' - I): row vector; A - I = [[0, a12], [0, a22 - 1]] since a11 = 1, a21 = 0.
    c1 = ld * l1 + l1 * (model.a11 - 1.0) + l2 * model.a21
    c2 = ld * l2 + l1 * model.a12 + l2 * (model.a22 - 1.0)
    return LoopCoefficients(a=1.0 - ld, c1=c1, c2=c2, lb=l1 * model.b1 + l2 * model.b2, l1=l1, l2=l2)


def change_weights(order: int) -> Tuple[float, ...]:
    """Weights of ``Delta_hat(k) = sum_j w_j tau_hat_p(k-j)`` for a Taylor model of ``order``.

    ``Delta_hat = sum_{m=1..N} nabla^m tau_p / m!`` with ``nabla^m tau(k) = sum_j (-1)^j C(m, j)
    tau(k-j)`` (eq. 13-14).  Exact rational arithmetic, then rounded once.

    Examples
    --------
    >>> change_weights(1)
    (1.0, -1.0)
    >>> change_weights(2)
    (1.5, -2.0, 0.5)
    """
    if order == 0:
        return ()
    weights = [Fraction(0)] * (order + 1)
    for m in range(1, order + 1):
        for j in range(m + 1):
            weights[j] += Fraction((-1) ** j * math.comb(m, j), math.factorial(m))
    return tuple(float(w) for w in weights)


def make_observer_params(
    Jn: float,
    bn: float,
    Ts: float,
    g_o: float,
    g_p: Optional[float] = None,
    order: int = 0,
) -> ObserverParams:
    """Validate the parameters and precompute the coefficients of a DOb (``order = 0``) or HPDOb.

    Parameters
    ----------
    Jn, bn : float
        Nominal inertia (``> 0``) and viscous friction (``>= 0``).
    Ts : float
        Sampling period (``> 0``).
    g_o : float
        Observer gain of eq. (21), ``0 < g_o < 2`` (the error pole ``1 - g_o`` of eq. 9/20).
    g_p : float, optional
        Predictor gain, ``0 < g_p < 2``; required for ``order >= 1``, ignored for the DOb.
    order : int
        Order of the disturbance-change model: 0 (conventional DOb), 1 (eq. 18), 2 (eq. 19
        corrected), up to ``MAX_ORDER``.

    Raises
    ------
    ParameterError
        Naming the parameter, its value and the bound.
    """
    if isinstance(order, bool) or not isinstance(order, int) or not 0 <= order <= MAX_ORDER:
        raise ParameterError(f"order = {order!r} must be an integer with 0 <= order <= {MAX_ORDER}")
    Jn, bn, Ts = check("Jn", Jn), check("bn", bn), check("Ts", Ts)
    model = zoh_servo(Jn, bn, Ts)
    observer_gain, predictor_gain = gain_names(order)
    g_o = check(observer_gain, g_o)
    if predictor_gain is None:
        g_p = g_o if g_p is None else require_finite("g_p", g_p)
    else:
        if g_p is None:
            raise ParameterError(f"{predictor_gain} = None: an HPDOb of order {order} needs a predictor gain")
        g_p = check(predictor_gain, g_p)
    return ObserverParams(
        order=order,
        Jn=float(Jn),
        bn=float(bn),
        Ts=float(Ts),
        g_o=g_o,
        g_p=g_p,
        model=model,
        observer=loop_coefficients(model, g_o),
        predictor=loop_coefficients(model, g_p),
        weights=change_weights(order),
    )


def _check_inputs(q: float, qd: float, u_prev: Optional[float]) -> None:
    for name, value in (("q", q), ("qd", qd), ("u", u_prev)):
        if value is not None and not math.isfinite(value):
            raise NonFiniteError(f"input {name} = {value!r} is not finite")


def start(p: ObserverParams, q0: float, qd0: float, tau_hat_start: float = 0.0) -> ObserverState:
    """State at sample ``k = 0`` (docs/design.md section 2): no advance, ``tau_hat(0) = tau_hat_start``.

    ``z(0) = L_o'x(0) + tau_hat_start``; the predictor starts likewise, its history is
    ``tau_hat_p(-j) = tau_hat_p(0)``, so ``Delta_hat(0) = 0``.

    Raises
    ------
    NonFiniteError
        If an input is not finite, or ``L'x(0)`` overflows (finite but huge ``q0``, ``qd0``).
    ParameterError
        If ``tau_hat_start`` is not finite.
    """
    _check_inputs(q0, qd0, None)
    tau_hat_start = require_finite("tau_hat_start", tau_hat_start)
    o, pr = p.observer, p.predictor
    z = o.l1 * q0 + o.l2 * qd0 + tau_hat_start
    if p.order == 0:
        state = ObserverState(0, z, 0.0, tau_hat_start, 0.0, 0.0, (), q0, qd0)
    else:
        z_p = pr.l1 * q0 + pr.l2 * qd0 + tau_hat_start
        history = (tau_hat_start,) * p.order
        state = ObserverState(0, z, z_p, tau_hat_start, tau_hat_start, 0.0, history, q0, qd0)
    if not (math.isfinite(state.z) and math.isfinite(state.z_p)):  # step() checks what derives from them
        raise NonFiniteError(f"sample 0: the observer state is not finite (z = {state.z!r}, z_p = "
                             f"{state.z_p!r}): L'x(0) overflows for q = {q0!r}, qd = {qd0!r}")
    return state


def step(p: ObserverParams, s: ObserverState, q: float, qd: float, u_prev: float) -> ObserverState:
    """Advance from sample ``k-1`` to ``k`` (docs/design.md section 2), eq. (7)-(8), (12), (17)-(19).

    Parameters
    ----------
    p : ObserverParams
    s : ObserverState
        State after sample ``k-1``.
    q, qd : float
        Measured ``x(k)``.
    u_prev : float
        ``u(k-1)``, the torque applied to the plant over ``[t_{k-1}, t_k]``.

    Raises
    ------
    NonFiniteError
        If an input or the new estimate is not finite; ``s`` is untouched, so the caller keeps
        its last good state.
    """
    _check_inputs(q, qd, u_prev)
    o = p.observer
    # eq. (17): z_o(k) = (1 - L'D) z_o(k-1) + L'(A + D L' - I) x(k-1) + L'B u(k-1) + Delta_hat(k-1)
    z = o.a * s.z + o.c1 * s.q + o.c2 * s.qd + o.lb * u_prev + s.delta_hat
    tau_hat = z - o.l1 * q - o.l2 * qd  # eq. (8)
    if p.order == 0:
        new = ObserverState(s.k + 1, z, 0.0, tau_hat, 0.0, 0.0, (), q, qd)
    else:
        pr = p.predictor
        # eq. (12): the predictor is a conventional DOb with gain g_p
        z_p = pr.a * s.z_p + pr.c1 * s.q + pr.c2 * s.qd + pr.lb * u_prev
        tau_hat_p = z_p - pr.l1 * q - pr.l2 * qd
        # eq. (18)/(19): Delta_hat(k) = sum_j w_j tau_hat_p(k - j)
        history = (s.tau_hat_p,) + s.history[:-1]  # tau_hat_p(k-1), ..., tau_hat_p(k-N)
        w = p.weights
        delta_hat = w[0] * tau_hat_p
        for j, past in enumerate(history, start=1):
            delta_hat += w[j] * past
        new = ObserverState(s.k + 1, z, z_p, tau_hat, tau_hat_p, delta_hat, history, q, qd)
    if not (math.isfinite(new.tau_hat) and math.isfinite(new.tau_hat_p) and math.isfinite(new.delta_hat)):
        raise NonFiniteError(
            f"sample {s.k + 1}: the estimate is not finite (tau_hat = {new.tau_hat!r}); state kept"
        )
    return new


class Observer:
    """Stateful wrapper over :func:`start` and :func:`step` (no maths of its own).

    Examples
    --------
    >>> obs = Observer(make_observer_params(0.125, 0.045, 1e-4, g_o=0.15, g_p=0.15, order=1))
    >>> obs.start(0.0, 0.0)
    0.0
    >>> round(obs.step(0.0, 0.0, 0.0), 12)
    0.0
    """

    def __init__(self, params: ObserverParams) -> None:
        self.params = params
        self.state: Optional[ObserverState] = None

    def start(self, q0: float, qd0: float, tau_hat_start: float = 0.0) -> float:
        """Reset to sample 0 and return ``tau_hat(0)``."""
        self.state = start(self.params, q0, qd0, tau_hat_start)
        return self.state.tau_hat

    def step(self, q: float, qd: float, u_prev: float) -> float:
        """Process sample ``k`` (see :func:`step`) and return ``tau_hat(k)``."""
        if self.state is None:
            raise UsageError("Observer.step called before Observer.start")
        self.state = step(self.params, self.state, q, qd, u_prev)
        return self.state.tau_hat
