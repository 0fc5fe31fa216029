"""Declared = actual, in every flavour: the start values and bounds of each ``modelDescription.xml`` are
what the binary reads back and accepts (``hpdob-fmu check``, :mod:`hpdob_fmu.verification.declarations`);
a tampered description (another start, a wider or a narrower bound) fails ``check`` with one line naming
the variable."""

import math
import xml.etree.ElementTree as ET
import zipfile

import pytest

from hpdob_fmu.cli import main
from hpdob_fmu.core.fmu_variables import FMU_NAMES, FMUS, native_variables
from hpdob_fmu.verification.declarations import check_declarations

FLAVOURS = ("pythonfmu", "native2", "native3", "native3-clocked")


@pytest.fixture(scope="module")
def flavour_paths(python_fmu_dir, native_paths, clocked_dir):
    return {"pythonfmu": {n: python_fmu_dir / f"{n}.fmu" for n in FMU_NAMES}, "native2": native_paths[2],
            "native3": native_paths[3], "native3-clocked": {n: clocked_dir / f"{n}.fmu" for n in FMU_NAMES}}


def _declared_bounds(name, flavour):
    """Bounds in the declaration; a clocked FMU also declares ``max`` = ``min`` = its clock's interval for ``Ts``."""
    clocked = flavour == "native3-clocked" and name != "ServoPlant"
    return sum((v.low is not None) + (v.high is not None or (clocked and v.name == "Ts"))
               for v in _variables(name, flavour) if v.causality == "parameter")


def _variables(name, flavour):
    """The variables of the flavour's FMU: the native ones have the Model Exchange variables too."""
    return FMUS[name].variables if flavour == "pythonfmu" else native_variables(FMUS[name])


CASES = [pytest.param(f, n, id=f"{f}-{n}") for f in FLAVOURS for n in FMU_NAMES]


@pytest.mark.parametrize("flavour, name", CASES)
def test_declared_starts_and_bounds_are_the_binarys(flavour_paths, flavour, name):
    result = check_declarations(flavour_paths[flavour][name])
    assert result.mismatches == []
    assert result.bounds == _declared_bounds(name, flavour) > 0
    assert result.starts == sum(1 for v in _variables(name, flavour) if v.causality in ("parameter", "input"))


def _tampered(src, dest, variable, **attributes):
    """``src`` with the attributes of ``variable``'s type element (FMI 2.0) or variable (FMI 3.0) changed."""
    with zipfile.ZipFile(src) as fmu:
        root = ET.fromstring(fmu.read("modelDescription.xml"))
        members = {i.filename: fmu.read(i) for i in fmu.infolist()}
    node = next(n for n in root.find("ModelVariables") if n.get("name") == variable)
    target = node[0] if node.tag == "ScalarVariable" else node
    for key, value in attributes.items():
        target.set(key, value)
    members["modelDescription.xml"] = ET.tostring(root, encoding="unicode").encode()
    with zipfile.ZipFile(dest, "w") as out:
        for member, data in members.items():
            out.writestr(member, data)
    return dest


TAMPERS = [
    # (FMU, variable, attribute, value, the line's text after the variable)
    ("HPDOb2", "g_o", "start", "0.2", "declared start 0.2, the FMU reads back 0.15"),
    ("HPDOb2", "g_p", "max", "2.0", "declared max 2.0, but the FMU refuses g_p = 2.0"),
    ("ServoPlant", "n_substeps", "max", "5000", "declared max 5000, but the FMU accepts n_substeps = 5001 beyond it"),
    ("PDController", "Jn", "min", "0.0", "declared min 0.0, but the FMU refuses Jn = 0.0"),
    ("ServoPlant", "coulomb_velocity", "min", "5e-324", "declared min 5e-324, but the FMU refuses coulomb_velocity"),
]


@pytest.mark.parametrize("flavour", FLAVOURS)
@pytest.mark.parametrize("name, variable, attribute, value, text", TAMPERS,
                         ids=[f"{t[0]}-{t[1]}-{t[2]}={t[3]}" for t in TAMPERS])
def test_a_tampered_declaration_is_one_mismatch_naming_the_variable(flavour_paths, tmp_path, flavour, name, variable,
                                                                    attribute, value, text):
    tampered = _tampered(flavour_paths[flavour][name], tmp_path / f"{name}.fmu", variable, **{attribute: value})
    (line,) = check_declarations(tampered).mismatches
    assert line.startswith(f"{variable}: {text}"), line


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_tampered_declaration_fails_check_in_one_line(flavour_paths, tmp_path, capsys, flavour):
    name, variable, attribute, value, text = TAMPERS[0]
    tampered = _tampered(flavour_paths[flavour][name], tmp_path / f"{name}.fmu", variable, **{attribute: value})
    code = main(["check", str(tampered)])
    out = capsys.readouterr().out
    assert code == 1, out
    lines = [line for line in out.splitlines() if "declared != actual" in line]
    assert lines == [f"{tampered}: declared != actual: {variable}: {text}"], out
    assert f"{tampered}: declarations: 1 mismatch(es) (" in out


def test_the_declared_bounds_are_inclusive_edges(native_paths):
    """The FMI 3.0 description's min/max as numbers: a strict bound is written as the next double inside it."""
    with zipfile.ZipFile(native_paths[3]["HPDOb1"]) as fmu:
        root = ET.fromstring(fmu.read("modelDescription.xml"))
    g_p = next(n for n in root.find("ModelVariables") if n.get("name") == "g_p")
    assert float(g_p.get("min")) == math.nextafter(0.0, 1.0) and float(g_p.get("max")) == math.nextafter(2.0, 0.0)
