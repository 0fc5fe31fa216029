"""The cross-compiled win64 binaries run: Debian's wine64 with fmpy's remoting
(``fmpy.util.add_remoting(fmu, 'linux64', 'win64')``, FMI 2.0) runs each FMU's Windows DLL from this
Linux (in a Python process per FMU).  Open-loop replays agree with the Linux binaries to 1e-12 relative;
whether they are also bit-identical (Windows' C runtime is not glibc) is printed (``-s``) and
recorded in the README.

Enable: ``apt-get install wine64``, once ``/usr/lib/wine/wine64 wineboot --init``, and
``HPDOB_WINE_TESTS=1``; the remoting client starts ``wine64`` from PATH, which these tests extend
with Debian's wine folder.  Opt-in, because fmpy's remoting client sometimes waits forever: when a
second server is started soon after the first one ended (the next FMU, or the next component of a
closed loop) and whenever ``simulate_fmu`` is given ``start_values``."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Dict

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.util import add_remoting

from conftest import zig_available
from host_helpers import (HOST_SOURCES, N_STEPS, STRICT, clean_env, fmi_headers, input_table, read_csv, run_host,
                          write_csv)
from hpdob_fmu.core.fmu_variables import FMU_NAMES

RTOL = 1e-12
DEBIAN_WINE = "/usr/lib/wine"  # Debian's wine64 package installs its loader here, off PATH


def _wine_skip_reason() -> str:
    if not zig_available():
        return "no win64 binaries without zig: pip install ziglang (part of the test extra)"
    if not shutil.which("wine64", path=os.pathsep.join([os.environ.get("PATH", ""), DEBIAN_WINE])):
        return "wine64 not found: apt-get install wine64, then once: /usr/lib/wine/wine64 wineboot --init"
    prefix = Path(os.environ.get("WINEPREFIX", Path.home() / ".wine"))
    if not (prefix / "system.reg").is_file():
        return f"no wine prefix in {prefix}: run once /usr/lib/wine/wine64 wineboot --init"
    return ""


pytestmark = pytest.mark.skipif(bool(_wine_skip_reason()), reason=_wine_skip_reason() or "wine ready")
remoting_opt_in = pytest.mark.skipif(
    os.environ.get("HPDOB_WINE_TESTS") != "1",
    reason="opt-in: set HPDOB_WINE_TESTS=1; off in CI because fmpy's remoting client can wait forever for a "
    "server that wine did not start (the C host under wine, below, covers the win64 binaries without it)")


@pytest.fixture(scope="module")
def wine_env():
    """PATH with Debian's wine folder (the remoting client runs ``wine64``), wine's debug output off."""
    saved = {k: os.environ.get(k) for k in ("PATH", "WINEDEBUG")}
    os.environ["PATH"] = os.pathsep.join([os.environ.get("PATH", ""), DEBIAN_WINE])
    os.environ["WINEDEBUG"] = "-all"
    yield
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


@pytest.fixture(scope="module")
def remoted(native_fmus, tmp_path_factory, wine_env) -> Dict[str, Path]:
    """The FMI 2.0 FMUs with their Linux binary replaced by fmpy's remoting client of the win64 DLL."""
    folder = tmp_path_factory.mktemp("remoted")
    out = {}
    for name, fmu in native_fmus(2).items():
        target = folder / fmu.name
        with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as copy:
            for item in source.infolist():
                if not item.filename.startswith("binaries/linux64/"):
                    copy.writestr(item, source.read(item))
        add_remoting(str(target), "linux64", "win64")
        out[name] = target
    return out


def _compare(what: str, windows: np.ndarray, linux: np.ndarray) -> None:
    """Equal within RTOL of each column's scale; prints whether the bits are equal too."""
    assert windows.dtype.names == linux.dtype.names and len(windows) == len(linux)
    differing = 0
    for column in linux.dtype.names:
        a, b = np.asarray(windows[column], dtype=float), np.asarray(linux[column], dtype=float)
        scale = max(float(np.max(np.abs(b))), np.finfo(float).tiny)
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * scale, err_msg=f"{what}: {column}")
        differing += int(np.count_nonzero(a.view(np.uint64) != b.view(np.uint64)))
    total = len(linux) * len(linux.dtype.names)
    print(f"{what}: win64 under wine vs linux64: {differing} of {total} values differ in their bits "
          f"({'bit-identical' if differing == 0 else 'within 1e-12 relative'})")


