"""Independent analytic oracle of the paper's observers, written from its matrices with numpy/scipy.

Nothing here imports :mod:`hpdob_fmu`; the tests compare the core against these functions.

Model (paper eq. 1-4, with the errata of docs/design.md section 1.2)
---------------------------------------------
``A_C = [[0, 1], [0, -bn/Jn]]`` (sign erratum), ``B_C = D_C = [0, 1/Jn]^T``;
``A_D = e^{A_C Ts}``, ``B_D = D_D = int_0^Ts e^{A_C s} B_C ds`` from ``expm`` of an augmented
matrix. The exact discrete nominal plant is ``x(k+1) = A_D x(k) + B_D u(k) - D_D tau(k)``, where
``tau(k)`` is the (nominal) disturbance held over ``[t_k, t_{k+1}]`` (eq. 4).

Observer (eq. 5-8, 10-12, 15-19, gains eq. 21) in matrix form
-------------------------------------------------------------
``L = g / |D_D|_1 [1, 1]^T``, so ``L^T D_D = g``;

``z_hat(k) = (1 - L^T D_D) z_hat(k-1) + L^T (A_D + D_D L^T - I) x(k-1) + L^T B_D u(k-1)
+ Delta_hat(k-1)`` (eq. 7, 12, 17), ``tau_hat(k) = z_hat(k) - L^T x(k)`` (eq. 8);
``Delta_hat(k) = sum_j w_j tau_hat_p(k-j)`` (eq. 18, corrected eq. 19).

Timing (docs/design.md section 2): at sample ``k`` the observer receives ``x(k)`` and ``u(k-1)`` and
advances from ``k-1`` with the stored ``x(k-1)``, ``u(k-1)`` and ``Delta_hat(k-1)``. Start:
``z(0) = L^T x(0) + tau_hat_start`` (both loops), ``tau_hat_p(-j) = tau_hat_p(0)``.

Which ``tau`` does ``tau_hat(k)`` estimate?
-------------------------------------------
Substituting the plant into eq. (7)-(8) gives, for every observer,

``tau_hat(k) = (1 - g) tau_hat(k-1) + g tau(k-1) + Delta_hat(k-1)``

because ``L^T (A_D x(k-1) + B_D u(k-1) - x(k)) = L^T D_D tau(k-1) = g tau(k-1)``. The estimate at
sample ``k`` is built from measurements up to ``x(k)``, which carry ``tau`` up to ``tau(k-1)``; it
is the estimate of ``tau(k)``, the disturbance acting over ``[t_k, t_{k+1}]`` (the one the control
``u(k)`` will meet): with ``z(k) = tau(k) + L^T x(k)`` (eq. 5) the error
``e(k) = z(k) - z_hat(k) = tau(k) - tau_hat(k)`` obeys eq. (9) / (20) exactly,
``e(k+1) = (1 - g) e(k) + Delta_tau(k) - Delta_hat(k)``, ``Delta_tau(k) = tau(k+1) - tau(k)``,
``e(0) = tau(0) - tau_hat_start``.

Error transfer functions (input: the sequence ``tau(k)``)
---------------------------------------------------------
From eq. (9): ``(z - 1 + g) E = (z - 1) T``, so ``E/T = (z - 1)/(z - 1 + g)``;
the predictor passes ``tau_hat_p/T = P(z) = 1 - (z-1)/(z-1+g_p) = g_p/(z - 1 + g_p)``;
the change model gives ``Delta_hat = W(z) P(z) T`` with ``W(z) = sum_j w_j z^{-j}``;
eq. (20): ``(z - 1 + g_o) E_o = (z - 1) T - W P T``, so
``E_o/T = ((z - 1) - W(z) g_p/(z - 1 + g_p)) / (z - 1 + g_o)``.
"""
from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np
from scipy.linalg import expm

#: Change-model weights ``w_j`` of ``Delta_hat(k) = sum_j w_j tau_hat_p(k-j)``.
DOB_WEIGHTS: tuple = ()
#: Eq. (18), first-order Taylor model.
HPDOB1_WEIGHTS = (1.0, -1.0)
#: Eq. (19) corrected (docs/design.md section 1): second-order Taylor model with backward differences.
HPDOB2_WEIGHTS = (1.5, -2.0, 0.5)
#: Eq. (19) as printed in the paper: biased (the weights sum to 1, not 0).
PRINTED_EQ19_WEIGHTS = (1.5, -2.0, 1.5)

