"""The native model descriptions describe the same interface as the PythonFMU flavour's: the same
variables, value references, units, bounds, starts, documentation and structure (FMI 2.0: the same
XML element for element; FMI 3.0: the same facts in its vocabulary), from the one declaration."""

import re
import types
import xml.etree.ElementTree as ET
import zipfile

import pytest

from hpdob_fmu.core import fmu_variables
from hpdob_fmu.core.fmu_variables import FMU_NAMES, FMUS, native_variables
from hpdob_fmu.core.errors import UsageError
from hpdob_fmu.fmus.native import codegen
from hpdob_fmu.fmus.runtime import FMU_SRC

FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def _canonical(element):
    """Tag, attributes and children of ``element``, independent of attribute order and indentation."""
    return element.tag, dict(element.attrib), [_canonical(child) for child in element]


def _xml(path):
    with zipfile.ZipFile(path) as fmu:
        return ET.fromstring(fmu.read("modelDescription.xml"))


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmi2_variables_units_experiment_and_structure_equal_the_pythonfmu_flavour(native_paths, python_fmu_dir,
                                                                                     name):
    native, python = _xml(native_paths[2][name]), _xml(python_fmu_dir / f"{name}.fmu")
    extras = FMUS[name].model_exchange  # the native FMUs' Model Exchange variables, after the declared ones
    n = len(FMUS[name].variables)
    scalars = native.find("ModelVariables")
    assert [s.get("name") for s in scalars][n:] == [v.name for v in extras]
    for scalar, v in zip(list(scalars)[n:], extras):
        assert scalar.get("causality") == v.causality and scalar[0].get("derivative") == (
            str(1 + [x.get("name") for x in scalars].index(v.derivative)) if v.derivative else None)
        scalars.remove(scalar)
    structure = native.find("ModelStructure")
    derivatives = structure.find("Derivatives")
    assert [int(u.get("index")) for u in (derivatives if derivatives is not None else ())] == [
        n + 1 + i for i, v in enumerate(extras) if v.derivative]
    if derivatives is not None:
        structure.remove(derivatives)
    initial = structure.find("InitialUnknowns")
    initial[:] = [u for u in initial if int(u.get("index")) <= n]
    units = native.find("UnitDefinitions")
    units[:] = [u for u in units if u.get("name") in {v.unit for v in FMUS[name].variables}]
    for tag in ("ModelVariables", "UnitDefinitions", "DefaultExperiment", "ModelStructure"):
        assert _canonical(native.find(tag)) == _canonical(python.find(tag)), tag
    assert native.find("ModelExchange").get("modelIdentifier") == name
    assert native.get("description") == python.get("description") == FMUS[name].description
    cosim, python_cosim = native.find("CoSimulation"), python.find("CoSimulation")
    assert cosim.get("needsExecutionTool") == "false"
    assert python_cosim.get("needsExecutionTool") == "true"
    for flag in ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUstate", "canSerializeFMUstate",
                 "canBeInstantiatedOnlyOncePerProcess"):
        assert cosim.get(flag) == python_cosim.get(flag), flag
    assert [c.get("name") for c in native.find("LogCategories")] == [
        "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"]


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmi3_variables_equal_the_declaration(native_paths, name):
    root = _xml(native_paths[3][name])
    fmi2_bounds = {s.get("name"): (s[0].get("min"), s[0].get("max"))
                   for s in _xml(native_paths[2][name]).find("ModelVariables")}
    declared = native_variables(FMUS[name])
    nodes = list(root.find("ModelVariables"))
    assert [n.get("name") for n in nodes] == [v.name for v in declared] + ["time"]
    for vr, (node, v) in enumerate(zip(nodes, declared)):
        assert node.tag == FMI3_TYPES[v.type]
        assert int(node.get("valueReference")) == vr
        assert (node.get("causality"), node.get("variability"), node.get("description")) == (
            v.causality, v.variability, v.description)
        assert node.get("unit", "") == v.unit
        if v.causality in ("output", "local"):
            assert node.get("initial") == "calculated" and node.get("start") is None
            assert node.get("derivative") == (str([x.name for x in declared].index(v.derivative))
                                              if v.derivative else None)
        elif v.type == "Boolean":
            assert node.get("start") == str(v.start).lower()
        else:
            assert type(v.start)(node.get("start")) == v.start
        for attribute, bound in zip(("min", "max"), fmi2_bounds[v.name]):  # the PythonFMU flavour's, as text
            assert node.get(attribute) == bound, (v.name, attribute)
    assert nodes[-1].get("causality") == "independent" and int(nodes[-1].get("valueReference")) == len(declared)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmi3_structure_and_flags_equal_the_fmi2_description(native_paths, name):
    fmi2, fmi3 = _xml(native_paths[2][name]), _xml(native_paths[3][name])
    vr_of_index = {i + 1: s.get("valueReference") for i, s in enumerate(fmi2.find("ModelVariables"))}
    structure2 = fmi2.find("ModelStructure")
    expected_outputs = [(vr_of_index[int(u.get("index"))], u.get("dependencies")) for u in structure2.find("Outputs")]
    expected_initial = [(vr_of_index[int(u.get("index"))],
                         None if u.get("dependencies") is None  # a state derivative: on every known
                         else " ".join(vr_of_index[int(i)] for i in u.get("dependencies").split()))
                        for u in structure2.find("InitialUnknowns")]
    structure3 = fmi3.find("ModelStructure")
    assert [(u.get("valueReference"), u.get("dependencies")) for u in structure3.findall("Output")] == expected_outputs
    assert [(u.get("valueReference"), u.get("dependencies"))
            for u in structure3.findall("InitialUnknown")] == expected_initial
    cosim = fmi3.find("CoSimulation")
    declaration = FMUS[name]
    assert cosim.get("canHandleVariableCommunicationStepSize") == str(not declaration.fixed_step).lower()
    assert (cosim.get("hasEventMode"), cosim.get("needsExecutionTool")) == ("false", "false")
    assert cosim.get("fixedInternalStepSize") == (repr(declaration.step_size) if declaration.fixed_step else None)
    assert fmi3.find("DefaultExperiment").attrib == fmi2.find("DefaultExperiment").attrib
    units = {u.get("name"): u[0].attrib for u in fmi3.find("UnitDefinitions")}
    assert units == {u: {k: str(e) for k, e in fmu_variables.UNITS[u].items()}
                     for u in {v.unit for v in native_variables(declaration) if v.unit} | {"s"}}
    expected_derivatives = [(vr_of_index[int(u.get("index"))],
                             " ".join(vr_of_index[int(i)] for i in u.get("dependencies").split()))
                            for u in (structure2.find("Derivatives") or ())]
    assert [(u.get("valueReference"), u.get("dependencies"))
            for u in structure3.findall("ContinuousStateDerivative")] == expected_derivatives
    assert (fmi3.find("ModelExchange") is not None) and (fmi2.find("ModelExchange") is not None)


