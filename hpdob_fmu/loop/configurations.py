"""The paper's closed-loop configurations (section IV), declared once.

``models/*.ssd`` are written from these declarations by :func:`~.ssd_writer.write_models`
(``python build_scripts/write_models.py``), and a test checks that the committed files are what
the declarations give.  The scenario values (disturbances, reference, nominal-vs-real inertia)
are the project's choice, documented in docs/paper.md: the paper gives only ``J``, ``b``, ``Ts``,
``Kp``, ``Kd`` and the observer gains.

Every configuration has three components at most: ``plant`` (``ServoPlant``), ``controller``
(``PDController``) and ``observer`` (``ConventionalDOb``, ``HPDOb1`` or ``HPDOb2``), wired as in
docs/design.md section 4.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Mapping, Optional, Tuple, Union

from ..core.fmu_records import parameter_values, params_from_values
from ..core.fmu_variables import OBSERVER_ORDERS
from ..core.observers import gain_names
from ..core.parameters import DEFAULTS
from .monolithic import LoopConfig

Value = Union[float, int, bool]

TS = DEFAULTS["Ts"]
J, B = DEFAULTS["J"], DEFAULTS["b"]
INERTIA_RATIO = 4.5
"""Nominal over real inertia, ``Jn / J``, of every configuration.

