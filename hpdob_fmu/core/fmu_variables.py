"""The single declaration of every FMU's interface: variables, units, defaults, bounds, equations.

Everything the outside world sees of the five FMUs (docs/design.md section 3) is declared here, once: the
slaves in ``fmu_src/`` register their variables from it, the build (:mod:`hpdob_fmu.fmus.pythonfmu`) writes
units, bounds, dependencies and the documentation from it, and the tables of docs/fmus.md and the tests are
generated from or checked against it.  Standard library only: this module is bundled into every
FMU together with the rest of :mod:`hpdob_fmu.core`.

Start values and bounds are not written here: they are the tables :data:`.parameters.DEFAULTS` and
:data:`.parameters.BOUNDS`, which the core's validators read too, so an FMU and the core refuse a
value with the same message (:func:`check_parameter`).

Examples
--------
>>> FMU_NAMES
('ConventionalDOb', 'HPDOb1', 'HPDOb2', 'ServoPlant', 'PDController')
>>> v = variable("HPDOb1", "g_o")
>>> v.start, bound_text(v)
(0.15, '0 < g_o < 2')
"""

from __future__ import annotations

import math
from typing import Dict, Iterable, NamedTuple, Optional, Tuple, Union

from . import parameters
from .controller import ReferenceParams
from .errors import UsageError, format_number
from .observers import gain_names
from .plant import DisturbanceParams
from .start_values import STARTS

Value = Union[float, int, bool]

DEFAULT_SAMPLES = 1000
"""Samples of a bare ``fmpy simulate`` of a fixed-step FMU: fmpy takes at most 1000 output steps
from ``DefaultExperiment``, so ``stopTime = DEFAULT_SAMPLES * Ts`` keeps its step equal to ``Ts``."""

UNITS: Dict[str, Dict[str, int]] = {
    # unit name -> SI base-unit exponents (FMI 2.0 UnitDefinitions/Unit/BaseUnit)
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg.m2": {"kg": 1, "m": 2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
}


class Variable(NamedTuple):
    """One FMI scalar variable; ``low``/``high`` bound parameters (strict when ``*_open``)."""

    name: str
    causality: str  # "parameter" | "input" | "output" | "local" (native Model Exchange only)
    variability: str  # "fixed" | "continuous" | "discrete"
    type: str  # "Real" | "Integer" | "Boolean"
    start: Value  # parameters and inputs: the FMI start value; outputs: the value before init
    unit: str  # a key of UNITS, or "" (dimensionless)
    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    high_open: bool = False
    initial_dependencies: Tuple[str, ...] = ()  # outputs: the knowns their initial value depends on
    derivative: Optional[str] = None  # a state derivative (causality "local"): the name of its state


class FmuDeclaration(NamedTuple):
    """One FMU: model name, summary, timing and variables (in value-reference order)."""

    name: str
    description: str
    fixed_step: bool  # one doStep = one sample of period Ts; canHandleVariableCommunicationStepSize=false
    variables: Tuple[Variable, ...]
    equations: str  # plain-text equations for documentation/index.html
    stop_time: float  # DefaultExperiment
    step_size: float
    model_exchange: Tuple[Variable, ...] = ()
    """Variables only the native FMUs have, for their Model Exchange interface, after the declared
    ones (value references go on from there): a continuous FMU's state derivatives and the
    parameters its time events need.  The PythonFMU flavour (Co-Simulation only) has none."""


def parameter(name: str, start: Value, unit: str, description: str, low=None, high=None,
              low_open: bool = False, high_open: bool = False) -> Variable:
    """A fixed parameter; its type follows ``start`` (``bool`` -> Boolean, ``int`` -> Integer)."""
    return Variable(name, "parameter", "fixed", parameters.fmi_type(start), start, unit, description, low, high, low_open, high_open)


def declared(name: str, unit: str, description: str) -> Variable:
    """A fixed parameter whose start value and bound are those of :mod:`.parameters`."""
    b = parameters.BOUNDS.get(name, parameters.Bound())
    return parameter(name, parameters.DEFAULTS[name], unit, description, *b)


def real_input(name: str, unit: str, description: str) -> Variable:
    """A Real input with start value 0."""
    return Variable(name, "input", "continuous", "Real", 0.0, unit, description)


def real_output(name: str, unit: str, description: str, depends_on: Tuple[str, ...],
                variability: str = "discrete") -> Variable:
    """A Real output (``initial="calculated"``); ``depends_on`` lists the knowns of its initial value."""
    return Variable(name, "output", variability, "Real", 0.0, unit, description,
                    initial_dependencies=tuple(depends_on))


