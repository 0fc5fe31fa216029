"""Fixtures of the C-host tests: the host compiled once, the native FMUs built and unpacked once per
FMI version and session."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Dict

import pytest

from host_helpers import compile_host, compiler, unpack
from hpdob_fmu.core.fmu_variables import FMU_NAMES


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    """``fmi_host`` compiled with the system ``cc`` (-O2, warning-free)."""
    if compiler() is None:
        pytest.skip("no system C compiler 'cc' on PATH: the C host tests need one (apt-get install gcc)")
    return compile_host(tmp_path_factory.mktemp("host") / "fmi_host")


def zig_available() -> bool:
    from hpdob_fmu.toolchain import zig_cc

    return zig_cc() is not None


@pytest.fixture(scope="session")
def native_fmus(tmp_path_factory) -> Callable[[int], Dict[str, Path]]:
    """``native_fmus(fmi_version) -> {name: .fmu}``: the five native FMUs, built once per version,
    with the binaries of every platform when zig is installed (else this machine's only)."""
    from hpdob_fmu.fmus.native.fmu import build_native
    from hpdob_fmu.fmus.native.platforms import parse_platforms

    built: Dict[int, Dict[str, Path]] = {}

    def get(fmi_version: int) -> Dict[str, Path]:
        if fmi_version not in built:
            dest = tmp_path_factory.mktemp(f"native{fmi_version}")
            targets = parse_platforms(None, all_platforms=zig_available(), fmi_version=fmi_version)
            built[fmi_version] = dict(zip(FMU_NAMES, build_native(dest, fmi_version=fmi_version, targets=targets)))
        return built[fmi_version]

    return get


@pytest.fixture(scope="session")
def unpacked_native(native_fmus, tmp_path_factory) -> Callable[[str, int], Path]:
    """``unpacked_native(name, fmi_version) -> folder``: each native FMU extracted once."""
    folders: Dict[tuple, Path] = {}

    def get(name: str, fmi_version: int) -> Path:
        key = (name, fmi_version)
        if key not in folders:
            folders[key] = unpack(native_fmus(fmi_version)[name],
                                  tmp_path_factory.mktemp(f"unpacked{fmi_version}") / name)
        return folders[key]

    return get