WEIGHTS_BY_ORDER = {0: DOB_WEIGHTS, 1: HPDOB1_WEIGHTS, 2: HPDOB2_WEIGHTS}


class NominalModel(NamedTuple):
    """Continuous and exact-ZOH discrete nominal servo model, eq. (1), (3)-(4)."""

    A_C: np.ndarray
    B_C: np.ndarray
    A_D: np.ndarray
    B_D: np.ndarray
    D_D: np.ndarray
    A_D_minus_I: np.ndarray   # A_D - I computed without cancellation, = A_C int_0^Ts e^{A_C s} ds


class OracleRun(NamedTuple):
    """Sequences over samples ``k = 0..N`` of one observer run."""

    tau_hat: np.ndarray
    tau_hat_p: np.ndarray
    delta_hat: np.ndarray
    z: np.ndarray
    z_p: np.ndarray


def continuous_model(Jn: float, bn: float):
    """``A_C = [[0, 1], [0, -bn/Jn]]`` (sign erratum) and ``B_C = D_C = [0, 1/Jn]^T``, eq. (1)."""
    A_C = np.array([[0.0, 1.0], [0.0, -bn / Jn]])
    B_C = np.array([0.0, 1.0 / Jn])
    return A_C, B_C


def zoh(A_C: np.ndarray, B_C: np.ndarray, Ts: float):
    """Exact zero-order hold ``(A_D, B_D)`` of ``x' = A_C x + B_C u``, eq. (3)-(4):
    ``expm([[A_C, B_C], [0, 0]] Ts) = [[A_D, B_D], [0, 1]]`` (the tests' one matrix-exponential ZOH)."""
    m = np.zeros((3, 3))
    m[:2, :2] = A_C
    m[:2, 2] = B_C
    e = expm(m * Ts)
    return e[:2, :2], e[:2, 2].copy()


def nominal_model(Jn: float, bn: float, Ts: float) -> NominalModel:
    """Exact zero-order hold, eq. (3)-(4), by ``expm`` of augmented matrices.

    ``expm([[A_C, B_C], [0, 0]] Ts) = [[A_D, B_D], [0, 1]]`` and
    ``expm([[A_C, I], [0, 0]] Ts) = [[A_D, Gamma], [0, I]]`` with ``Gamma = int_0^Ts e^{A_C s} ds``,
    so that ``A_D - I = A_C Gamma`` without the cancellation of ``e^{-bn Ts/Jn} - 1``.
    """
    A_C, B_C = continuous_model(Jn, bn)
    A_D, B_D = zoh(A_C, B_C, Ts)
    big = np.zeros((4, 4))
    big[:2, :2] = A_C
    big[:2, 2:] = np.eye(2)
    gamma = expm(big * Ts)[:2, 2:]
    return NominalModel(A_C, B_C, A_D, B_D, B_D.copy(), A_C @ gamma)


def gain_vector(model: NominalModel, g: float) -> np.ndarray:
    """``L = g / |D_D|_1 [1, 1]^T``, eq. (21)."""
    return g / np.sum(np.abs(model.D_D)) * np.ones(2)