_PLANT_STOP, _PLANT_STEP = 1.0, 1e-3


def _nominal() -> Tuple[Variable, ...]:
    return (
        declared("Jn", "kg.m2", "Nominal inertia Jn"),
        declared("bn", "N.m.s/rad", "Nominal viscous friction bn"),
        declared("Ts", "s", "Sampling period; every doStep must be one period"),
    )


def _gain(name: str, what: str) -> Variable:
    return declared(name, "", f"{what} gain g of eq. (21), L = g/|D_Dn|_1 [1, 1]; error pole 1 - g")


_OBSERVER_INPUTS = (
    real_input("q", "rad", "Measured position q(k) at t_k"),
    real_input("qd", "rad/s", "Measured velocity q'(k) at t_k"),
    real_input("u", "N.m", "u(k-1): torque applied over [t_(k-1), t_k] (the plant's u_applied)"),
)
_TAU_HAT_START = declared("tau_hat_start", "N.m", "Initial estimate tau_hat(0)")
_TAU_HAT = real_output("tau_hat", "N.m", "Disturbance estimate tau_hat(k) after the doStep at t_k",
                       ("tau_hat_start",))

_DOB_EQUATIONS = """\
Nominal plant (exact ZOH of Jn q'' + bn q' = u - tau_dn, A_Cn = [[0, 1], [0, -bn/Jn]]):
    x(k+1) = A_Dn x(k) + B_Dn u(k) - D_Dn tau_dn(k),   D_Dn = B_Dn
Gain, eq. (21):      L = g / |D_Dn|_1 [1, 1]^T   (L'D_Dn = g, error pole 1 - g, 0 < g < 2)
Observer, eq. (7):   z(k) = (1 - L'D) z(k-1) + L'(A + D L' - I) x(k-1) + L'B u(k-1)
Estimate, eq. (8):   tau_hat(k) = z(k) - L' x(k)
Start (k = 0):       z(0) = L' x(0) + tau_hat_start, no advance.
Timing: the doStep at t_k receives q(k), qd(k) and u(k-1) and outputs tau_hat(k)."""

_HPDOB_EQUATIONS = """\
Predictor, eq. (10)-(12): the conventional DOb with gain g_p gives tau_hat_p(k).
Change model, eq. (13)-(14): Delta_hat(k) = sum_(m=1..N) nabla^m tau_hat_p(k) / m!
    N = 1 (HPDOb1, eq. 18):  Delta_hat(k) = tau_hat_p(k) - tau_hat_p(k-1)
    N = 2 (HPDOb2, eq. 19 corrected): 3/2 tau_hat_p(k) - 2 tau_hat_p(k-1) + 1/2 tau_hat_p(k-2)
Observer, eq. (17):  z_o(k) = (1 - L_o'D) z_o(k-1) + L_o'(A + D L_o' - I) x(k-1) + L_o'B u(k-1)
                              + Delta_hat(k-1)
Estimate:            tau_hat(k) = z_o(k) - L_o' x(k)
Start (k = 0): z_o(0) = L_o' x(0) + tau_hat_start, z_p likewise; tau_hat_p(-j) = tau_hat_p(0),
    so Delta_hat(0) = 0.
Timing: the doStep at t_k receives q(k), qd(k) and u(k-1) and outputs tau_hat(k)."""


def _observer(name: str, order: int) -> FmuDeclaration:
    observer_gain, predictor_gain = gain_names(order)
    if predictor_gain is None:
        gains: Tuple[Variable, ...] = (_gain(observer_gain, "Observer"),)
        outputs: Tuple[Variable, ...] = (_TAU_HAT,)
        summary = "Conventional discrete disturbance observer (DOb), eq. (5)-(9)"
        equations = _DOB_EQUATIONS
    else:
        gains = (_gain(predictor_gain, "Predictor"), _gain(observer_gain, "Observer"))
        outputs = (
            _TAU_HAT,
            real_output("tau_hat_p", "N.m", "Predictor estimate tau_hat_p(k)", ("tau_hat_start",)),
            real_output("delta_hat", "N.m", "Predicted disturbance change Delta_hat(k)", ()),
        )
        summary = f"High-performance disturbance observer of order {order} (HPDOb{order}), eq. (10)-(20)"
        equations = _DOB_EQUATIONS.split("\n")[0] + "\n" + _HPDOB_EQUATIONS
    ts = parameters.DEFAULTS["Ts"]
    return FmuDeclaration(name, summary, True, _nominal() + gains + (_TAU_HAT_START,) + _OBSERVER_INPUTS + outputs,
                          equations, DEFAULT_SAMPLES * ts, ts)


