"""fmpy's own source compilation (``fmpy compile``: fmpy.build.build_platform_binary, CMake) builds
a binary from the sources an FMU carries, FMI 2.0 (``<SourceFiles>``) and FMI 3.0
(``sources/buildDescription.xml``), that gives the same bits as the binary of the build."""

import shutil
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.build import build_platform_binary

from native_helpers import VERSIONS

CASES = [(v, n) for v in VERSIONS for n in ("HPDOb2", "ServoPlant")]
START = {"HPDOb2": {"u": 0.5, "q": 0.1, "qd": -0.3},
         "ServoPlant": {"u": 0.5, "velocity_noise": 0.02, "seed": 5, "coulomb": 0.1, "gravity": 0.2}}


@pytest.mark.parametrize("version,name", CASES, ids=[f"fmi{v}-{n}" for v, n in CASES])
def test_fmpy_compile_of_the_sources_gives_the_same_bits(native_paths, tmp_path, version, name):
    if shutil.which("cmake") is None:
        pytest.skip("cmake not on PATH")
    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(native_paths[version][name]) as fmu:
        fmu.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, build_dir=tmp_path / "build")
    assert list((unzipped / "binaries").rglob(f"{name}.so"))
    h = 1e-4 if name != "ServoPlant" else 1e-3
    kwargs = dict(stop_time=200 * h, output_interval=h, start_values=START[name])
    compiled = simulate_fmu(str(unzipped), **kwargs)
    built = simulate_fmu(str(native_paths[version][name]), **kwargs)
    assert compiled.tobytes() == built.tobytes()
    assert np.ptp(built[built.dtype.names[1]]) > 0
