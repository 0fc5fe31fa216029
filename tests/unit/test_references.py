"""The embedded references (extra/org.fmi-standard.fmi-ls-ref): layout, CSV form, and that their input
signals are the closed loop's, aligned as an importer sets them (no FMU built here)."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from hpdob_fmu.core.errors import SystemDefinitionError
from hpdob_fmu.core.fmu_records import run_core
from hpdob_fmu.core.fmu_variables import FMU_NAMES, FMUS
from hpdob_fmu.loop import configurations as cfg
from hpdob_fmu.loop.monolithic import simulate
from hpdob_fmu.fmus import embedded_results


def test_manifest_has_the_reference_fmus_form_and_names_both_files():
    root = ET.fromstring(embedded_results.manifest_xml("HPDOb2"))
    ls = "{http://fmi-standard.org/fmi-ls-manifest}"
    assert root.tag == "fmiReferences"
    assert root.get(f"{ls}fmi-ls-name") == "org.fmi-standard.fmi-ls-ref"
    assert root.get(f"{ls}fmi-ls-version") == "1.0.0-alpha.1"
    related = {e.get("role"): (e.get("type"), e.get("source")) for e in root.iter("Related")}
    assert related == {"result": ("text/csv", "HPDOb2_out.csv"), "input": ("text/csv", "HPDOb2_in.csv")}


@pytest.mark.parametrize("name", FMU_NAMES)
def test_files_sit_in_the_layered_standards_folder_with_the_default_experiments_rows(name):
    files = embedded_results.reference_files(name)
    folder = "extra/org.fmi-standard.fmi-ls-ref/"
    assert sorted(files) == sorted(folder + f for f in ("fmi-ls-manifest.xml", f"{name}_in.csv", f"{name}_out.csv"))
    declaration = FMUS[name]
    n = round(declaration.stop_time / declaration.step_size)
    result = embedded_results.parse_csv(files[f"{folder}{name}_out.csv"], "out")
    inputs = embedded_results.parse_csv(files[f"{folder}{name}_in.csv"], "in")
    assert result.dtype.names == ("time",) + tuple(v.name for v in declaration.variables if v.causality == "output")
    assert inputs.dtype.names == ("time",) + tuple(v.name for v in declaration.variables if v.causality == "input")
    assert len(result) == len(inputs) == n + 1
    np.testing.assert_allclose(result["time"], np.linspace(0.0, declaration.stop_time, n + 1), rtol=0, atol=1e-12)
    assert all(np.ptp(inputs[c]) > 0 for c in inputs.dtype.names if c not in ("time", "tau_in"))  # signals move
    assert np.ptp(result[result.dtype.names[1]]) > 0


def test_header_is_quoted_and_numbers_read_back_bit_for_bit():
    text = embedded_results.csv_text({"time": [0.0, 0.1], "x": [1 / 3, -2.5e-300]})
    assert text.splitlines()[0] == '"time","x"'
    back = embedded_results.parse_csv(text, "x")
    assert back["x"][0] == 1 / 3 and back["x"][1] == -2.5e-300


def test_observer_and_controller_inputs_are_the_closed_loops_signals_as_an_importer_sets_them():
    # the loop's own observer and controller, fed the input files, recompute the loop's estimate and command
    loop_config = cfg.loop_config(cfg.BY_KEY[embedded_results.INPUT_CONFIGURATION])
    values = cfg.BY_KEY[embedded_results.INPUT_CONFIGURATION].parameters()
    n = 1000
    loop = simulate(loop_config, n + 1, "gauss-seidel")
    observer_in = embedded_results.default_inputs("HPDOb2")
    observer = run_core("HPDOb2", values["observer"], {c: observer_in[c][:n] for c in ("q", "qd", "u")})
    np.testing.assert_array_equal(observer.outputs["tau_hat"][1:], loop["tau_hat"][1:n + 1])
    controller_in = embedded_results.default_inputs("PDController")
    controller = run_core("PDController", values["controller"], {c: controller_in[c][:n] for c in ("q", "qd", "tau_hat")})
    np.testing.assert_array_equal(controller.outputs["u"][1:], loop["u"][1:n + 1])
    plant_in = embedded_results.default_inputs("ServoPlant")  # 1 ms steps: the command held from every 10th sample
    np.testing.assert_array_equal(plant_in["u"][:100], loop["u"][np.arange(100) * 10 + 1])


@pytest.mark.parametrize("text,message", [
    ("", "at least one row"),
    ('"x","time"\n1,2\n', "start with time"),
    ('"time","x"\n0,1\n0.1\n', "line 3 has 1 cells"),
    ('"time","x"\n0,1\n0.1,abc\n', "not a number"),
    ('"time","x"\n0.2,1\n0.1,1\n', "monotonically increasing"),
])
def test_malformed_csv_is_refused_naming_the_line(text, message):
    with pytest.raises(SystemDefinitionError, match=message):
        embedded_results.parse_csv(text, "HPDOb2_out.csv")
