"""build --parameters: the FMUs' declared starts, their read-back values and the .ssv agree; check passes."""

from __future__ import annotations

import zipfile

import pytest
from fmpy import extract, instantiate_fmu, read_model_description
from fmpy.fmi3 import FMU3Slave

from hpdob_fmu.cli import main
from hpdob_fmu.core.ssv import ParameterValue, write_ssv

VALUES = {"Jn": ParameterValue(0.2, "kg.m2"), "bn": ParameterValue(0.03, "N.m.s/rad"),
          "HPDOb2.g_p": ParameterValue(0.4), "HPDOb2.g_o": ParameterValue(0.35),
          "ServoPlant.J": ParameterValue(0.11, "kg.m2"), "ServoPlant.coulomb": ParameterValue(0.05, "N.m")}
EXPECTED = {"HPDOb2": {"Jn": 0.2, "bn": 0.03, "g_p": 0.4, "g_o": 0.35}, "ServoPlant": {"J": 0.11, "coulomb": 0.05}}


FLAVOURS = [pytest.param([], ["HPDOb2"], id="pythonfmu"),
            pytest.param(["--native"], ["HPDOb2", "ServoPlant"], id="native2", marks=pytest.mark.slow),
            pytest.param(["--native", "--fmi-version", "3"], ["HPDOb2", "ServoPlant"], id="native3",
                         marks=pytest.mark.slow),
            pytest.param(["--native", "--fmi-version", "3", "--clocked"], ["HPDOb2"], id="native3-clocked",
                         marks=pytest.mark.slow),
            pytest.param([], ["ServoPlant"], id="pythonfmu-plant", marks=pytest.mark.slow)]


@pytest.mark.parametrize("flavour,names", FLAVOURS)
def test_built_fmus_carry_the_ssv_values(tmp_path, flavour, names, capsys):
    ssv = write_ssv(tmp_path / "p.ssv", VALUES)
    dest = tmp_path / "fmus"
    assert main(["build", "--dest", str(dest), "--parameters", str(ssv), *flavour, *names]) == 0
    for name in names:
        expected = EXPECTED[name]
        fmu = dest / f"{name}.fmu"
        md = read_model_description(str(fmu))
        declared = {v.name: float(v.start) for v in md.modelVariables if v.name in expected}
        assert declared == expected
        unzipped = extract(str(fmu), unzipdir=str(tmp_path / f"x_{name}"))
        if md.fmiVersion.startswith("3"):
            instance = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier)
            instance.instantiate(eventModeUsed=md.coSimulation.hasEventMode)
        else:
            instance = instantiate_fmu(unzipped, md)
        try:
            refs = [next(v.valueReference for v in md.modelVariables if v.name == n) for n in expected]
            if md.fmiVersion.startswith("3"):
                instance.enterInitializationMode()
                read_back = instance.getFloat64(refs)
            else:
                instance.setupExperiment(startTime=0.0)
                instance.enterInitializationMode()
                read_back = instance.getReal(refs)
            assert dict(zip(expected, read_back)) == expected  # the binary's own defaults, none set
        finally:
            instance.freeInstance()
        with zipfile.ZipFile(fmu) as archive:
            page = archive.read("documentation/index.html").decode()
        assert all(repr(v) in page for v in expected.values())
        assert main(["check", str(fmu)]) == 0, capsys.readouterr()


def test_a_value_out_of_bounds_is_refused(tmp_path, capsys):
    ssv = write_ssv(tmp_path / "p.ssv", {"HPDOb2.g_o": ParameterValue(2.5)})
    assert main(["build", "--dest", str(tmp_path / "f"), "--parameters", str(ssv), "HPDOb2"]) == 1
    err = capsys.readouterr().err
    assert "g_o" in err and "2.5" in err and "2" in err
    assert not (tmp_path / "f").exists() or not any((tmp_path / "f").iterdir())
