"""Fixtures of the co-simulation tests: the FMUs built once per session, and the paper's systems
read with those FMUs (their monolithic reference: :func:`hpdob_fmu.loop.configurations.loop_config`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hpdob_fmu.fmus.pythonfmu import build_all
from hpdob_fmu.cosim.system import read_ssd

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