def simulate_plant(model: NominalModel, x0: Sequence[float], u: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Exact discrete nominal plant ``x(k+1) = A_D x(k) + B_D u(k) - D_D tau(k)``, eq. (4).

    Returns ``x`` of shape ``(N + 1, 2)`` for ``u``, ``tau`` of length ``N``.
    """
    n = len(u)
    x = np.empty((n + 1, 2))
    x[0] = x0
    for k in range(n):
        x[k + 1] = model.A_D @ x[k] + model.B_D * u[k] - model.D_D * tau[k]
    return x


def run_observer(model: NominalModel, g_o: float, g_p: float, weights: Sequence[float],
                 x: np.ndarray, u: np.ndarray, tau_hat_start: float = 0.0) -> OracleRun:
    """Run the DOb (``weights = ()``) or an HPDOb on measurements ``x(0..N)`` and ``u(0..N-1)``.

    Matrix form of eq. (5)-(8), (10)-(12), (15)-(17) with ``Delta_hat`` from ``weights``
    (eq. 18 / 19), timing of docs/design.md section 2.
    """
    weights = tuple(weights)
    n = len(x) - 1
    A_minus_I = model.A_D_minus_I
    L_o = gain_vector(model, g_o)
    L_p = gain_vector(model, g_p)
    # eq. (7)/(12)/(17): z_hat(k+1) = a z_hat(k) + c^T x(k) + lb u(k) [+ Delta_hat(k)]
    a_o = 1.0 - L_o @ model.D_D
    c_o = L_o @ (A_minus_I + np.outer(model.D_D, L_o))
    lb_o = L_o @ model.B_D
    a_p = 1.0 - L_p @ model.D_D
    c_p = L_p @ (A_minus_I + np.outer(model.D_D, L_p))
    lb_p = L_p @ model.B_D

    z = np.empty(n + 1)
    z_p = np.empty(n + 1)
    tau_hat = np.empty(n + 1)
    tau_hat_p = np.empty(n + 1)
    delta_hat = np.zeros(n + 1)
    # start, k = 0
    z[0] = L_o @ x[0] + tau_hat_start
    z_p[0] = L_p @ x[0] + tau_hat_start
    tau_hat[0] = z[0] - L_o @ x[0]
    tau_hat_p[0] = z_p[0] - L_p @ x[0]

    def change(k: int) -> float:
        if not weights:
            return 0.0
        # history tau_hat_p(-j) = tau_hat_p(0)
        return float(sum(w * tau_hat_p[max(k - j, 0)] for j, w in enumerate(weights)))

    delta_hat[0] = change(0)
    for k in range(1, n + 1):
        xk1, uk1 = x[k - 1], u[k - 1]
        z[k] = a_o * z[k - 1] + c_o @ xk1 + lb_o * uk1 + delta_hat[k - 1]   # eq. (17)
        z_p[k] = a_p * z_p[k - 1] + c_p @ xk1 + lb_p * uk1                  # eq. (12)
        tau_hat_p[k] = z_p[k] - L_p @ x[k]
        delta_hat[k] = change(k)                                             # eq. (18)/(19)
        tau_hat[k] = z[k] - L_o @ x[k]                                       # eq. (8)
    if not weights:
        tau_hat_p = np.zeros(n + 1)
        z_p = np.zeros(n + 1)
    return OracleRun(tau_hat, tau_hat_p, delta_hat, z, z_p)


# ---------------------------------------------------------------------------------------------
# Transfer functions, evaluated at complex z (numpy arrays allowed)

def dob_error_tf(z, g: float):
    """``E(z)/T(z) = (z - 1)/(z - 1 + g)`` from eq. (9)."""
    return (z - 1.0) / (z - 1.0 + g)


def predictor_tf(z, g_p: float):
    """``tau_hat_p(z)/T(z) = g_p/(z - 1 + g_p)`` (= 1 - predictor error TF)."""
    return g_p / (z - 1.0 + g_p)


def change_model_tf(z, weights: Sequence[float]):
    """``W(z) = sum_j w_j z^{-j}``, eq. (18)/(19)."""
    z = np.asarray(z, dtype=complex)
    return sum(w * z ** (-j) for j, w in enumerate(weights)) if weights else np.zeros_like(z)


def hpdob_error_tf(z, g_o: float, g_p: float, weights: Sequence[float]):
    """``E_o/T = ((z - 1) - W(z) P(z)) / (z - 1 + g_o)`` from eq. (9), (18)-(20)."""
    return ((z - 1.0) - change_model_tf(z, weights) * predictor_tf(z, g_p)) / (z - 1.0 + g_o)


def normwise_relative(got: np.ndarray, ref: np.ndarray) -> float:
    """``max|got - ref| / max|ref|``."""
    got = np.asarray(got, dtype=float)
    ref = np.asarray(ref, dtype=float)
    return float(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))


def fit_sinusoid(y: np.ndarray, theta: float, k: np.ndarray, phase: float = 0.0):
    """Least-squares fit ``y(k) ~ a sin(theta k + phase) + b cos(theta k + phase) + c``.

    For an input ``sin(theta k + phase)`` through a stable LTI ``H(z)``, the steady output is
    ``|H| sin(theta k + phase + arg H) = Re(H) sin(.) + Im(H) cos(.)``, so ``a + j b = H``.
    Returns ``(a + j b, c, residual)`` with the residual sequence of the fit.
    """
    arg = theta * k + phase
    basis = np.column_stack([np.sin(arg), np.cos(arg), np.ones_like(arg)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(coef[0], coef[1]), float(coef[2]), y - basis @ coef
