"""From an FMU's parameter values to the core's records, and the core run of one FMU over inputs.

:func:`params_from_values` is the one adapter between the interface declaration
(:mod:`.fmu_variables`, FMU variable names) and the core's validated records (``make_*``): the
slaves in ``fmu_src/`` build their parameters with it, and so do the monolithic reference
(:func:`hpdob_fmu.loop.configurations.loop_config`), ``hpdob-fmu verify`` and the tests.
:func:`run_core` runs the core for one FMU over a sequence of inputs, with the FMU's timing
(docs/design.md section 2), which the verification and the FMU tests use to drive the core beside an FMU.

Standard library only (bundled into the FMUs with the rest of the core).

Examples
--------
>>> params_from_values("HPDOb1", {"g_p": 0.4, "g_o": 0.2}).g_p
0.4
>>> run = run_core("ConventionalDOb", {"tau_hat_start": 0.5}, {"q": [0.0, 0.0], "qd": [0.0, 0.0], "u": [0.0, 0.0]})
>>> run.outputs["tau_hat"][:2], run.state.k
([0.5, 0.5], 1)
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence

from . import controller

from . import observers

from . import plant

from . import sampled_plant
from .errors import ParameterError
from .fmu_variables import FMUS, OBSERVER_ORDERS


def parameter_values(fmu: str, given: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """Every parameter of FMU ``fmu``: its start value, or the one in ``given``.

    ``given`` may also hold values of the FMU's inputs (ignored here, as in a system's parameter
    set); any other name is refused with a :class:`~.errors.ParameterError`.
    """
    declaration = FMUS[fmu]
    values = {v.name: v.start for v in declaration.variables if v.causality == "parameter"}
    inputs = {v.name for v in declaration.variables if v.causality == "input"}
    for name, value in (given or {}).items():
        if name in values:
            values[name] = value
        elif name not in inputs:
            raise ParameterError(f"{fmu} has no parameter {name!r} (it has {', '.join(values)})")
    return values


def params_from_values(fmu: str, values: Mapping[str, Any]) -> Any:
    """The core's validated parameters of FMU ``fmu`` from its parameter values (by FMU name).

    Missing parameters take their start values (:func:`parameter_values`).  Returns an
    :class:`~.observers.ObserverParams` for the observers, ``(PlantParams, SensorParams)`` for the
    ``ServoPlant`` and a :class:`~.controller.ControllerParams` for the ``PDController``.  The start
    values of the state (``q0``, ``qd0``, ``tau_hat_start``) are not part of these records.

    Raises
    ------
    ParameterError
        From the core's validators, naming the parameter, its value and the bound; or if values
        within their bounds give non-finite coefficients (e.g. ``Ts = 1e300``, ``Jn = 5e-324``).
    """
    v = parameter_values(fmu, values)
    record = _record(fmu, v)
    overflowed = non_finite_fields(record)
    if overflowed:  # each value within its bounds, but e.g. Ts = 1e300 overflows the discretisation
        reals = {x.name for x in FMUS[fmu].variables if x.causality == "parameter" and x.type == "Real"}
        given = ", ".join(f"{name} = {float(value)!r}" for name, value in v.items() if name in reals)
        raise ParameterError(f"the parameters ({given}) give non-finite coefficients "
                             f"({', '.join(overflowed[:4])}): their magnitudes overflow")
    return record


def _record(fmu: str, v: Mapping[str, Any]) -> Any:
    if fmu in OBSERVER_ORDERS:
        order = OBSERVER_ORDERS[fmu]
        observer_gain, predictor_gain = observers.gain_names(order)
        return observers.make_observer_params(v["Jn"], v["bn"], v["Ts"], g_o=v[observer_gain],
                                              g_p=None if predictor_gain is None else v[predictor_gain], order=order)
    if fmu == "ServoPlant":
        disturbance = plant.DisturbanceParams(**{name: v[name] for name in plant.DisturbanceParams._fields})
        return (plant.make_plant_params(v["J"], v["b"], disturbance, v["n_substeps"]),
                plant.make_sensor_params(v["encoder_counts"], v["velocity_noise"], v["seed"]))
    if fmu == "PDController":
        reference = controller.ReferenceParams(**{name: v[name] for name in controller.ReferenceParams._fields})
        return controller.make_controller_params(v["Kp"], v["Kd"], v["Jn"], v["bn"], v["Ts"], v["use_dob"], reference)
    raise KeyError(f"no core record for FMU {fmu!r}")


def non_finite_fields(record: Any, path: str = "") -> List[str]:
    """Dotted names of the non-finite floats in a (nested) NamedTuple of core parameters."""
    fields = getattr(record, "_fields", None)
    items = zip(fields, record) if fields else enumerate(record) if isinstance(record, tuple) else ()
    found: List[str] = []
    for name, value in items:
        where = f"{path}.{name}" if path else str(name)
        if isinstance(value, float) and not math.isfinite(value):
            found.append(where)
        elif isinstance(value, tuple):
            found += non_finite_fields(value, where)
    return found


class CoreRun(NamedTuple):
    """The outputs of :func:`run_core`, per communication point, and the final internal state."""

    outputs: Dict[str, List[float]]
    """Output name -> values: index 0 after initialisation, index ``k + 1`` after the step from ``t_k``."""
    state: Any
    """The state after the last step: ``ObserverState``, ``PlantSample`` or ``None`` (controller)."""


def run_core(fmu: str, parameters: Optional[Mapping[str, Any]], inputs: Mapping[str, Sequence[float]],
             step_size: Optional[float] = None, start_time: float = 0.0, record: bool = True) -> CoreRun:
    """The core's outputs for FMU ``fmu`` driven as an FMI master drives the FMU.

    Row ``k`` of ``inputs`` (input name -> sequence; a missing input stays at its start value) is
    set before the ``doStep`` from ``t_k = start_time + k h``; row 0 also before initialisation.
    ``h`` is ``step_size``, which only the plant needs (a sampled FMU's step is its ``Ts``).  So an
    observer's output ``k + 1`` is its sample ``k`` (docs/design.md section 2), and its output 0 the
    preview of sample 0 that the FMU shows after initialisation.  ``record = False`` keeps only
    the final state (long runs).
    """
    values = parameter_values(fmu, parameters)
    params = params_from_values(fmu, values)
    names = [v.name for v in FMUS[fmu].variables if v.causality == "input"]
    n = max((len(inputs[name]) for name in names if name in inputs), default=0)
    columns = {name: [float(x) for x in inputs[name]] if name in inputs else [0.0] * n for name in names}
    rows = ({name: column[k] for name, column in columns.items()} for k in range(n))
    first = {name: column[0] if n else 0.0 for name, column in columns.items()}
    outputs: Dict[str, List[float]] = {v.name: [] for v in FMUS[fmu].variables if v.causality == "output"}

    def keep(result: Any) -> None:
        if record:
            for name, column in outputs.items():
                column.append(result[name] if isinstance(result, dict) else getattr(result, name))

    state: Any = None
    if fmu in OBSERVER_ORDERS:
        keep(observers.start(params, first["q"], first["qd"], values["tau_hat_start"]))  # the preview
        for k, x in enumerate(rows):
            state = (observers.start(params, x["q"], x["qd"], values["tau_hat_start"]) if k == 0
                     else observers.step(params, state, x["q"], x["qd"], x["u"]))
            keep(state)
    elif fmu == "ServoPlant":
        if step_size is None:
            raise ParameterError("step_size = None: the ServoPlant has no sampling period, give the step")
        p, sensor = params
        rng = plant.make_rng(sensor)
        state = sampled_plant.plant_start(p, sensor, rng, start_time, values["q0"], values["qd0"], first["tau_in"])
        keep(state)
        for k, x in enumerate(rows):
            state = sampled_plant.plant_step(p, sensor, rng, state, start_time + k * step_size, step_size, x["u"],
                                             x["tau_in"])
            keep(state)
    else:
        q_ref, qd_ref, _ = controller.reference(params.reference, 0.0)
        keep({"u": 0.0, "q_ref": q_ref, "qd_ref": qd_ref})
        for k, x in enumerate(rows):
            u, q_ref, qd_ref = controller.control(params, k, x["q"], x["qd"], x["tau_hat"])
            keep({"u": u, "q_ref": q_ref, "qd_ref": qd_ref})
    return CoreRun(outputs, state)
