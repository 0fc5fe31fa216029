"""Coverage of identify's 95 % intervals over seeds, on logs of the ServoPlant core with known values.

Run from the repository root::

    python benchmarks/identify_coverage.py [--seeds 400] [--noise 1e-3]

Prints, per parameter, the fraction of seeds whose interval holds the truth, the mean standard
error and the spread of the estimates (their standard deviation over seeds), and the relative
error of the noise-free fit; writes benchmarks/identify_coverage.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "unit"))

from servo_logs import TRUTH, servo_log  # noqa: E402

from hpdob_fmu.estimation.identification import identify  # noqa: E402

NAMES = ("J", "b", "coulomb", "offset")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=400)
    parser.add_argument("--noise", type=float, default=1e-3)
    parser.add_argument("--counts", type=int, default=4096)
    args = parser.parse_args()
    exact = identify([servo_log()])
    values, errors, hits = [], [], []
    for seed in range(1, args.seeds + 1):
        r = identify([servo_log(noise=args.noise, counts=args.counts, seed=seed)])
        est = r.estimates[: len(NAMES)]
        values.append([e.value for e in est])
        errors.append([e.std_error for e in est])
        hits.append([e.low <= TRUTH[e.name] <= e.high for e in est])
    values, errors, hits = map(np.array, (values, errors, hits))
    summary = {"seeds": args.seeds, "noise": args.noise, "counts": args.counts, "parameters": {}}
    print(f"{args.seeds} seeds, velocity noise {args.noise:g} rad/s, {args.counts} encoder counts")
    print("| parameter | noise-free relative error | coverage of the 95 % interval | mean standard error | "
          "spread over seeds |")
    print("|---|---|---|---|---|")
    for i, name in enumerate(NAMES):
        rel = abs(exact.value(name) - TRUTH[name]) / TRUTH[name]
        row = {"noise_free_relative_error": rel, "coverage": float(hits[:, i].mean()),
               "mean_std_error": float(errors[:, i].mean()), "spread": float(values[:, i].std())}
        summary["parameters"][name] = row
        print(f"| {name} | {rel:.2g} | {row['coverage']:.3f} | {row['mean_std_error']:.3g} | {row['spread']:.3g} |")
    (HERE / "identify_coverage.json").write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
