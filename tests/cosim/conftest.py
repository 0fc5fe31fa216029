"""Fixtures of the co-simulation tests: the FMUs built once per session, and the paper's systems
read with those FMUs; plus the matching monolithic-reference configuration."""

from __future__ import annotations

from pathlib import Path

import pytest

from hpdob_fmu.build import build_all
from hpdob_fmu.core.controller import ReferenceParams, make_controller_params
from hpdob_fmu.core.observers import make_observer_params
from hpdob_fmu.core.plant import DisturbanceParams, make_plant_params
from hpdob_fmu.cosim.configurations import BY_KEY, NOMINAL, PLANT, REFERENCE
from hpdob_fmu.cosim.system import read_ssd
from hpdob_fmu.reference import LoopConfig

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """All five FMUs, built once per session."""
    dest = tmp_path_factory.mktemp("cosim_fmus")
    build_all(dest)
    return dest


@pytest.fixture
def system(fmu_dir):
    """``system(key)``: the paper's configuration ``key`` read from models/ with the session's FMUs."""
    return lambda key: read_ssd(MODELS / f"{key}.ssd", fmu_dir=fmu_dir)


def reference_config(key: str, Jn: float = None) -> LoopConfig:
    """The monolithic-reference loop of configuration ``key`` (optionally another nominal inertia)."""
    cfg = BY_KEY[key]
    Jn = NOMINAL["Jn"] if Jn is None else Jn
    disturbance = DisturbanceParams(**{k: v for k, v in PLANT.items() if k not in ("J", "b")})
    plant = make_plant_params(PLANT["J"], PLANT["b"], disturbance)
    controller = make_controller_params(cfg.Kp, cfg.Kd, Jn, NOMINAL["bn"], NOMINAL["Ts"],
                                        cfg.observer_order is not None, ReferenceParams(**REFERENCE))
    observer = None
    if cfg.observer_order is not None:
        g_o = cfg.gains.get("g", cfg.gains.get("g_o"))
        observer = make_observer_params(Jn, NOMINAL["bn"], NOMINAL["Ts"], g_o, cfg.gains.get("g_p"), cfg.observer_order)
    return LoopConfig(plant, controller, observer)
