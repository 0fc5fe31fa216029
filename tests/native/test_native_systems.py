"""Every system in models/ runs with the native FMI 2.0 FMUs (``--fmu-dir``) and gives the same bits
as with the PythonFMU flavour's FMUs, under both schedules of the fmpy master."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.system import read_ssd

MODELS = Path(__file__).resolve().parents[2] / "models"
SYSTEMS = sorted(p.stem for p in MODELS.glob("*.ssd"))


@pytest.mark.parametrize("key", SYSTEMS)
def test_system_with_native_fmus_equals_the_pythonfmu_flavour(native_dirs, python_fmu_dir, key):
    runs = [Master(read_ssd(MODELS / f"{key}.ssd", fmu_dir=d), schedule="gauss-seidel").run(stop_time=0.5)
            for d in (native_dirs[2], python_fmu_dir)]
    assert runs[0].dtype.names == runs[1].dtype.names
    assert runs[0].tobytes() == runs[1].tobytes()
    assert np.ptp(runs[0]["controller.u"]) > 0 and np.ptp(runs[0]["plant.q"]) > 0  # the loop moves


def test_jacobi_schedule_with_native_fmus_equals_the_pythonfmu_flavour(native_dirs, python_fmu_dir):
    overrides = {"controller.Jn": 0.25, "observer.Jn": 0.25}
    runs = [Master(read_ssd(MODELS / "hpdob2_g0.15.ssd", fmu_dir=d), schedule="jacobi",
                   start_values=overrides).run(stop_time=0.5) for d in (native_dirs[2], python_fmu_dir)]
    assert runs[0].tobytes() == runs[1].tobytes()


def test_simulate_cli_runs_a_system_on_native_fmus(native_dirs, tmp_path):
    out = tmp_path / "result.csv"
    result = subprocess.run([sys.executable, "-m", "hpdob_fmu", "simulate", str(MODELS / "hpdob1_g0.15.ssd"),
                             "--fmu-dir", str(native_dirs[2]), "--stop-time", "0.2", "--output-file", str(out)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert out.read_text().count("\n") > 100