_DISTURBANCE_DEPENDENCIES = ("q0", "qd0") + DisturbanceParams._fields + ("tau_in",)

_SERVO = FmuDeclaration(
    "ServoPlant",
    "Servo J q'' + b q' = u - tau_d with a switchable nonlinear disturbance and a sensor model",
    False,
    (
        declared("J", "kg.m2", "Inertia J"),
        declared("b", "N.m.s/rad", "Viscous friction b"),
        declared("q0", "rad", "Initial position"),
        declared("qd0", "rad/s", "Initial velocity"),
        declared("n_substeps", "", "RK4 sub-steps per communication step"),
        declared("coulomb", "N.m", "Coulomb friction level (0 = off)"),
        declared("coulomb_velocity", "rad/s", "Width of the smooth zero crossing: coulomb*tanh(qd/coulomb_velocity)"),
        declared("gravity", "N.m", "Position-dependent load gravity*sin(q) (0 = off)"),
        declared("periodic_amplitude", "N.m", "Periodic load amplitude (0 = off)"),
        declared("periodic_frequency", "Hz", "Periodic load frequency"),
        declared("periodic_phase", "rad", "Periodic load phase"),
        declared("step_load", "N.m", "Step load applied for t >= step_time (0 = off)"),
        declared("step_time", "s", "Switch-on time of the step load"),
        declared("encoder_counts", "", "Encoder counts per revolution (0 = exact q)"),
        declared("velocity_noise", "rad/s", "Standard deviation of the Gaussian velocity noise (0 = off)"),
        declared("seed", "", "Seed of the velocity-noise generator"),
        real_input("u", "N.m", "Motor torque, held over the communication step"),
        real_input("tau_in", "N.m", "Extra external load (part of tau_d), held over the step"),
        real_output("q", "rad", "Measured position at the communication point", ("q0", "encoder_counts")),
        real_output("qd", "rad/s", "Measured velocity at the communication point",
                    ("qd0", "velocity_noise", "seed")),
        real_output("u_applied", "N.m", "Torque applied over the last step (0 before the first step)", ()),
        real_output("tau_d", "N.m", "True external disturbance at the communication point (includes tau_in)",
                    _DISTURBANCE_DEPENDENCIES),
        real_output("q_true", "rad", "True position at the communication point (no sensor model)", ("q0",),
                    "continuous"),
        real_output("qd_true", "rad/s", "True velocity at the communication point (no sensor model)", ("qd0",),
                    "continuous"),
    ),
    """\
Plant, eq. (1) with A_C = [[0, 1], [0, -b/J]]:   J q'' + b q' = u - tau_d
Disturbance: tau_d = coulomb tanh(q'/coulomb_velocity) + gravity sin(q)
             + periodic_amplitude sin(2 pi periodic_frequency t + periodic_phase)
             + step_load [t >= step_time] + tau_in
Integration: u and tau_in held over [t, t + h]; n_substeps classical RK4 sub-steps per
             communication step (split at step_time); any step size is accepted.
Sensor:      q_m = round(q / res) res, res = 2 pi / encoder_counts (if > 0);
             qd_m = q' + N(0, velocity_noise^2) from a generator seeded with seed (if > 0).
Outputs at the communication point t: q_m, qd_m, u_applied = u held over the last step,
             tau_d(t) (the true disturbance, not the nominal tau_dn of eq. (2)),
             q_true, qd_true (the true state, for analysis when the sensor model is on).""",
    _PLANT_STOP,
    _PLANT_STEP,
    (
        declared("sensor_period", "s", "Model Exchange: period of the sensor's samples, time events at t_start + j "
                 "sensor_period (Co-Simulation samples at every communication point)"),
        Variable("der(q_true)", "local", "continuous", "Real", 0.0, "rad/s", "Model Exchange: derivative of q_true",
                 derivative="q_true"),
        Variable("der(qd_true)", "local", "continuous", "Real", 0.0, "rad/s2",
                 "Model Exchange: derivative of qd_true, (u - tau_d - b qd_true) / J", derivative="qd_true"),
    ),
)

_REFERENCE_DESCRIPTIONS = {
    "q_set": ("rad", "Set point held for t < t_track (regulation)"),
    "t_track": ("s", "Start of trajectory tracking"),
    "track_amplitude": ("rad", "Amplitude of the tracked sinusoid about q_set"),
    "track_frequency": ("Hz", "Frequency of the tracked sinusoid"),
    "blend_time": ("s", "Duration of the quintic fade-in of the sinusoid"),
}

