"""The table of docs/fmus.md "Where each FMU's code is" (build_scripts/fmu_files.py) names every file of
every FMU, and finds each FMU's files from the code rather than from a list typed beside it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from hpdob_fmu.core.fmu_variables import FMU_NAMES

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("fmu_files", ROOT / "build_scripts" / "fmu_files.py")
fmu_files = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fmu_files)
TABLE = fmu_files.fmu_files_block()


def _fmu_files():
    """Every file that goes into an FMU: the core, fmu_src/ and its native sources (caches aside)."""
    core = [p for p in (ROOT / "hpdob_fmu" / "core").glob("*.py") if p.name != "__init__.py"]
    runtime = [p for p in (ROOT / "fmu_src").rglob("*") if p.is_file() and "__pycache__" not in p.parts
               and p.name != "__init__.py"]
    return sorted(p.relative_to(ROOT).as_posix() for p in core + runtime)


@pytest.mark.parametrize("path", _fmu_files())
def test_every_file_of_the_fmus_is_in_the_table_with_what_it_holds(path):
    row = next((line for line in TABLE.splitlines() if line.startswith(f"| `{path}` |")), None)
    assert row is not None, f"{path} is not in the table of docs/fmus.md (build_scripts/fmu_files.py)"
    assert row.split("|")[2].strip(), f"{path}: no docstring or leading comment says what it holds"


@pytest.mark.parametrize("name", FMU_NAMES)
def test_each_fmu_row_names_its_slave_glue_and_the_core_it_runs(name):
    row = next(line for line in TABLE.splitlines() if line.startswith(f"| {name} |"))
    assert f"`fmu_src/{name}.py`" in row and f"`{name}.c`" in row
    assert fmu_files.python_maths(name), name  # at least one core module holds its maths
    assert all((ROOT / "fmu_src" / "native" / "model_library" / p.name).is_file() for p in fmu_files.library_files(name))


def test_the_observers_and_the_plant_are_found_where_their_code_is():
    # the facts the table must get right, checked against what the sources say themselves
    assert "observers" in fmu_files.python_maths("HPDOb2") and "plant" not in fmu_files.python_maths("HPDOb2")
    assert fmu_files.python_maths("ServoPlant") == ["plant", "sampled_plant"]
    assert [p.name for p in fmu_files.glue_files("HPDOb2")] == ["HPDOb2.c", "hpdob_observer_fmu.h"]
    assert "hpdob_observers.c" in [p.name for p in fmu_files.library_files("HPDOb2")]
    assert "hpdob_controller.c" not in [p.name for p in fmu_files.library_files("HPDOb2")]
    assert fmu_files.first_sentence("The DOb, paper eq. (5)-(9). More.") == "The DOb, paper eq. (5)-(9)."
