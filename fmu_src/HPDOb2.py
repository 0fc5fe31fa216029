"""``HPDOb2`` FMU: the second-order high-performance disturbance observer, eq. (10)-(17), (19).

Eq. (19) with the corrected weights ``3/2, -2, +1/2`` (docs/design.md section 1).  A fixed-step discrete
FMU: one doStep at ``t_k`` is sample ``k``; it receives ``q(k)``, ``qd(k)`` and ``u = u(k-1)`` and
outputs ``tau_hat(k)``, ``tau_hat_p(k)`` and ``delta_hat(k)`` (docs/design.md section 2).  Variables:
:data:`hpdob_fmu.core.fmu_variables.FMUS` ``["HPDOb2"]``; maths: :mod:`hpdob_fmu.core.observers`;
FMI plumbing: ``plumbing.ObserverSlave``.  The build replaces the placeholder package
``_hpdob_bundle`` by the FMU's private package.
"""

from _hpdob_bundle import plumbing


class HPDOb2(plumbing.ObserverSlave):
    """HPDOb of order 2 (eq. 19 corrected): parameters as :class:`HPDOb1`'s."""
