"""The built FMUs as files: ``fmpy validate``, modelDescription.xml against the declarations,
documentation, and the layout of the private bundle."""

import ast
import math
import re
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmu_helpers import OBSERVERS
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES, bundle_name
from hpdob_fmu.core import fmu_variables
from hpdob_fmu.core.errors import ParameterError
from hpdob_fmu.core.fmu_records import params_from_values

FIXED_STEP = [n for n in FMU_NAMES if fmu_variables.FMUS[n].fixed_step]
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_validate_finds_no_problem(name, fmu_paths):
    assert validate_fmu(str(fmu_paths[name])) == []


@pytest.mark.parametrize("name", FMU_NAMES)
def test_capability_flags(name, fmu_paths):
    cosim = read_model_description(str(fmu_paths[name])).coSimulation
    assert cosim.canGetAndSetFMUstate and cosim.canSerializeFMUstate
    assert not cosim.canBeInstantiatedOnlyOncePerProcess
    assert cosim.canHandleVariableCommunicationStepSize == (name not in FIXED_STEP)


@pytest.mark.parametrize("name", FIXED_STEP)
def test_fixed_step_attributes_and_default_experiment(name, fmu_paths):
    md = read_model_description(str(fmu_paths[name]))
    ts = fmu_variables.variable(name, "Ts").start
    experiment = md.defaultExperiment
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False
    assert float(experiment.stepSize) == ts
    # fmpy doubles its output interval while (stop - start) / interval > 1000
    assert (float(experiment.stopTime) - float(experiment.startTime)) / ts <= 1000
    assert all(v.variability == "discrete" for v in md.modelVariables if v.causality == "output")


@pytest.mark.parametrize("name", FMU_NAMES)
def test_variables_are_the_declared_ones(name, fmu_paths):
    md = read_model_description(str(fmu_paths[name]))
    declared = fmu_variables.FMUS[name].variables
    assert [v.name for v in md.modelVariables] == [v.name for v in declared]
    for v, d in zip(md.modelVariables, declared):
        assert (v.causality, v.variability, v.type, v.description) == (d.causality, d.variability, d.type,
                                                                      d.description)
        assert d.description
        assert (v.unit or "") == d.unit
        if d.causality == "output":
            assert v.initial == "calculated" and v.start is None
        elif d.type == "Real":
            assert float(v.start) == d.start
        assert (v.min is None, v.max is None) == (d.low is None, d.high is None), d.name
        for declared, outward in ((v.min, -math.inf), (v.max, math.inf)):
            if declared is not None:
                assert_inclusive_edge(name, d, float(declared), outward)


def _passes(name, d, value) -> bool:
    """Whether the core's validators let ``value`` of parameter ``d`` of FMU ``name`` through its bound (a
    value that passes it may still be refused because something derived from it overflows)."""
    try:
        params_from_values(name, {d.name: value})
    except ParameterError as error:
        return not str(error).startswith(f"{d.name} = {value!r} must ")
    return True


def assert_inclusive_edge(name, d, declared: float, outward: float) -> None:
    """FMI bounds are inclusive: the declared bound passes the core's checks, the next value outward does not."""
    if d.type == "Integer":
        declared = int(declared)
    beyond = declared + (1 if outward > 0 else -1) if d.type == "Integer" else math.nextafter(declared, outward)
    assert _passes(name, d, declared) and not _passes(name, d, beyond), (d.name, declared, beyond)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_physical_real_variable_has_a_unit(name, fmu_paths):
    md = read_model_description(str(fmu_paths[name]))
    dimensionless = {"g", "g_p", "g_o"}
    missing = [v.name for v in md.modelVariables if v.type == "Real" and not v.unit and v.name not in dimensionless]
    assert missing == []
    assert {u.name for u in md.unitDefinitions} == {v.unit for v in md.modelVariables if v.unit}