Chosen from the closed-loop analysis (:mod:`hpdob_fmu.paper.scenario` states the margins): above
``Jn/J ~ 4`` the DOb at ``g = 0.35`` has a worse-damped fast observer mode than at ``g = 0.15``;
below 5.0 the HPDOb2 at 0.15 is still stable.  4.5 sits between the two."""
STOP_TIME = 8.0

PLANT: Dict[str, Value] = {
    "J": J, "b": B,
    "coulomb": 0.5, "coulomb_velocity": 0.01,
    "gravity": 1.0,
    "periodic_amplitude": 0.3, "periodic_frequency": 2.0,
    "step_load": 0.5, "step_time": 1.0,
}
REFERENCE: Dict[str, Value] = {"q_set": 0.0, "t_track": 2.0, "track_amplitude": 0.5, "track_frequency": 0.5,
                               "blend_time": 1.0}
NOMINAL: Dict[str, Value] = {"Jn": INERTIA_RATIO * J, "bn": B, "Ts": TS}

OBSERVER_FMUS = {order: name for name, order in OBSERVER_ORDERS.items()}


@dataclass(frozen=True)
class Configuration:
    """One closed loop: controller gains and the observer (``None`` for PD only)."""

    key: str
    description: str
    Kp: float = DEFAULTS["Kp"]
    Kd: float = DEFAULTS["Kd"]
    observer_order: Optional[int] = None
    gains: Dict[str, float] = field(default_factory=dict)

    @property
    def observer_fmu(self) -> Optional[str]:
        """Name of the observer FMU, or None."""
        return None if self.observer_order is None else OBSERVER_FMUS[self.observer_order]

    @property
    def observer_gain(self) -> Optional[float]:
        """``g`` of the DOb or ``g_o`` of the HPDOb (``g_p = g_o`` here); None for PD only."""
        if self.observer_order is None:
            return None
        return float(self.gains[gain_names(self.observer_order)[0]])

    @property
    def label(self) -> str:
        """Short name in tables: ``"PD"``, ``"PD x10"``, ``"DOb g=0.15"``, ``"HPDOb2 g=0.15"``."""
        if self.observer_order is None:
            scale = self.Kp / DEFAULTS["Kp"]
            return "PD" if scale == 1.0 else f"PD x{scale:g}"
        kind = "DOb" if self.observer_order == 0 else self.observer_fmu
        return f"{kind} g={self.observer_gain:g}"

    def parameters(self) -> Dict[str, Dict[str, Value]]:
        """Parameter values of each component (inputs left unconnected get theirs here too)."""
        controller = dict(NOMINAL, Kp=self.Kp, Kd=self.Kd, use_dob=self.observer_order is not None, **REFERENCE)
        values = {"plant": dict(PLANT, tau_in=0.0), "controller": controller}
        if self.observer_order is None:
            controller["tau_hat"] = 0.0
        else:
            values["observer"] = dict(NOMINAL, **self.gains)
        return values

    def components(self) -> Tuple[Tuple[str, str], ...]:
        """``(component name, FMU name)`` pairs."""
        pairs = [("plant", "ServoPlant"), ("controller", "PDController")]
        if self.observer_fmu:
            pairs.insert(0, ("observer", self.observer_fmu))
        return tuple(pairs)

    def connections(self) -> Tuple[Tuple[str, str, str, str], ...]:
        """``(source component, output, target component, input)`` of docs/design.md section 4."""
        wires = [("plant", "q", "controller", "q"), ("plant", "qd", "controller", "qd"),
                 ("controller", "u", "plant", "u")]
        if self.observer_fmu:
            wires += [("plant", "q", "observer", "q"), ("plant", "qd", "observer", "qd"),
                      ("plant", "u_applied", "observer", "u"), ("observer", "tau_hat", "controller", "tau_hat")]
        return tuple(wires)


CONFIGURATIONS: Tuple[Configuration, ...] = (
    Configuration("pd", "PD control only (paper Fig. 1)"),
    Configuration("pd_x10", "PD control with 10x gains (paper Fig. 1)", Kp=10 * DEFAULTS["Kp"],
                  Kd=10 * DEFAULTS["Kd"]),
    Configuration("dob_g0.15", "PD + conventional DOb, g = 0.15 (paper Fig. 2)", observer_order=0, gains={"g": 0.15}),
    Configuration("dob_g0.25", "PD + conventional DOb, g = 0.25 (paper Fig. 2)", observer_order=0, gains={"g": 0.25}),
    Configuration("dob_g0.35", "PD + conventional DOb, g = 0.35 (paper Fig. 2)", observer_order=0, gains={"g": 0.35}),
    Configuration("hpdob1_g0.15", "PD + first-order HPDOb, g_p = g_o = 0.15 (paper Fig. 3)", observer_order=1,
                  gains={"g_p": 0.15, "g_o": 0.15}),
    Configuration("hpdob2_g0.15", "PD + second-order HPDOb, g_p = g_o = 0.15 (paper Fig. 4)", observer_order=2,
                  gains={"g_p": 0.15, "g_o": 0.15}),
)
BY_KEY = {c.key: c for c in CONFIGURATIONS}


def loop_config(configuration: Configuration, Jn: Optional[float] = None,
                sensor: Optional[Mapping[str, Value]] = None) -> LoopConfig:
    """The monolithic-reference loop (:mod:`hpdob_fmu.loop.monolithic`) of ``configuration``.

    Built from the parameter values the ``.ssd`` file gives the FMUs
    (:meth:`Configuration.parameters`, through the FMUs' own adapter
    :func:`~hpdob_fmu.core.fmu_records.params_from_values`), so both compute the same samples.
    ``Jn`` replaces the nominal inertia of the controller and the observer; ``sensor`` holds
    ServoPlant sensor parameters (``encoder_counts``, ``velocity_noise``, ``seed``).
    """
    values = configuration.parameters()
    if Jn is not None:
        for component in ("controller", "observer"):
            if component in values:
                values[component]["Jn"] = Jn
    values["plant"] = dict(values["plant"], **(sensor or {}))
    return loop_config_from_values(values, configuration.observer_fmu)


def loop_config_from_values(values: Mapping[str, Mapping[str, Value]], observer_fmu: Optional[str]) -> LoopConfig:
    """The monolithic-reference loop of the parameter values ``{"plant": ..., "controller": ...,
    "observer": ...}`` (FMU variable names; missing ones take their start values), with the
    observer FMU ``observer_fmu`` (None: PD only)."""
    plant_values = parameter_values("ServoPlant", values["plant"])
    plant, sensor_params = params_from_values("ServoPlant", plant_values)
    controller = params_from_values("PDController", values["controller"])
    observer, tau_hat_start = None, 0.0
    if observer_fmu is not None:
        observer_values = parameter_values(observer_fmu, values.get("observer", {}))
        observer = params_from_values(observer_fmu, observer_values)
        tau_hat_start = float(observer_values["tau_hat_start"])
    return LoopConfig(plant, controller, observer, sensor_params, q0=float(plant_values["q0"]),
                      qd0=float(plant_values["qd0"]), tau_in=float(values["plant"].get("tau_in", 0.0)),
                      tau_hat_start=tau_hat_start)