_CONTROLLER_DECLARATION = FmuDeclaration(
    "PDController",
    "PD position controller with disturbance feedback and a built-in reference trajectory",
    True,
    (
        declared("Kp", "1/s2", "Proportional gain"),
        declared("Kd", "1/s", "Derivative gain"),
    )
    + _nominal()
    + (declared("use_dob", "", "Feed the disturbance estimate tau_hat back"),)
    + tuple(declared(name, unit, text) for name, (unit, text) in _REFERENCE_DESCRIPTIONS.items())
    + (
        real_input("q", "rad", "Measured position q(k) at t_k"),
        real_input("qd", "rad/s", "Measured velocity q'(k) at t_k"),
        real_input("tau_hat", "N.m", "Disturbance estimate tau_hat(k) of the observer"),
        real_output("u", "N.m", "Control torque u(k), to be held by the plant over [t_k, t_(k+1)] "
                    "(0 before the first doStep)", ()),
        real_output("q_ref", "rad", "Reference position q_ref(t_k)", ReferenceParams._fields),
        real_output("qd_ref", "rad/s", "Reference velocity q'_ref(t_k)", ReferenceParams._fields),
    ),
    """\
Control law (docs/design.md section 3), at t_k = t_start + k Ts with the inputs set at t_k:
    u(k) = Jn (qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)) + bn qd + use_dob tau_hat(k)
Reference (time tau_k = k Ts from the first doStep):
    tau_k < t_track:  q_ref = q_set                                      (regulation)
    tau_k >= t_track: q_ref = q_set + track_amplitude s(x) sin(2 pi track_frequency (tau_k - t_track)),
                      s(x) = 10 x^3 - 15 x^4 + 6 x^5, x = min((tau_k - t_track)/blend_time, 1)
Before the first doStep: u = 0 (no sample taken yet), q_ref = q_ref(0), qd_ref = qd_ref(0).""",
    DEFAULT_SAMPLES * parameters.DEFAULTS["Ts"],
    parameters.DEFAULTS["Ts"],
)

def with_start_values(declaration: FmuDeclaration, starts: Dict[str, Value]) -> FmuDeclaration:
    """``declaration`` with the start values ``starts`` (parameter name -> value, already checked).

    A fixed-step FMU given another ``Ts`` gets its ``DefaultExperiment`` step (and the stop time of
    :data:`DEFAULT_SAMPLES` samples) from it.
    """
    if not starts:
        return declaration
    unknown = sorted(set(starts) - {v.name for v in native_variables(declaration) if v.causality == "parameter"})
    if unknown:
        raise KeyError(f"{declaration.name} has no parameter {', '.join(unknown)}")

    def started(variables: Tuple[Variable, ...]) -> Tuple[Variable, ...]:
        return tuple(v._replace(start=starts[v.name]) if v.name in starts else v for v in variables)

    changed = declaration._replace(variables=started(declaration.variables),
                                   model_exchange=started(declaration.model_exchange))
    if declaration.fixed_step and "Ts" in starts:
        ts = float(starts["Ts"])
        changed = changed._replace(step_size=ts, stop_time=DEFAULT_SAMPLES * ts)
    return changed


FMUS: Dict[str, FmuDeclaration] = {
    d.name: with_start_values(d, STARTS.get(d.name, {}))
    for d in (
        _observer("ConventionalDOb", 0),
        _observer("HPDOb1", 1),
        _observer("HPDOb2", 2),
        _SERVO,
        _CONTROLLER_DECLARATION,
    )
}
"""Every FMU, in build order; adding an FMU = adding a declaration here and a slave in fmu_src/."""

FMU_NAMES: Tuple[str, ...] = tuple(FMUS)


def fmu_names(names: Optional[Iterable[str]] = None) -> Tuple[str, ...]:
    """``names`` as a tuple (default: every FMU, :data:`FMU_NAMES`), the builders' one check of them:
    :class:`~.errors.UsageError` naming the unknown ones."""
    names = FMU_NAMES if names is None else tuple(names)
    unknown = [n for n in names if n not in FMUS]
    if unknown:
        raise UsageError(f"unknown FMU name(s) {unknown}; expected some of {list(FMU_NAMES)}")
    return names

OBSERVER_ORDERS: Dict[str, int] = {"ConventionalDOb": 0, "HPDOb1": 1, "HPDOb2": 2}


