"""Every FMU parameter's default and bound, as two tables, and the one check that reads them.

:data:`DEFAULTS` holds the start value of every parameter of the five FMUs (the paper's section IV
for ``J``, ``b``, ``Jn``, ``bn``, ``Ts``, ``Kp``, ``Kd`` and the gains; the project's choice for the
rest); :data:`BOUNDS` the bound of every bounded one.  The core's validators
(``make_observer_params``, ``make_plant_params``, ``make_sensor_params``, ``make_controller_params``
and the disturbance and reference checks) call :func:`check`, the interface declaration
(:mod:`.fmu_variables`) copies both tables into its variables (``start``, ``min``/``max`` of the
model descriptions, the generated documentation), and the command-line defaults read
:data:`DEFAULTS`.  So a value is refused by the FMU and by the core with the same message, which
names the parameter, its value and the bound (:func:`violation`).

Standard library only (bundled into the FMUs with the rest of the core).

Examples
--------
>>> DEFAULTS["Jn"], bound_text("g_o")
(0.125, '0 < g_o < 2')
>>> check("n_substeps", 0)
Traceback (most recent call last):
...
hpdob_fmu.core.errors.ParameterError: n_substeps = 0 must satisfy 1 <= n_substeps <= 10000
"""

from __future__ import annotations

import math
import operator
import sys
from typing import Dict, NamedTuple, Optional, Union

from .errors import ParameterError, format_number

Value = Union[float, int, bool]

N_SUBSTEPS_MAX = 10_000
"""Upper bound of the plant's ``n_substeps``: one communication step then takes at most ~15 ms.

Measured (``plant.advance`` of one 1e-4 s step with every disturbance term on, CPython 3, the
project's 2-core build machine under load): 0.005 ms at the default 2 sub-steps, 1.3 ms at 1000,
13 ms at 10 000, i.e. ~1.3 us per sub-step.  10 000 sub-steps already resolve a Coulomb zero
crossing a thousand times sharper than the default's (``plant`` module docstring); without a bound,
a value like 10^12 made a single doStep run for weeks."""


class Bound(NamedTuple):
    """``low <(=) value <(=) high``; ``None`` = no bound on that side, ``*_open`` = strict."""

    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    high_open: bool = False


POSITIVE = Bound(0.0, low_open=True)
NONNEGATIVE = Bound(0.0)
GAIN = Bound(0.0, 2.0, low_open=True, high_open=True)
"""Observer and predictor gains of eq. (21): the error pole ``1 - g`` inside the unit circle."""

DEFAULTS: Dict[str, Value] = {
    # the paper's section IV
    "J": 0.125, "b": 0.045, "Jn": 0.125, "bn": 0.045, "Ts": 1e-4, "Kp": 100.0, "Kd": 10.0,
    "g": 0.15, "g_p": 0.15, "g_o": 0.15,
    # observers
    "tau_hat_start": 0.0,
    # ServoPlant: initial state, integration, disturbance (every term off), sensor (exact)
    "q0": 0.0, "qd0": 0.0, "n_substeps": 2,
    "coulomb": 0.0, "coulomb_velocity": 0.01, "gravity": 0.0,
    "periodic_amplitude": 0.0, "periodic_frequency": 1.0, "periodic_phase": 0.0,
    "step_load": 0.0, "step_time": 0.0,
    "encoder_counts": 0, "velocity_noise": 0.0, "seed": 0,
    # ServoPlant under Model Exchange: the period of the sensor's time events
    "sensor_period": 1e-4,
    # PDController: disturbance feedback and reference trajectory
    "use_dob": True,
    "q_set": 1.0, "t_track": 2.0, "track_amplitude": 0.5, "track_frequency": 0.5, "blend_time": 1.0,
}
"""Start value of every FMU parameter, by FMU parameter name (the DOb's gain is ``g``)."""

BOUNDS: Dict[str, Bound] = {
    "J": POSITIVE, "b": NONNEGATIVE, "Jn": POSITIVE, "bn": NONNEGATIVE, "Ts": POSITIVE,
    "Kp": NONNEGATIVE, "Kd": NONNEGATIVE,
    "g": GAIN, "g_p": GAIN, "g_o": GAIN,
    "n_substeps": Bound(1, N_SUBSTEPS_MAX),
    "coulomb": NONNEGATIVE, "coulomb_velocity": POSITIVE, "periodic_frequency": NONNEGATIVE,
    "encoder_counts": Bound(0), "velocity_noise": NONNEGATIVE, "seed": Bound(0),
    "sensor_period": POSITIVE,
    "t_track": NONNEGATIVE, "track_frequency": NONNEGATIVE, "blend_time": POSITIVE,
}
"""Bound of every bounded FMU parameter; the others need only be finite (Real) or integral."""


def fmi_type(value: Value) -> str:
    """The FMI type a start value declares: ``bool`` -> ``"Boolean"``, ``int`` -> ``"Integer"``, else ``"Real"``."""
    return "Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int) else "Real"


