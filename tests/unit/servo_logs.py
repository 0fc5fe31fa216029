"""Synthetic servo logs for the identification tests: the ServoPlant core (the FMU's own maths,
:mod:`hpdob_fmu.core.sampled_plant`) driven open loop by a multisine torque that moves both ways."""

from __future__ import annotations

import math

import numpy as np

from hpdob_fmu.core import plant, sampled_plant
from hpdob_fmu.estimation.identification import ServoLog

TRUTH = {"J": 0.125, "b": 0.045, "coulomb": 0.05, "offset": 0.02, "gravity": 0.0}


def excitation(n: int, Ts: float, scale: float = 1.0) -> np.ndarray:
    """A torque with three sines: the slowest one reverses the velocity twice a second."""
    t = np.arange(n) * Ts
    return scale * (0.3 * np.sin(2 * math.pi * 0.5 * t) + 0.1 * np.sin(2 * math.pi * 2.3 * t + 1.0)
                    + 0.05 * np.sin(2 * math.pi * 7.1 * t + 2.0))


def servo_log(truth=TRUTH, noise: float = 0.0, counts: int = 0, seed: int = 0, n: int = 4000, Ts: float = 1e-3,
              u=None, name: str = "synthetic") -> ServoLog:
    """The measured rows of the plant ``truth`` under ``u`` (default :func:`excitation`), commanded at each row."""
    d = plant.DisturbanceParams(coulomb=truth["coulomb"], gravity=truth["gravity"], step_load=truth["offset"],
                                step_time=0.0)
    p = plant.make_plant_params(truth["J"], truth["b"], d)
    sensor = plant.make_sensor_params(counts, noise, seed)
    rng = plant.make_rng(sensor)
    u = excitation(n, Ts) if u is None else np.asarray(u, dtype=float)
    sample = sampled_plant.plant_start(p, sensor, rng, 0.0, 0.0, 0.0, 0.0)
    q, qd = [sample.q], [sample.qd]
    for k in range(n - 1):
        sample = sampled_plant.plant_step(p, sensor, rng, sample, k * Ts, Ts, float(u[k]), 0.0)
        q.append(sample.q)
        qd.append(sample.qd)
    return ServoLog(name, Ts, np.arange(n) * Ts, np.array(q), np.array(qd), u)


def write_csv(log: ServoLog, path) -> None:
    """The log as a CSV with the columns time, q, qd, u."""
    rows = ["time,q,qd,u"] + [",".join(repr(float(v)) for v in row) for row in zip(log.time, log.q, log.qd, log.u)]
    path.write_text("\n".join(rows) + "\n")
