"""The import contracts of pyproject.toml (the layers of docs/development.md), run with import-linter.

The checked tree passes; a copy of it with one import added against a contract fails, naming that
contract and the import.  So the contracts can fail, and do on the arrows the layers forbid.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` as CI runs it, in ``root`` (import-linter puts its working folder first on the path)."""
    return subprocess.run([str(LINT_IMPORTS), "--no-cache", "--no-logo"], cwd=root, capture_output=True, text=True,
                          timeout=120)


def test_the_tree_keeps_every_contract():
    run = lint_imports(ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    assert f"Contracts: {len(CONFIG['contracts'])} kept, 0 broken." in run.stdout


def test_every_module_of_the_package_sits_in_a_layer():
    layers = next(c for c in CONFIG["contracts"] if c["type"] == "layers")["layers"]
    named = {m.strip() for layer in layers for m in layer.split("|")}
    top = {f"hpdob_fmu.{p.stem}" for p in (ROOT / "hpdob_fmu").glob("*.py") if p.stem != "__init__"}
    top |= {f"hpdob_fmu.{p.parent.name}" for p in (ROOT / "hpdob_fmu").glob("*/__init__.py")}
    assert top - named == set()
    assert named - top == {"fmu_src"}


UPWARD = [
    # (file, the import added to it, contract expected to break, the arrow in the report)
    pytest.param("hpdob_fmu/sweep/maps.py", "from ..paper import figures", "layers",
                 "hpdob_fmu.sweep.maps -> hpdob_fmu.paper.figures", id="sweep-imports-paper"),
    pytest.param("hpdob_fmu/fmus/embedded_results.py", "from ..cosim import master", "layers",
                 "hpdob_fmu.fmus.embedded_results -> hpdob_fmu.cosim.master", id="building-imports-simulating"),
    pytest.param("hpdob_fmu/cosim/kernel.py", "from ..fmus.native import platforms", "layers",
                 "hpdob_fmu.cosim.kernel -> hpdob_fmu.fmus.native.platforms", id="simulating-imports-building"),
    pytest.param("hpdob_fmu/core/observers.py", "from ..loop import configurations", "layers",
                 "hpdob_fmu.core.observers -> hpdob_fmu.loop.configurations", id="core-imports-loop"),
    pytest.param("fmu_src/timing.py", "import hpdob_fmu.core.errors", "fmu-runtime",
                 "fmu_src.timing -> hpdob_fmu.core.errors", id="runtime-imports-package"),
    pytest.param("hpdob_fmu/loop/monolithic.py", "import fmpy", "maths",
                 "hpdob_fmu.loop.monolithic -> fmpy", id="maths-imports-fmpy"),
    pytest.param("hpdob_fmu/cosim/system.py", "import libcosimpy", "other-importers",
                 "hpdob_fmu.cosim.system -> libcosimpy", id="master-imports-libcosim"),
]


@pytest.mark.parametrize("path, line, contract, arrow", UPWARD)
def test_an_import_against_a_contract_fails(tmp_path, path, line, contract, arrow):
    for part in ("hpdob_fmu", "fmu_src"):
        shutil.copytree(ROOT / part, tmp_path / part, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    target = tmp_path / path
    target.write_text(target.read_text() + f"\n{line}  # added against the layers\n")
    run = lint_imports(tmp_path)
    name = next(c["name"] for c in CONFIG["contracts"] if c["id"] == contract)
    words = " ".join(run.stdout.split())  # the report wraps long lines
    assert run.returncode == 1, run.stdout + run.stderr
    assert f"{name} BROKEN" in words and "Contracts: " in words and " kept, 1 broken." in words
    assert arrow in words.split("Broken contracts", 1)[1]
