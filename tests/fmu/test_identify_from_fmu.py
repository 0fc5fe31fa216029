"""identify on a log recorded from the ServoPlant FMU itself (fmpy drives it with a multisine torque)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

from hpdob_fmu.cli import main
from hpdob_fmu.core.ssv import read_ssv

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from servo_logs import TRUTH, excitation  # noqa: E402

TS, N = 1e-3, 3000


def record(plant: Path, path: Path, **sensor) -> None:
    """The FMU's q, qd, u_applied under the multisine, one row per step, as fmpy writes them."""
    time = np.arange(N) * TS
    signal = np.array(list(zip(time, excitation(N, TS))), dtype=[("time", float), ("u", float)])
    start = {"J": TRUTH["J"], "b": TRUTH["b"], "coulomb": TRUTH["coulomb"], "step_load": TRUTH["offset"],
             "step_time": 0.0, **sensor}
    result = simulate_fmu(str(plant), start_values=start, input=signal, output=["q", "qd", "u_applied"],
                          step_size=TS, output_interval=TS, stop_time=(N - 1) * TS)
    rows = ["time,q,qd,u_applied"] + [",".join(repr(float(v)) for v in row) for row in result]
    path.write_text("\n".join(rows) + "\n")


@pytest.mark.parametrize("sensor,rtol", [({}, 1e-6), ({"velocity_noise": 1e-3, "encoder_counts": 4096, "seed": 3}, None)],
                         ids=["noise-free", "noise-and-encoder"])
def test_identify_recovers_the_fmu_plant(fmu_paths, tmp_path, sensor, rtol, capsys):
    log = tmp_path / "servo.csv"
    record(fmu_paths["ServoPlant"], log, **sensor)
    ssv = tmp_path / "servo.ssv"
    assert main(["identify", str(log), "--columns", "u=u_applied", "--u-is-applied", "--output-file", str(ssv)]) == 0
    values = read_ssv(ssv)
    names = {"ServoPlant.J": "J", "ServoPlant.b": "b", "ServoPlant.coulomb": "coulomb", "ServoPlant.step_load": "offset"}
    out = capsys.readouterr().out
    for key, name in names.items():
        if rtol is not None:
            np.testing.assert_allclose(values[key].value, TRUTH[name], rtol=rtol, err_msg=name)
        else:  # within the reported 95 % interval (this seed; the coverage over seeds is the unit tests')
            line = next(row for row in out.splitlines() if row.startswith(f"| {name} |"))
            low, high = (float(x) for x in line.split("[")[1].split("]")[0].split(","))
            assert low <= TRUTH[name] <= high, line