@pytest.mark.parametrize("name", FMU_NAMES)
def test_outputs_have_no_direct_feedthrough_and_initial_unknowns_are_declared(name, fmu_paths):
    md = read_model_description(str(fmu_paths[name]))
    outputs = [v for v in fmu_variables.FMUS[name].variables if v.causality == "output"]
    assert [u.variable.name for u in md.outputs] == [v.name for v in outputs]
    assert all(u.dependencies == [] for u in md.outputs)
    initial = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.initialUnknowns}
    assert initial == {v.name: sorted(v.initial_dependencies) for v in outputs}


@pytest.mark.parametrize("name", FMU_NAMES)
def test_documentation_has_the_variables_and_equations(name, fmu_paths):
    with zipfile.ZipFile(fmu_paths[name]) as z:
        page = z.read("documentation/index.html").decode()
    assert "<h2>Equations</h2>" in page
    for v in fmu_variables.FMUS[name].variables:
        assert f"<code>{v.name}</code>" in page


@pytest.mark.parametrize("name", FMU_NAMES)
def test_bundle_is_private_and_imports_only_stdlib(name, fmu_paths):
    bundle = bundle_name(name)
    with zipfile.ZipFile(fmu_paths[name]) as z:
        files = z.namelist()
        assert z.read("resources/slavemodule.txt").decode() == f"{bundle}_slave"
        sources = {f: z.read(f).decode() for f in files if f.endswith(".py")}
    assert all(f.startswith(f"resources/{bundle}") for f in sources), sorted(sources)
    assert not any(f.startswith("resources/pythonfmu/") for f in files)
    allowed = set(sys.stdlib_module_names) | {bundle}
    for path, source in sources.items():
        if "/pythonfmu/" in path:
            continue  # PythonFMU's own runtime, bundled privately (relative imports)
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.Import):
                tops = {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                tops = {node.module.split(".")[0]}
            else:
                continue
            assert tops <= allowed, f"{path}:{node.lineno} imports {tops - allowed}"


def test_observer_names_are_fmu_names():
    assert set(OBSERVERS) <= set(FMU_NAMES)


def _documented_tables():
    """``{fmu: {variable: row cells}}`` read from the generated block of docs/fmus.md (markdown, not code)."""
    text = (ROOT / "docs" / "fmus.md").read_text()
    block = text.split("<!-- generated:fmu-variables begin", 1)[1].split("<!-- generated:fmu-variables end", 1)[0]
    tables = {}
    for section in block.split("\n### ")[1:]:
        name, _, body = section.partition("\n")
        rows = [re.split(r"(?<!\\)\|", line.strip())[1:-1] for line in body.splitlines() if line.startswith("| `")]
        tables[name.strip()] = {cells[0].strip().strip("`"): [c.strip() for c in cells[1:]] for cells in rows}
    return tables


@pytest.mark.parametrize("name", FMU_NAMES)
def test_documented_tables_describe_the_built_fmus(name, fmu_paths):
    """What the variable tables of docs/fmus.md say, parsed as text, is what fmpy reads from each
    built FMU: the same variables in order, causality, type, start, unit and the numbers of the
    bounds (the block's currency test compares it only with its generator's output)."""
    table = _documented_tables()[name]
    md = read_model_description(str(fmu_paths[name]))
    assert list(table) == [v.name for v in md.modelVariables]
    for v in md.modelVariables:
        causality, kind, start, unit, _, declared, _ = table[v.name]
        assert (causality, kind, unit) == (v.causality, v.type, v.unit or ""), v.name
        if v.causality == "output":
            assert start == "", v.name
        elif v.type == "Boolean":
            assert start.lower() == str(v.start).lower(), v.name
        else:
            assert float(start) == float(v.start), v.name
        numbers = [float(x) for x in re.findall(r"-?\d+(?:\.\d*)?(?:e-?\d+)?", declared)]
        assert numbers == [float(b) for b in (v.min, v.max) if b is not None], v.name
