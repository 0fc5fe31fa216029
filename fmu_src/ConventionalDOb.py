"""``ConventionalDOb`` FMU: the conventional disturbance observer (DOb) of paper eq. (5)-(9).

A fixed-step discrete FMU: one doStep at ``t_k`` is sample ``k``; it receives ``q(k)``, ``qd(k)``
and ``u = u(k-1)`` (the plant's ``u_applied``) and outputs ``tau_hat(k)`` (docs/design.md section 2).
Variables: :data:`hpdob_fmu.core.fmu_variables.FMUS` ``["ConventionalDOb"]``; maths:
:mod:`hpdob_fmu.core.observers`; FMI plumbing: ``plumbing.ObserverSlave``.  The build replaces the
placeholder package ``_hpdob_bundle`` by the FMU's private, versioned package.
"""

from _hpdob_bundle import plumbing


class ConventionalDOb(plumbing.ObserverSlave):
    """Conventional DOb (order 0): parameters ``Jn``, ``bn``, ``Ts``, ``g``, ``tau_hat_start``."""
