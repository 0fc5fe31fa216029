"""Bad systems and failing FMUs give clear errors; a failure mid-run keeps the recorded rows."""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import MODELS
from hpdob_fmu.core.errors import CosimError, SystemDefinitionError
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.system import read_ssd


def _edited(tmp_path: Path, fmu_dir: Path, key: str, old: str, new: str) -> Path:
    text = (MODELS / f"{key}.ssd").read_text()
    assert old in text, old
    path = tmp_path / f"{key}.ssd"
    path.write_text(text.replace(old, new, 1))
    return path


def _master(path, fmu_dir, **kwargs):
    return Master(read_ssd(path, fmu_dir=fmu_dir), **kwargs)


CASES = [
    ("missing-fmu", 'source="../fmus/HPDOb1.fmu"', 'source="../fmus/NoSuch.fmu"',
     r"FMU file '.*NoSuch\.fmu' does not exist"),
    ("unknown-variable", 'startConnector="tau_hat" endElement="controller"',
     'startConnector="tau_hat_x" endElement="controller"',
     r"component 'observer' \(HPDOb1\.fmu\) has no variable 'tau_hat_x' \(connection source\)"),
    ("causality-mismatch", 'startElement="controller" startConnector="u" endElement="plant" endConnector="u"',
     'startElement="controller" startConnector="q" endElement="plant" endConnector="u"',
     r"controller\.q has causality 'input', expected 'output'"),
    ("type-mismatch", '<ssv:Parameter name="g_o"><ssv:Real value="0.15"/>',
     '<ssv:Parameter name="g_o"><ssv:Integer value="1"/>',
     r"parameter binding observer\.g_o has type Integer, but the FMU's variable is Real"),
    ("unknown-parameter", '<ssv:Parameter name="g_o">', '<ssv:Parameter name="g_oo">',
     r"component 'observer' \(HPDOb1\.fmu\) has no variable 'g_oo' \(parameter binding\)"),
    ("unconnected-input", '<ssd:Connection startElement="plant" startConnector="q" endElement="observer" endConnector="q"/>',
     "", r"input observer\.q is not connected: connect it, or give it a value"),
    ("wrong-step", 'baseStepSize="0.0001"', 'baseStepSize="0.0002"',
     r"component 'observer' \(HPDOb1\.fmu\) is a fixed-step discrete FMU with Ts = 0\.0001 s, but the system "
     r"step is 0\.0002 s"),
    ("no-step", 'baseStepSize="0.0001"', 'stepSize="0.0001"', r"no positive step size"),
    ("not-ssp", 'kind="input"', 'kind="inlet"', r"Failed to validate"),
    ("not-xml", "<ssd:Elements>", "<ssd:Elementz>", r"not well-formed XML"),
]


@pytest.mark.parametrize("old, new, pattern", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_system_gives_a_clear_error(tmp_path, fmu_dir, old, new, pattern):
    path = _edited(tmp_path, fmu_dir, "hpdob1_g0.15", old, new)
    with pytest.raises(SystemDefinitionError) as info:
        _master(path, fmu_dir).run(stop_time=0.01)
    assert re.search(pattern, str(info.value)), str(info.value)


def test_missing_system_file(tmp_path):
    with pytest.raises(SystemDefinitionError, match="does not exist"):
        read_ssd(tmp_path / "nothing.ssd")


def test_stop_time_not_a_whole_number_of_steps(system):
    with pytest.raises(SystemDefinitionError, match=r"is not a whole number of steps of 0\.0001 s"):
        Master(system("pd")).run(stop_time=0.00015)


def test_unknown_record_column(system):
    with pytest.raises(SystemDefinitionError, match=r"cannot record \['plant\.nope'\]"):
        Master(system("pd")).run(stop_time=0.001, record=["plant.nope"])


def test_bad_parameter_value_fails_at_initialisation_naming_it(system):
    master = Master(system("hpdob1_g0.15"), start_values={"observer.g_o": 2.5})
    with pytest.raises(CosimError) as info:
        master.run(stop_time=0.01)
    message = str(info.value)
    assert "component 'observer'" in message and "fmi2ExitInitializationMode" in message
    assert "g_o = 2.5" in message and info.value.time == 0.0


def test_failing_fmu_mid_run_names_component_and_time_and_keeps_rows(system):
    """A step load of 1e308 N.m at t = 0.05 s overflows the plant: it refuses that step."""
    master = Master(system("dob_g0.15"), start_values={"plant.step_load": 1e308, "plant.step_time": 0.05})
    with pytest.raises(CosimError) as info:
        master.run(stop_time=0.2)
    error = info.value
    assert error.component == "plant"
    assert 0.049 < error.time < 0.0501
    assert "component 'plant': fmi2DoStep returned" in str(error) and "t = 0.05" in str(error)
    assert "not finite" in str(error)
    rows = error.result
    assert 490 <= len(rows) <= 501 and np.all(np.isfinite(rows["plant.q"]))
    np.testing.assert_allclose(rows["time"], np.arange(len(rows)) * 1e-4, rtol=0, atol=1e-12)


def test_fmu_whose_binary_does_not_load_leaves_the_working_directory_as_it_was(tmp_path, fmu_dir):
    """fmpy changes into the binary's folder to load it and stays there when the load fails; the
    master restores the working directory (else relative paths, an output file included, break)."""
    import os
    import zipfile

    broken = tmp_path / "fmus"
    shutil.copytree(fmu_dir, broken)
    fmu = broken / "HPDOb1.fmu"
    with zipfile.ZipFile(fmu_dir / "HPDOb1.fmu") as source, zipfile.ZipFile(fmu, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            target.writestr(item, b"not a shared library" if item.filename.endswith(".so") else data)
    cwd = os.getcwd()
    with pytest.raises(Exception, match="Failed to load shared library"):
        Master(read_ssd(MODELS / "hpdob1_g0.15.ssd", fmu_dir=broken)).run(stop_time=0.001)
    assert os.getcwd() == cwd
