"""The words for the FMI interface a component runs under and for the master's integrators, declared
once for the master, the SSP reader and the command line (docs/design.md section 4).

A component runs as Co-Simulation (``cs``: the FMU steps itself, ``doStep``) or as Model Exchange
(``me``: the master integrates its continuous states between communication points and handles its
time events).  The SSP file says which with the standard attribute ``ssd:Component/@implementation``
(``CoSimulation``, ``ModelExchange`` or ``any``, the importer's choice: here Co-Simulation, what
the master always did); ``hpdob-fmu simulate --interface NAME=me|cs`` overrides it per component.
"""

INTERFACES = ("cs", "me")
"""Co-Simulation or Model Exchange."""
SSP_IMPLEMENTATIONS = {"CoSimulation": "cs", "ModelExchange": "me", "any": None}
"""``ssd:Component/@implementation`` -> interface (``None``: the importer chooses, Co-Simulation)."""
DEFAULT_INTERFACE = "cs"
"""The interface of a component that names none (or ``any``)."""

INTEGRATORS = ("rk4", "cvode")
"""How the master integrates a Model Exchange component: fixed-step classical Runge-Kutta (the same
arithmetic as the Co-Simulation plant's sub-steps) or SUNDIALS CVode (BDF) through FMPy."""
DEFAULT_INTEGRATOR = "rk4"
DEFAULT_RTOL = 1e-10
"""Relative tolerance of CVode (absolute: this times each state's nominal value)."""
EVENT_TOLERANCE = 1e-12
"""A time event within this times ``max(1, |t|)`` of a segment's end is handled at that end [s]."""
