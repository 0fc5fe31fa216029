"""z-domain transfer functions of the DOb and HPDOb on the exact discrete nominal plant, eq. (9), (20).

On the exact zero-order-hold nominal plant ``x(k+1) = A x(k) + B u(k) - D tau(k)`` (eq. 3-4,
``D = B``, ``tau`` the nominal disturbance acting over ``[t_k, t_{k+1}]``), the auxiliary-variable
recursion eq. (7)/(17) with ``tau_hat(k) = z(k) - L'x(k)`` (eq. 8) collapses, for any input ``u``, to

    tau_hat(k) = (1 - g) tau_hat(k-1) + g tau(k-1) + Delta_hat(k-1),         g = L'D

(use ``(1 - g) z(k-1) = (1 - g)(tau_hat(k-1) + L'x(k-1))`` and substitute the plant).  The error
``e = tau - tau_hat`` therefore obeys ``e(k) = (1 - g) e(k-1) + tau(k) - tau(k-1) - Delta_hat(k-1)``,
which is eq. (9)/(20) with the one-sample timing of docs/design.md section 2 (``Delta_hat(k-1)`` enters
``z(k)``).  With the predictor ``T_p/T = g_p / (z - a_p)`` (eq. 12) and the change model
``Delta_hat = W(z) T_p``, ``W(z) = sum_j w_j z^-j`` (eq. 18, corrected eq. 19):

    E/T = [(z - 1) - W(z) g_p / (z - a_p)] / (z - a_o),        a = 1 - g,

so the DOb (``W = 0``) has ``E/T = (z - 1)/(z - (1 - g))`` and ``T_hat/T = 1 - E/T``.

Measurement noise ``n`` added to ``x`` (the observer sees ``x + n``; ``u`` is the applied torque, not
noisy) reaches the estimate through ``T_hat/N_i = (c_i + W T_p/N_i)/(z - a_o) - l_i`` with
``T_p/N_i = (c_{p,i} - l_{p,i}(z - a_p))/(z - a_p)`` (``c = L'(A + D L' - I)`` of eq. 7).

Transfer functions are :class:`DiscreteTF` records of numerator/denominator polynomials in ``z``
(highest power first, as :mod:`numpy` and :mod:`scipy.signal`).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np
import scipy.linalg
import scipy.signal

from ..core.errors import ParameterError, require_positive
from ..core.observers import LoopCoefficients, ObserverParams

NOISE_CHANNELS = ("q", "qd")


class DiscreteTF(NamedTuple):
    """Rational transfer function ``num(z)/den(z)`` with sampling period ``Ts``.

    ``num`` and ``den`` are coefficient arrays, highest power of ``z`` first.
    """

    num: np.ndarray
    den: np.ndarray
    Ts: float

    def __call__(self, z):
        """Evaluate at complex ``z`` (scalar or array)."""
        z = np.asarray(z, dtype=complex)
        return np.polyval(self.num, z) / np.polyval(self.den, z)

    def to_dlti(self) -> scipy.signal.dlti:
        """The same system as a :class:`scipy.signal.dlti`."""
        return scipy.signal.dlti(self.num, self.den, dt=self.Ts)

    def poles(self) -> np.ndarray:
        """Roots of the denominator."""
        return np.roots(self.den)


def _tf(num, den, Ts: float) -> DiscreteTF:
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.atleast_1d(np.asarray(den, dtype=float))
    return DiscreteTF(num if num.size else np.zeros(1), den, float(Ts))


def _pole(c: LoopCoefficients) -> np.ndarray:
    """``z - a`` with ``a = 1 - L'D``: the error pole of eq. (9)."""
    return np.array([1.0, -c.a])


def _weights_poly(p: ObserverParams) -> np.ndarray:
    """``z^N W(z) = sum_j w_j z^(N-j)`` (eq. 18/19 as a polynomial), highest power first."""
    return np.array(p.weights, dtype=float)


def predictor_tf(p: ObserverParams) -> DiscreteTF:
    """``T_hat_p/T = g_p / (z - a_p)``: the predictor of eq. (10)-(12), a DOb with gain ``g_p``."""
    g_p = 1.0 - p.predictor.a
    return _tf([g_p], _pole(p.predictor), p.Ts)


def error_tf(p: ObserverParams) -> DiscreteTF:
    """``E/T`` from the nominal disturbance to the error ``tau - tau_hat``, eq. (9) / (20).

    Parameters
    ----------
    p : ObserverParams
        From :func:`~hpdob_fmu.core.observers.make_observer_params` (order 0 = DOb).

    Returns
    -------
    DiscreteTF
        DOb: ``(z - 1)/(z - a_o)``; HPDOb of order ``N``:
        ``[(z - 1)(z - a_p) z^N - g_p z^N W(z)] / [z^N (z - a_p)(z - a_o)]``.

    Examples
    --------
    >>> from hpdob_fmu.core.observers import make_observer_params
    >>> tf = error_tf(make_observer_params(0.125, 0.045, 1e-4, g_o=0.25))
    >>> float(abs(tf(1.0))), round(float(abs(tf(-1.0))), 6)
    (0.0, 1.142857)
    """
    z_minus_1 = np.array([1.0, -1.0])
    if p.order == 0:
        return _tf(z_minus_1, _pole(p.observer), p.Ts)
    g_p = 1.0 - p.predictor.a
    z_n = np.zeros(p.order + 1)
    z_n[0] = 1.0  # z^N
    num = np.polysub(np.polymul(np.polymul(z_minus_1, _pole(p.predictor)), z_n), g_p * _weights_poly(p))
    den = np.polymul(np.polymul(z_n, _pole(p.predictor)), _pole(p.observer))
    return _tf(num, den, p.Ts)