@pytest.mark.parametrize("version", (2, 3))
def test_token_of_description_equals_the_binary_s_and_differs_between_fmus(native_paths, version):
    attribute = "guid" if version == 2 else "instantiationToken"
    tokens = []
    for name in FMU_NAMES:
        with zipfile.ZipFile(native_paths[version][name]) as fmu:
            header = fmu.read("sources/hpdob_variables.h").decode()
        token = _xml(native_paths[version][name]).get(attribute)
        assert f'#define HPDOB_TOKEN "{token}"' in header
        tokens.append(token)
    assert len(set(tokens)) == len(tokens)


def test_token_changes_with_any_source(tmp_path):
    declaration = FMUS["HPDOb1"]
    source = tmp_path / "a.c"
    source.write_text("int x;\n")
    first = codegen.instantiation_token(declaration, [source])
    assert codegen.instantiation_token(declaration, [source]) == first
    source.write_text("int y;\n")
    assert codegen.instantiation_token(declaration, [source]) != first
    assert codegen.instantiation_token(FMUS["HPDOb2"], [source]) != codegen.instantiation_token(declaration, [source])


def test_timing_header_carries_the_pythonfmu_flavour_s_constants(native_paths):
    text = "\n".join(p.read_text() for p in sorted(FMU_SRC.rglob("*.py")))
    with zipfile.ZipFile(native_paths[2]["ServoPlant"]) as fmu:
        header = fmu.read("sources/hpdob_timing.h").decode()
    for name in ("STEP_RTOL", "GRID_TOLERANCE", "TIME_RTOL"):
        python_value = float(re.search(rf"^{name} = ([0-9.e+-]+)\s*$", text, re.M).group(1))
        c_value = float(re.search(rf"#define HPDOB_{name} (\S+)", header).group(1))
        assert c_value == python_value, name


def test_variable_table_has_every_declared_variable_in_order(native_paths):
    with zipfile.ZipFile(native_paths[2]["ServoPlant"]) as fmu:
        header = fmu.read("sources/hpdob_variables.h").decode()
    rows = re.findall(r'^\s+\{"([^"]+)", (\d+), (HPDOB_\w+), (HPDOB_\w+), ([^,]+),', header, re.M)
    declared = native_variables(FMUS["ServoPlant"])
    assert [(r[0], int(r[1])) for r in rows] == [(v.name, i) for i, v in enumerate(declared)]
    assert [float(r[4]) for r in rows] == [float(v.start) for v in declared]
    assert [r[2] for r in rows] == ["HPDOB_" + v.type.upper() for v in declared]
    messages = dict(re.findall(r'^\s+\{"(\w+)", .*, "([^"]*)"\},$', header, re.M))
    assert (messages["n_substeps"], messages["J"], messages["q0"]) == ("must satisfy 1 <= n_substeps <= 10000", "must be > 0", "")


def test_missing_timing_constant_is_reported():
    timing = types.ModuleType("timing_without_time_rtol")
    timing.STEP_RTOL, timing.GRID_TOLERANCE = 1e-6, 1e-3
    with pytest.raises(UsageError, match=r"\['TIME_RTOL'\] not defined by timing_without_time_rtol"):
        codegen.timing_constants(timing)
