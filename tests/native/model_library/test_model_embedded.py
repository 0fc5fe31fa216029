"""The README's embedded control loop, extracted and compiled as it stands, against the Python core."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

from hpdob_fmu.loop import monolithic
from hpdob_fmu.core import controller, observers, plant

from . import model_lib as cm

README = cm.MODEL_LIBRARY_DIR / "README.md"
HARNESS = cm.ENTRY.parent / "embedded_harness.c"


def readme_snippet() -> str:
    """The C block under the README's "Embedded use" heading."""
    section = README.read_text().split("## Embedded use", 1)[1]
    return re.search(r"```c\n(.*?)```", section, re.S).group(1)


def test_the_snippet_is_a_short_control_loop():
    body = readme_snippet()
    loop = body[body.index("for (int64_t k"):body.rindex("return 0;")]
    assert len(loop.strip().splitlines()) <= 10
    assert "hpdob_observer_step" in loop and "hpdob_control" in loop


@pytest.fixture(scope="module")
def loop_output(tmp_path_factory):
    cc = cm.system_cc()
    if cc is None:
        pytest.skip("no system C compiler (cc) on PATH")
    tmp = tmp_path_factory.mktemp("embedded")
    snippet = tmp / "embedded_loop.c"
    snippet.write_text(readme_snippet())
    exe = tmp / "embedded_loop"
    cmd = [cc, *cm.CFLAGS, "-I", str(cm.MODEL_LIBRARY_DIR), f'-DHPDOB_EMBEDDED_SNIPPET="{snippet}"', str(HARNESS),
           *map(str, cm.model_sources()), "-o", str(exe), "-lm"]
    build = subprocess.run(cmd, capture_output=True, text=True)
    assert build.returncode == 0 and build.stderr == "", build.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    rows = [line.split() for line in run.stdout.splitlines()]
    return [(int(k), *(float.fromhex(v) for v in values)) for k, *values in rows]


def python_loop(n_steps: int) -> np.ndarray:
    """The harness's servo and the snippet's controller as the monolithic reference (Gauss-Seidel)."""
    disturbance = plant.DisturbanceParams(coulomb=0.1, gravity=0.3, periodic_amplitude=0.2, periodic_frequency=2.0,
                                          step_load=0.5, step_time=1.0)
    config = monolithic.LoopConfig(
        plant=plant.make_plant_params(0.15, 0.05, disturbance, 2),
        controller=controller.make_controller_params(100.0, 10.0, 0.125, 0.045, 1e-4, True),
        observer=observers.make_observer_params(0.125, 0.045, 1e-4, 0.15, 0.15, 2),
        sensor=plant.make_sensor_params(4096, 0.001, 3),
    )
    return monolithic.simulate(config, n_steps, "gauss-seidel")


def test_the_embedded_loop_gives_the_python_torques_bit_for_bit(loop_output):
    n = len(loop_output)
    assert n == 35_000
    rows = python_loop(n)
    k, u, q, qd = (np.array(column) for column in zip(*loop_output))
    assert (k == np.arange(n)).all()
    # row k holds what the loop read at t_k; its u(k) is recorded at the next point
    assert u.tobytes() == rows["u"][1:].tobytes()
    assert q.tobytes() == rows["q"][:-1].tobytes()
    assert qd.tobytes() == rows["qd"][:-1].tobytes()
    assert np.ptp(rows["q_ref"]) > 0.5  # the run reaches the tracking phase
