"""Regenerate ``models/sweeps/*.toml``, the reference sweeps, from :mod:`hpdob_fmu.paper.plane`.

Run from the repository root: ``python build_scripts/write_sweeps.py``.  A test checks that the
committed files equal what this writes.
"""

from pathlib import Path

from hpdob_fmu.paper.plane import write_sweep_files

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    for path in write_sweep_files(ROOT / "models" / "sweeps"):
        print(path.relative_to(ROOT))