def native_variables(declaration: FmuDeclaration) -> Tuple[Variable, ...]:
    """The variables of ``declaration``'s native FMUs, in value-reference order: the declared ones,
    then the Model Exchange ones (:attr:`FmuDeclaration.model_exchange`)."""
    return declaration.variables + declaration.model_exchange


def variable(fmu: str, name: str) -> Variable:
    """The declaration of variable ``name`` of FMU ``fmu``, a native-only one included (KeyError if
    there is none)."""
    for v in native_variables(FMUS[fmu]):
        if v.name == name:
            return v
    raise KeyError(f"{fmu} has no variable {name!r}")


def bound_text(v: Variable) -> str:
    """Human-readable bound of a variable, e.g. ``'0 < g < 2'``, ``'>= 0'``; ``''`` if unbounded."""
    return parameters.bound_text(v.name, _bound(v))


def bound_requirement(v: Variable) -> str:
    """The tail of :func:`check_parameter`'s message for ``v``: ``'must satisfy 0 < g < 2'``, ``'must be > 0'``
    (``''`` if unbounded)."""
    return parameters.requirement(v.name, _bound(v))


def declared_bounds(v: Variable) -> Tuple[Optional[Value], Optional[Value]]:
    """``(min, max)`` of ``v`` as a model description declares them (``None``: no bound on that side).

    FMI bounds are inclusive (FMI 2.0 section 2.2.7, FMI 3.0 section 2.4.7.4), so a strict bound is
    written as the nearest value that passes it: ``g < 2`` as ``max = 1.9999999999999998``,
    ``Jn > 0`` as ``min = 5e-324``; a parameter of :data:`.parameters.SMALLEST` declares that value.
    Then the declared interval is exactly the set the checks accept (:func:`check_parameter`, and
    for ``coulomb_velocity`` the plant's overflow guard).

    >>> declared_bounds(variable("HPDOb2", "g_p"))
    (5e-324, 1.9999999999999998)
    >>> declared_bounds(variable("ServoPlant", "n_substeps"))
    (1, 10000)
    """
    def inclusive(bound: Optional[float], is_open: bool, inward: float) -> Optional[Value]:
        if bound is None:
            return None
        if v.type == "Integer":
            return int(bound) + (int(inward) if is_open else 0)
        return math.nextafter(float(bound), inward * math.inf) if is_open else float(bound)

    low = inclusive(v.low, v.low_open, 1.0)
    smallest = parameters.SMALLEST.get(v.name)
    return (low if smallest is None else max(low, smallest)), inclusive(v.high, v.high_open, -1.0)


def _bound(v: Variable) -> parameters.Bound:
    return parameters.Bound(v.low, v.high, v.low_open, v.high_open)


def _number(x: Value) -> str:
    return format_number(x)


def check_parameter(v: Variable, value: Value) -> Value:
    """Return ``value`` if it is valid for parameter ``v``, else raise :class:`~.errors.ParameterError`.

    Real values must be finite, Integers integral, Booleans bool; then the declared bounds apply.
    The check and its message are the core validators' (:func:`.parameters.check`).
    """
    return parameters.check(v.name, value, _bound(v), v.type)


def markdown_table(fmu: str) -> str:
    """The variables of ``fmu`` as a Markdown table (for docs/fmus.md; tests check it against this)."""
    rows = ["| variable | causality | type | start | unit | bounds | declared min, max | description |",
            "|---|---|---|---|---|---|---|---|"]
    for v in FMUS[fmu].variables:
        start = "" if v.causality == "output" else _number(v.start) if not isinstance(v.start, bool) \
            else str(v.start).lower()
        description = v.description.replace("|", "\\|")
        low, high = declared_bounds(v)
        declared_text = ", ".join(f"{attribute} {_number(bound) if v.type != 'Real' else repr(float(bound))}"
                                  for attribute, bound in (("min", low), ("max", high)) if bound is not None)
        rows.append(f"| `{v.name}` | {v.causality} | {v.type} | {start} | {v.unit} | {bound_text(v)} "
                    f"| {declared_text} | {description} |")
    return "\n".join(rows)


def markdown_tables() -> str:
    """One ``### <FMU>`` section with its table per FMU, in :data:`FMU_NAMES` order."""
    return "\n\n".join(f"### {name}\n\n{FMUS[name].description}.\n\n{markdown_table(name)}" for name in FMU_NAMES)


if __name__ == "__main__":  # python -m hpdob_fmu.core.fmu_variables: the tables of docs/fmus.md
    print(markdown_tables())
