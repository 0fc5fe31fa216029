"""Fixtures of the native-flavour tests: the five native FMUs of each FMI version, the clocked FMI 3.0
set and the PythonFMU flavour's FMUs, built once per session; extractions; a factory of driven instances."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Dict, List, Optional

import pytest
from fmpy import extract, read_model_description

sys.path.insert(0, str(Path(__file__).resolve().parent))
from native_helpers import DRIVERS, VERSIONS  # noqa: E402

from hpdob_fmu.fmus.pythonfmu import build_all  # noqa: E402
from hpdob_fmu.core.fmu_variables import FMU_NAMES  # noqa: E402
from hpdob_fmu.fmus.native.fmu import build_native  # noqa: E402


@pytest.fixture(scope="session")
def native_dirs(tmp_path_factory) -> Dict[int, Path]:
    """``fmi_version -> folder`` with the five native FMUs of that version."""
    dirs = {}
    for version in VERSIONS:
        dirs[version] = tmp_path_factory.mktemp(f"native_fmi{version}")
        build_native(dirs[version], fmi_version=version)
    return dirs


@pytest.fixture(scope="session")
def clocked_dir(tmp_path_factory) -> Path:
    """The clocked FMI 3.0 set (``build --native --fmi-version 3 --clocked``): the four clocked FMUs and
    the unclocked ServoPlant."""
    dest = tmp_path_factory.mktemp("native3_clocked")
    build_native(dest, fmi_version=3, clocked=True)
    return dest


@pytest.fixture(scope="session")
def native_paths(native_dirs) -> Dict[int, Dict[str, Path]]:
    return {v: {name: d / f"{name}.fmu" for name in FMU_NAMES} for v, d in native_dirs.items()}


@pytest.fixture(scope="session")
def python_fmu_dir(tmp_path_factory) -> Path:
    """The PythonFMU flavour's five FMUs, for comparisons."""
    dest = tmp_path_factory.mktemp("pythonfmu_flavour")
    build_all(dest)
    return dest


@pytest.fixture(scope="session")
def native_unpacked(native_paths, tmp_path_factory):
    """``fmi_version -> name -> (model description, extracted folder)``."""
    root = tmp_path_factory.mktemp("native_unpacked")
    return {v: {name: (read_model_description(str(p)), extract(str(p), unzipdir=str(root / f"{v}" / name)))
                for name, p in paths.items()} for v, paths in native_paths.items()}


@pytest.fixture
def open_native(native_unpacked):
    """``open_native(version, name, instance_name=None)``: a driven instance, freed afterwards."""
    instances: List = []

    def factory(version: int, name: str, instance_name: Optional[str] = None):
        instance = DRIVERS[version](name, native_unpacked[version], instance_name)
        instances.append(instance)
        return instance

    yield factory
    for instance in instances:
        instance.free()
