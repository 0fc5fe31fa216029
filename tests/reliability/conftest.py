"""Fixtures of the reliability tests: the FMU fixtures of ``tests/fmu`` (the five FMUs built once per
session, extracted once, and the ``open_fmu`` factory of fmpy-driven instances) and the paper's
systems read with those FMUs."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(TESTS / "fmu"))  # fmu_helpers (the fmpy Instance driver), for the FMU fixtures

from .reliability_helpers import MODELS, load_module  # noqa: E402

_fmu_fixtures = load_module("fmu_conftest", TESTS / "fmu" / "conftest.py")
fmu_paths = _fmu_fixtures.fmu_paths
unpacked = _fmu_fixtures.unpacked
open_fmu = _fmu_fixtures.open_fmu


@pytest.fixture(scope="session")
def fmu_dir(fmu_paths) -> Path:
    """The folder of the session's five FMUs."""
    return next(iter(fmu_paths.values())).parent


@pytest.fixture
def system(fmu_dir):
    """``system(key)``: the paper's configuration ``key`` read from models/ with the session's FMUs."""
    from hpdob_fmu.cosim.system import read_ssd

    return lambda key: read_ssd(MODELS / f"{key}.ssd", fmu_dir=fmu_dir)



@pytest.fixture(scope="session")
def native_flavour_dir(tmp_path_factory):
    """``native_flavour_dir(version) -> folder``: the five native FMUs of FMI ``version`` (both
    interfaces), built once per session for the fuzzing tests (``hpdob-fmu build``)."""
    from hpdob_fmu.fmus import flavours

    built = {}

    def get(version: int) -> Path:
        if version not in built:
            built[version] = flavours.build(f"native{version}", tmp_path_factory.mktemp(f"native{version}_fuzz"))
        return built[version]

    return get
