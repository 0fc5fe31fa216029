"""The FMU runtime (``fmu_src/``): where its files are, and its modules imported.

``fmu_src/`` is installed as the package ``hpdob_fmu.fmu_src`` (``setup.py`` maps the folder into
the package: the checkout's folder in an editable install, a copy in a wheel); when this package
runs uninstalled from a source tree it is the checkout's ``fmu_src/``.  The builders copy its files
into the FMUs; the facts they write about the FMUs (the tolerances of ``fmu_src/timing.py``) come
from the runtime's modules, imported, so that they are the values the FMUs apply.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]


def _fmu_src_dir() -> Path:
    try:
        from .. import fmu_src
    except ImportError:
        return ROOT / "fmu_src"
    return Path(fmu_src.__file__).resolve().parent


FMU_SRC = _fmu_src_dir()
"""The folder of the FMU sources (the slaves ``<Name>.py``, the runtime, ``native/``)."""


def runtime_module(name: str) -> ModuleType:
    """The runtime module ``fmu_src/<name>.py`` (standard library only), imported: the installed
    ``hpdob_fmu.fmu_src.<name>``, or the checkout's file when this package runs uninstalled."""
    try:
        return importlib.import_module(f"..fmu_src.{name}", __package__)
    except ImportError:
        key = f"_hpdob_fmu_src_{name}"
        if key not in sys.modules:
            spec = importlib.util.spec_from_file_location(key, FMU_SRC / f"{name}.py")
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            sys.modules[key] = module
        return sys.modules[key]


def runtime_constant(name: str):
    """The tolerance ``name`` of the FMU runtime (``fmu_src/timing.py``), imported."""
    timing = runtime_module("timing")
    if not hasattr(timing, name):
        raise LookupError(f"fmu_src/timing.py defines no constant {name}")
    return getattr(timing, name)
