"""``zoh_servo`` = exact ZOH from scipy (docs/design.md section 1.3, eq. 3-4).

References: ``scipy.signal.cont2discrete(..., method="zoh")`` and ``scipy.linalg.expm`` of the
augmented matrix ``[[A_C, B_C], [0, 0]] Ts`` with ``A_C = [[0, 1], [0, -b/J]]`` (sign erratum),
``B_C = [0, 1/J]``; elementwise relative 1e-12 (zeros must be exact zeros), over a grid that includes
``b = 0``, ``b = 1e-12`` (where ``1 - e^{-b Ts/J}`` needs ``expm1``), large ``b Ts / J`` (up to 1e6,
``e^{-b Ts/J}`` underflows) and ``Ts`` from 1e-7 to 1e-1.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.signal import cont2discrete

import paper_oracle as po
from hpdob_fmu.core.discretization import zoh_servo

RTOL = 1e-12
INERTIAS = [1e-4, 0.125, 10.0]
FRICTIONS = [0.0, 1e-12, 0.045, 5.0, 1e3]
PERIODS = [1e-7, 1e-4, 1e-2, 1e-1]
GRID = list(itertools.product(INERTIAS, FRICTIONS, PERIODS))
GRID_IDS = [f"J{J:g}-b{b:g}-Ts{Ts:g}" for J, b, Ts in GRID]


def core_matrices(J, b, Ts):
    m = zoh_servo(J, b, Ts)
    return np.array([[m.a11, m.a12], [m.a21, m.a22]]), np.array([m.b1, m.b2])


@pytest.mark.parametrize("J, b, Ts", GRID, ids=GRID_IDS)
def test_zoh_servo_equals_expm(J, b, Ts):
    A_core, B_core = core_matrices(J, b, Ts)
    model = po.nominal_model(J, b, Ts)
    np.testing.assert_allclose(A_core, model.A_D, rtol=RTOL, atol=0)
    np.testing.assert_allclose(B_core, model.B_D, rtol=RTOL, atol=0)


@pytest.mark.parametrize("J, b, Ts", GRID, ids=GRID_IDS)
def test_zoh_servo_equals_cont2discrete(J, b, Ts):
    A_core, B_core = core_matrices(J, b, Ts)
    A_C, B_C = po.continuous_model(J, b)
    A_d, B_d, *_ = cont2discrete((A_C, B_C[:, None], np.eye(2), np.zeros((2, 1))), Ts, method="zoh")
    np.testing.assert_allclose(A_core, A_d, rtol=RTOL, atol=0)
    np.testing.assert_allclose(B_core, B_d[:, 0], rtol=RTOL, atol=0)


def test_continuous_model_sign_erratum():
    """The damping entry is ``-b/J`` (the paper prints ``+b/J``): the velocity decays."""
    A_C, B_C = po.continuous_model(0.125, 0.045)
    np.testing.assert_array_equal(A_C, [[0.0, 1.0], [0.0, -0.36]])
    np.testing.assert_array_equal(B_C, [0.0, 8.0])
    a22 = zoh_servo(0.125, 0.045, 1e-3).a22
    assert 0.0 < a22 < 1.0
    np.testing.assert_allclose(a22, np.exp(-0.36e-3), rtol=1e-15)


def test_expm_identity_reference_is_consistent():
    """Self-check of the oracle: the two augmented ``expm`` agree (``A_D - I = A_C Gamma``)."""
    for J, b, Ts in GRID:
        m = po.nominal_model(J, b, Ts)
        np.testing.assert_allclose(m.A_D_minus_I + np.eye(2), m.A_D, rtol=1e-13,
                                   atol=1e-14)  # expm is absolutely accurate