_REMOTE_RUN = """
import sys, numpy as np
from fmpy import simulate_fmu
fmu, inputs, out, stop, step = sys.argv[1], np.load(sys.argv[2]), sys.argv[3], float(sys.argv[4]), float(sys.argv[5])
np.save(out, simulate_fmu(fmu, input=inputs, stop_time=stop, output_interval=step))
"""


def _simulate_remoted(fmu: Path, inputs: np.ndarray, step: float, folder: Path) -> np.ndarray:
    """``simulate_fmu`` of a remoted FMU in a Python process of its own: fmpy's remoting client runs
    one remoted FMU per process (a second one waits forever for its server)."""
    np.save(folder / "inputs.npy", inputs)
    argv = [sys.executable, "-c", _REMOTE_RUN, str(fmu), str(folder / "inputs.npy"), str(folder / "out.npy"),
            repr(float(inputs["time"][-1])), repr(step)]
    try:
        result = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{fmu.name}: the remoted simulation did not end in 120 s (fmpy's remoting client waits "
                    "for a wine server that did not start)")
    assert result.returncode == 0, result.stderr[-3000:]
    return np.load(folder / "out.npy")


@remoting_opt_in
@pytest.mark.parametrize("name", FMU_NAMES)
def test_open_loop_replay_win64_equals_linux(name, remoted, native_fmus, tmp_path):
    md = read_model_description(str(native_fmus(2)[name]))
    step = float(md.defaultExperiment.stepSize)
    inputs = input_table(name, step)
    # default parameters: simulate_fmu(start_values=...) never returns on a remoted FMU (fmpy's
    # remoting client waits for a server that has exited; Reference-FMUs' Dahlquist does the same)
    windows = _simulate_remoted(remoted[name], inputs, step, tmp_path)
    linux = simulate_fmu(str(native_fmus(2)[name]), input=inputs, stop_time=inputs["time"][-1], output_interval=step)
    _compare(f"{name} open loop", windows, linux)


NONLINEAR = {
    # parameters that switch on the libm-heavy terms (tanh, sin, the Gaussian noise's log/sqrt/cos)
    "ServoPlant": ["coulomb=0.02", "gravity=0.5", "periodic_amplitude=0.1", "velocity_noise=0.01", "seed=7"],
    "PDController": ["t_track=0.05", "track_amplitude=0.3"],
}


@pytest.fixture(scope="module")
def windows_host(tmp_path_factory) -> Path:
    """The C host cross-compiled for x86_64 Windows with zig (same sources and flags as on Linux)."""
    from hpdob_fmu.toolchain import zig_cc

    out = tmp_path_factory.mktemp("winhost") / "fmi_host.exe"
    argv = [*zig_cc(), "-target", "x86_64-windows-gnu", *STRICT, "-O2", "-isystem", str(fmi_headers()),
            *map(str, HOST_SOURCES), "-o", str(out)]
    result = subprocess.run(argv, capture_output=True, text=True)
    assert result.returncode == 0 and not result.stderr.strip(), result.stderr
    return out


@pytest.mark.parametrize("name, fmi_version", [pytest.param(n, v, id=f"{n}-fmi{v}") for v in (2, 3)
                                               for n in FMU_NAMES])
def test_c_host_under_wine_equals_linux(name, fmi_version, windows_host, c_host, unpacked_native, wine_env,
                                        tmp_path):
    """No Python and no remoting: fmi_host.exe loads the FMU's Windows DLL (FMI 2.0 win64, FMI 3.0
    x86_64-windows) under wine; its CSV equals the Linux host's on the Linux binary to 1e-12."""
    folder = unpacked_native(name, fmi_version)
    step = float(read_model_description(str(folder)).defaultExperiment.stepSize)
    options = ["--quiet", "--input", str(write_csv(tmp_path / "in.csv", input_table(name, step))),
               "--stop", repr(N_STEPS * step), "--step", repr(step)]
    runs = []
    for prefix, host in (([shutil.which("wine64")], windows_host), ([], c_host)):
        out = tmp_path / f"{host.stem}{len(runs)}.csv"
        result = run_host(host, folder, [*options, "--output", str(out)], NONLINEAR.get(name, []),
                          env=clean_env(WINEDEBUG="-all"), prefix=prefix)
        assert result.returncode == 0, result.stderr[-3000:]
        runs.append(read_csv(out))
    _compare(f"{name} FMI {fmi_version} C host", *runs)
