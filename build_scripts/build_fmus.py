"""Build the five FMUs from a source checkout: ``python build_scripts/build_fmus.py [--dest DIR] [NAME ...]``.

A thin entry point over :func:`hpdob_fmu.fmus.pythonfmu.build_all` (the same as ``hpdob-fmu build --dest DIR``);
the default destination is ``fmus/`` in the current folder.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's hpdob_fmu, installed or not

from hpdob_fmu.fmus.pythonfmu import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main())
