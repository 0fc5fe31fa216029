"""``hpdob_fmu.fmus.flavours`` and the verification table over several flavours."""

import shutil
import zipfile

import pytest

from hpdob_fmu import cli

from hpdob_fmu.fmus import flavours
from hpdob_fmu.core.errors import SystemDefinitionError, UsageError


def test_parse_accepts_lists_and_all_and_names_a_wrong_flavour():
    assert flavours.parse("native3, pythonfmu") == ["native3", "pythonfmu"]
    assert flavours.parse("all") == ["pythonfmu", "native2", "native3"]
    with pytest.raises(SystemDefinitionError, match="'native4'.*pythonfmu, native2, native3"):
        flavours.parse("native2,native4")


def test_detect_reads_the_flavour_from_the_fmus(fmu_dir, tmp_path):
    assert flavours.detect(fmu_dir) == "pythonfmu"
    fake = tmp_path / "fake"
    fake.mkdir()
    for name in ("HPDOb1", "HPDOb2"):  # an FMI 3.0 model description, an FMI 2.0 one with sources/
        with zipfile.ZipFile(fake / f"{name}.fmu", "w") as z:
            version = "3.0" if name == "HPDOb1" else "2.0"
            z.writestr("modelDescription.xml", f'<fmiModelDescription fmiVersion="{version}"/>')
            z.writestr("sources/x.c", "")
    assert flavours.flavour_of(fake / "HPDOb1.fmu") == "native3"
    assert flavours.flavour_of(fake / "HPDOb2.fmu") == "native2"
    with pytest.raises(SystemDefinitionError, match="mixes flavours"):
        flavours.detect(fake)
    with pytest.raises(SystemDefinitionError, match="holds none of the FMUs"):
        flavours.detect(tmp_path)


def test_the_same_flavour_twice_is_refused(fmu_dir, tmp_path):
    shutil.copytree(fmu_dir, tmp_path / "again")
    with pytest.raises(SystemDefinitionError, match="both hold pythonfmu FMUs"):
        flavours.labelled_dirs([fmu_dir, tmp_path / "again"])


@pytest.fixture
def only_pythonfmu_builds(fmu_dir, monkeypatch):
    """``flavours.build`` that copies the session's PythonFMU FMUs and cannot build the native ones."""
    def build(flavour, dest):
        if flavour != "pythonfmu":
            raise UsageError(f"cannot build the {flavour} FMUs here (no compiler in this test)")
        return shutil.copytree(fmu_dir, dest)

    monkeypatch.setattr(flavours, "build", build)


def _cells(out):
    return [line.split() for line in out.splitlines()]


def test_a_flavour_that_cannot_be_built_is_skipped_when_looked_for(only_pythonfmu_builds, capsys):
    code = cli.main(["verify", "--quick", "--checks", "validate"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert [c[:2] + c[8:9] for c in _cells(out) if c[1:3] == ["0", "build"]] == [
        ["native2", "0", "skipped"], ["native3", "0", "skipped"]], out
    assert sum(c[:2] == ["pythonfmu", "1"] and c[-1] == "pass" for c in _cells(out)) == 5, out
    assert "7 checks: 5 pass, 0 FAIL, 2 skipped" in out


def test_a_flavour_that_cannot_be_built_fails_when_asked_for(only_pythonfmu_builds, fmu_dir, capsys):
    code = cli.main(["verify", "--quick", "--fmu-dir", str(fmu_dir), "--flavour", "pythonfmu,native3",
                     "--checks", "validate"])
    out = capsys.readouterr().out
    assert code == 1, out
    assert [c[:2] + c[8:9] for c in _cells(out) if c[1:3] == ["0", "build"]] == [["native3", "0", "FAIL"]], out
    assert "no compiler in this test" in out
