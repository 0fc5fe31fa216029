"""Record a servo log from the ServoPlant FMU: the stand-in for a real drive in docs/identify_tune.md.

    python examples/identify/record_log.py fmus/ServoPlant.fmu servo_log.csv

Drives the FMU with fmpy, open loop, by a torque of three sines (the slowest reverses the velocity
twice a second) for 4 s at 10 kHz, with a plant the identification does not know: J = 0.11 kg.m2,
b = 0.03 N.m.s/rad, Coulomb friction 0.04 N.m, a constant load of 0.015 N.m, a 4096-count encoder
and white velocity noise of 1e-3 rad/s.  Writes time, q, qd and u_applied (the torque applied over
the step that ended at each row), as a co-simulation result holds them.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from fmpy import simulate_fmu

TS, DURATION = 1e-4, 4.0
PLANT = {"J": 0.11, "b": 0.03, "coulomb": 0.04, "step_load": 0.015, "step_time": 0.0,
         "encoder_counts": 4096, "velocity_noise": 1e-3, "seed": 7}


def main(fmu: str, output: str) -> None:
    n = int(round(DURATION / TS)) + 1
    t = np.arange(n) * TS
    u = 0.3 * np.sin(2 * math.pi * 0.5 * t) + 0.1 * np.sin(2 * math.pi * 2.3 * t + 1) + 0.05 * np.sin(2 * math.pi * 7.1 * t + 2)
    signal = np.array(list(zip(t, u, np.zeros(n))), dtype=[("time", float), ("u", float), ("tau_in", float)])
    result = simulate_fmu(fmu, start_values=PLANT, input=signal, output=["q", "qd", "u_applied"], step_size=TS,
                          output_interval=TS, stop_time=DURATION)
    with open(output, "w") as f:
        f.write("time,q,qd,u_applied\n")
        for row in result:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    print(f"{len(result)} rows -> {output}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