SMALLEST: Dict[str, float] = {"coulomb_velocity": math.nextafter(1.0 / sys.float_info.max, math.inf)}
"""Parameters whose check refuses more than their bound: the smallest value accepted.  The inverse
of ``coulomb_velocity`` overflows up to ``1 / DBL_MAX`` (5.562684646268003e-309) included, so the plant
refuses those values although they are ``> 0`` (:func:`hpdob_fmu.core.plant.check_disturbance_params`);
5.56268464626801e-309, the next double, is the smallest it accepts, and the model descriptions
declare it as the ``min``."""


def kind(name: str) -> str:
    """FMI type of parameter ``name``, from its default (:func:`fmi_type`)."""
    return fmi_type(DEFAULTS[name])


def bound_text(name: str, bound: Optional[Bound] = None) -> str:
    """``'0 < g < 2'``, ``'> 0'``, ``'>= 1'``...; ``''`` if unbounded (default: :data:`BOUNDS`)."""
    b = BOUNDS.get(name, Bound()) if bound is None else bound
    low = "" if b.low is None else f"{format_number(b.low)} {'<' if b.low_open else '<='} "
    high = "" if b.high is None else f" {'<' if b.high_open else '<='} {format_number(b.high)}"
    if b.low is not None and b.high is not None:
        return f"{low}{name}{high}"
    if b.low is not None:
        return f"{'>' if b.low_open else '>='} {format_number(b.low)}"
    if b.high is not None:
        return f"{'<' if b.high_open else '<='} {format_number(b.high)}"
    return ""


def requirement(name: str, bound: Bound) -> str:
    """What ``bound`` asks of ``name``: ``'must satisfy 0 < g < 2'``, ``'must be > 0'``; ``''`` if unbounded."""
    text = bound_text(name, bound)
    if not text:
        return ""
    return f"must {'satisfy' if bound.low is not None and bound.high is not None else 'be'} {text}"


def violation(name: str, value: Value, bound: Bound) -> str:
    """The one message of a bound violation: ``'g = 2.5 must satisfy 0 < g < 2'``, ``'Jn = 0.0 must be > 0'``."""
    return f"{name} = {value!r} {requirement(name, bound)}"


def check(name: str, value: object, bound: Optional[Bound] = None, type_: Optional[str] = None) -> Value:
    """Return ``value`` checked and converted for parameter ``name``, else raise :class:`ParameterError`.

    Booleans must be ``True``/``False`` (or 0/1); Integers integral (an integral float is converted,
    a bool refused); Reals finite numbers (returned as ``float``); then ``bound`` applies (default:
    :data:`BOUNDS` ``[name]``).  ``type_`` defaults to :func:`kind` of ``name``.
    """
    type_ = kind(name) if type_ is None else type_
    if type_ == "Boolean":
        if value not in (True, False):
            raise ParameterError(f"{name} = {value!r} must be a Boolean")
        return bool(value)
    if type_ == "Integer":
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        try:
            if isinstance(value, bool):
                raise TypeError
            number: Value = operator.index(value)
        except TypeError:
            raise ParameterError(f"{name} = {value!r} must be an integer") from None
    else:
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise ParameterError(f"{name} = {value!r} is not a number") from None
        if not math.isfinite(number):
            raise ParameterError(f"{name} = {number!r} must be finite")
    b = BOUNDS.get(name, Bound()) if bound is None else bound
    too_low = b.low is not None and (number <= b.low if b.low_open else number < b.low)
    too_high = b.high is not None and (number >= b.high if b.high_open else number > b.high)
    if too_low or too_high:
        raise ParameterError(violation(name, number, b))
    return number


BOOLEAN_TEXTS: Dict[str, bool] = {"true": True, "false": False, "1": True, "0": False}
"""The one spelling of a Boolean as text (xs:boolean, which SSP files use): on the command line, in
SSP files, everywhere a Boolean is read from text.  ``yes``, ``no``, ``on``, ``off``, ``2`` are refused."""


def parse_text(name: str, text: str, type_: str) -> Value:
    """The value of ``text`` for a parameter ``name`` of FMI type ``type_`` (``Real``, ``Integer``,
    ``Boolean``), else :class:`ParameterError` naming ``name``, the text and what was expected.

    >>> parse_text("use_dob", "0", "Boolean"), parse_text("seed", "7", "Integer")
    (False, 7)
    """
    stripped = text.strip()
    if type_ == "Boolean":
        if stripped.lower() not in BOOLEAN_TEXTS:
            raise ParameterError(f"{name} = {text!r} is not a Boolean: write one of {', '.join(BOOLEAN_TEXTS)}")
        return BOOLEAN_TEXTS[stripped.lower()]
    if type_ == "Integer":
        try:
            return int(stripped)
        except ValueError:
            raise ParameterError(f"{name} = {text!r} is not an integer") from None
    try:
        number = float(stripped)
    except ValueError:
        raise ParameterError(f"{name} = {text!r} is not a number") from None
    if not math.isfinite(number):
        raise ParameterError(f"{name} = {text!r} must be a finite number")
    return number
