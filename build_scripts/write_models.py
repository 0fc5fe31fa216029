"""Regenerate ``models/*.ssd`` from :mod:`hpdob_fmu.loop.configurations` (FMUs expected in ``fmus/``).

Run from the repository root: ``python build_scripts/write_models.py``.  A test checks that the
committed files equal what this writes.
"""

from pathlib import Path

from hpdob_fmu.cosim.ssd_writer import write_models

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    for path in write_models(ROOT / "models", ROOT / "fmus"):
        print(path.relative_to(ROOT))
