"""Fixtures of the FMU tests: the five FMUs built once per session, extracted once, and a factory
of driven instances (see fmu_helpers.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Tuple

import pytest
from fmpy import extract, read_model_description

from fmu_helpers import Instance
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES, build_all


@pytest.fixture(scope="session")
def fmu_paths(tmp_path_factory) -> Dict[str, Path]:
    """Every FMU, built once per session into a temporary folder."""
    paths = build_all(tmp_path_factory.mktemp("fmus"))
    return dict(zip(FMU_NAMES, paths))


@pytest.fixture(scope="session")
def unpacked(fmu_paths, tmp_path_factory) -> Dict[str, Tuple[object, str]]:
    """``name -> (model description, extracted folder)``, one extraction per FMU and session."""
    root = tmp_path_factory.mktemp("unpacked")
    return {
        name: (read_model_description(str(path)), extract(str(path), unzipdir=str(root / name)))
        for name, path in fmu_paths.items()
    }


@pytest.fixture
def open_fmu(unpacked):
    """Factory ``open_fmu(name, instance_name=None) -> Instance``; every instance is freed afterwards."""
    instances: List[Instance] = []

    def factory(name: str, instance_name: Optional[str] = None) -> Instance:
        instance = Instance(name, unpacked, instance_name)
        instances.append(instance)
        return instance

    yield factory
    for instance in instances:
        instance.free()