def estimate_tf(p: ObserverParams) -> DiscreteTF:
    """``T_hat/T = 1 - E/T`` from the nominal disturbance to its estimate (eq. 8 on eq. 4)."""
    e = error_tf(p)
    return _tf(np.polysub(e.den, e.num), e.den, p.Ts)


def noise_tf(p: ObserverParams, channel: str) -> DiscreteTF:
    """From measurement noise on ``q`` or ``qd`` to ``tau_hat`` (eq. 7-8, 12, 17-19).

    Parameters
    ----------
    p : ObserverParams
    channel : {"q", "qd"}
        The measured state the noise is added to (the applied torque ``u`` is noise-free).

    Returns
    -------
    DiscreteTF
        ``(c_i + W T_p/N_i)/(z - a_o) - l_i`` (DOb: ``W = 0``) with ``c = L'(A + D L' - I)``.
    """
    if channel not in NOISE_CHANNELS:
        raise ParameterError(f"channel = {channel!r} must be one of {NOISE_CHANNELS}")
    i = NOISE_CHANNELS.index(channel)
    o, pr = p.observer, p.predictor
    c_o, l_o = (o.c1, o.c2)[i], (o.l1, o.l2)[i]
    pole_o = _pole(o)
    if p.order == 0:
        # (c - l (z - a)) / (z - a)
        return _tf(np.polysub([c_o], l_o * pole_o), pole_o, p.Ts)
    c_p, l_p = (pr.c1, pr.c2)[i], (pr.l1, pr.l2)[i]
    pole_p = _pole(pr)
    z_n = np.zeros(p.order + 1)
    z_n[0] = 1.0
    tp_num = np.polysub([c_p], l_p * pole_p)  # T_p/N_i = tp_num / (z - a_p)
    zn_pole_p = np.polymul(z_n, pole_p)
    inner = np.polyadd(c_o * zn_pole_p, np.polymul(_weights_poly(p), tp_num))
    den = np.polymul(zn_pole_p, pole_o)
    return _tf(np.polysub(inner, l_o * den), den, p.Ts)


def frequency_response(tf: DiscreteTF, frequencies_hz: Sequence[float]) -> np.ndarray:
    """Complex ``tf(e^{j 2 pi f Ts})`` on a grid of frequencies in Hz (``0 <= f <= 1/(2 Ts)``)."""
    f = np.asarray(frequencies_hz, dtype=float)
    nyquist = 0.5 / tf.Ts
    if f.size and (np.min(f) < 0.0 or np.max(f) > nyquist * (1.0 + 1e-12)):
        raise ParameterError(
            f"frequencies span [{np.min(f)!r}, {np.max(f)!r}] Hz but must lie in [0, {nyquist!r}] Hz"
        )
    return tf(np.exp(2j * math.pi * f * tf.Ts))


def frequency_grid(Ts: float, n: int = 400, f_min: float = 0.1) -> np.ndarray:
    """Logarithmic grid from ``f_min`` Hz to the Nyquist frequency ``1/(2 Ts)`` (included)."""
    Ts = require_positive("Ts", Ts)
    f_min = require_positive("f_min", f_min)
    nyquist = 0.5 / Ts
    if not f_min < nyquist:
        raise ParameterError(f"f_min = {f_min!r} must be < the Nyquist frequency {nyquist!r} Hz")
    return np.geomspace(f_min, nyquist, int(n))


def nyquist_gain(tf: DiscreteTF) -> float:
    """``|tf(-1)|``, the gain at the Nyquist frequency (the noise gain of eq. 7/17 estimates)."""
    return float(abs(tf(-1.0)))


def peak_gain(tf: DiscreteTF, n: int = 20001) -> tuple[float, float]:
    """Largest ``|tf|`` on ``n`` equally spaced frequencies from 0 to Nyquist: ``(gain, frequency_hz)``.

    The peak (H-infinity norm on the grid) is where the higher sensitivity of the HPDOb to noise
    shows; its Nyquist gain alone can be lower than the DOb's (HPDOb1 has a notch near Nyquist).
    """
    f = np.linspace(0.0, 0.5 / tf.Ts, int(n))
    magnitude = np.abs(frequency_response(tf, f))
    i = int(np.argmax(magnitude))
    return float(magnitude[i]), float(f[i])


def rms_gain(tf: DiscreteTF) -> float:
    """H2 norm ``sqrt(sum_k h(k)^2)``: RMS output per unit RMS of white input noise.

    Computed exactly from a state-space realisation and the discrete Lyapunov equation.
    """
    if np.max(np.abs(tf.poles()), initial=0.0) >= 1.0:
        raise ParameterError("rms_gain needs a stable transfer function (all poles inside |z| < 1)")
    a, b, c, d = scipy.signal.tf2ss(tf.num, tf.den)
    if a.size == 0:
        return float(abs(d[0, 0]))
    gram = scipy.linalg.solve_discrete_lyapunov(a, b @ b.T)
    return float(math.sqrt(max((c @ gram @ c.T)[0, 0] + d[0, 0] ** 2, 0.0)))
