"""``HPDOb1`` FMU: the first-order high-performance disturbance observer, paper eq. (10)-(18).

A fixed-step discrete FMU: one doStep at ``t_k`` is sample ``k``; it receives ``q(k)``, ``qd(k)``
and ``u = u(k-1)`` and outputs ``tau_hat(k)``, the predictor's ``tau_hat_p(k)`` and the predicted
change ``delta_hat(k)`` (docs/design.md section 2).  Variables: :data:`hpdob_fmu.core.fmu_variables.FMUS`
``["HPDOb1"]``; maths: :mod:`hpdob_fmu.core.observers`; FMI plumbing: ``plumbing.ObserverSlave``.
The build replaces the placeholder package ``_hpdob_bundle`` by the FMU's private package.
"""

from _hpdob_bundle import plumbing


class HPDOb1(plumbing.ObserverSlave):
    """HPDOb of order 1 (eq. 18): parameters ``Jn``, ``bn``, ``Ts``, ``g_p``, ``g_o``, ``tau_hat_start``."""
