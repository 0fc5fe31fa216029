"""build --parameters: the FMUs' declared starts, their read-back values and the .ssv agree; check passes."""

from __future__ import annotations

import zipfile

import pytest
from fmpy import extract, instantiate_fmu, read_model_description

from hpdob_fmu.cli import main
from hpdob_fmu.core.ssv import ParameterValue, write_ssv

VALUES = {"Jn": ParameterValue(0.2, "kg.m2"), "bn": ParameterValue(0.03, "N.m.s/rad"),
          "HPDOb2.g_p": ParameterValue(0.4), "HPDOb2.g_o": ParameterValue(0.35),
          "ServoPlant.J": ParameterValue(0.11, "kg.m2"), "ServoPlant.coulomb": ParameterValue(0.05, "N.m")}
EXPECTED = {"HPDOb2": {"Jn": 0.2, "bn": 0.03, "g_p": 0.4, "g_o": 0.35}, "ServoPlant": {"J": 0.11, "coulomb": 0.05}}


@pytest.mark.parametrize("flavour", [[], ["--native"]], ids=["pythonfmu", "native2"])
def test_built_fmus_carry_the_ssv_values(tmp_path, flavour, capsys):
    ssv = write_ssv(tmp_path / "p.ssv", VALUES)
    dest = tmp_path / "fmus"
    assert main(["build", "--dest", str(dest), "--parameters", str(ssv), *flavour, "HPDOb2", "ServoPlant"]) == 0
    for name, expected in EXPECTED.items():
        fmu = dest / f"{name}.fmu"
        md = read_model_description(str(fmu))
        declared = {v.name: float(v.start) for v in md.modelVariables if v.name in expected}
        assert declared == expected
        instance = instantiate_fmu(extract(str(fmu), unzipdir=str(tmp_path / f"x_{name}")), md)
        try:
            instance.setupExperiment(startTime=0.0)
            instance.enterInitializationMode()
            refs = [next(v.valueReference for v in md.modelVariables if v.name == n) for n in expected]
            assert dict(zip(expected, instance.getReal(refs))) == expected  # the binary's own defaults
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
