"""The FMI 2.0 Co-Simulation state machine (FMI 2.0.x, section 4.2.4) as one table.

PythonFMU 0.7.0 does not track the state of a slave; ``plumbing`` does, and consults
:data:`ALLOWED` before each guarded call.  The states a slave passes through: instantiated ->
initializationMode -> stepComplete -> terminated (``fmi2Reset`` makes PythonFMU create a fresh
slave, so it needs no row).  A refused ``fmi2DoStep`` leaves the slave in stepComplete at the end of
the last accepted step (FMI's stepFailed state, which would forbid a retry, is not entered).
Standard library only, no FMI types: the same table serves every implementation of the FMUs.
"""

from __future__ import annotations

from typing import Dict, Tuple

INSTANTIATED, INITIALIZATION_MODE, STEP_COMPLETE, TERMINATED = (
    "instantiated", "initializationMode", "stepComplete", "terminated")
STATES: Tuple[str, ...] = (INSTANTIATED, INITIALIZATION_MODE, STEP_COMPLETE, TERMINATED)
"""The states, in the order of the table's columns (and of the life cycle)."""

_ = False
X = True
_TABLE: Dict[str, Tuple[bool, bool, bool, bool]] = {
    #                              instantiated  initializationMode  stepComplete  terminated
    "fmi2SetupExperiment":         (X,           _,                  _,            _),
    "fmi2EnterInitializationMode": (X,           _,                  _,            _),
    "fmi2ExitInitializationMode":  (_,           X,                  _,            _),
    "fmi2DoStep":                  (_,           _,                  X,            _),
    "fmi2Terminate":               (_,           _,                  X,            _),
    "fmi2GetReal":                 (_,           X,                  X,            X),
    "fmi2GetInteger":              (_,           X,                  X,            X),
    "fmi2GetBoolean":              (_,           X,                  X,            X),
    "fmi2GetString":               (_,           X,                  X,            X),
    "fmi2SetReal":                 (X,           X,                  X,            _),
    "fmi2SetInteger":              (X,           X,                  X,            _),
    "fmi2SetBoolean":              (X,           X,                  X,            _),
    "fmi2SetString":               (X,           X,                  X,            _),
}
del _, X

ALLOWED: Dict[str, Tuple[str, ...]] = {
    function: tuple(state for state, allowed in zip(STATES, row) if allowed) for function, row in _TABLE.items()}
"""FMI function -> the states in which it may be called (in :data:`STATES` order).  A setter may
still refuse a particular variable (a parameter after initialisation, an output)."""


def is_allowed(function: str, state: str) -> bool:
    """Whether the FMI function ``function`` may be called in ``state`` (``KeyError``: not in the table)."""
    return state in ALLOWED[function]


def refusal(function: str, state: str) -> str:
    """The reason ``function`` is refused in ``state``, naming the states that allow it."""
    return (f"{function} is not allowed in state {state} "
            f"(FMI 2.0 Co-Simulation state machine: only in {' or '.join(ALLOWED[function])})")
