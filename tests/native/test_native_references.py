"""The native FMUs of both FMI versions carry the same embedded results as the PythonFMU flavour and
pass ``hpdob-fmu check`` on them; the cross-check bundle refuses FMI 3.0 (the rules list 1.0 and 2.0)."""

import zipfile

import pytest

from hpdob_fmu.cli import main
from hpdob_fmu.core.fmu_variables import FMU_NAMES
from hpdob_fmu.verification.embedded import check_fmu
from native_helpers import VERSIONS

FOLDER = "extra/org.fmi-standard.fmi-ls-ref"


@pytest.mark.parametrize("version", VERSIONS)
def test_native_fmus_carry_the_flavour_independent_references_and_pass_bit_for_bit(native_paths, python_fmu_dir,
                                                                                      version):
    for name in FMU_NAMES:
        with zipfile.ZipFile(native_paths[version][name]) as native, \
                zipfile.ZipFile(python_fmu_dir / f"{name}.fmu") as python:
            for member in ("fmi-ls-manifest.xml", f"{name}_in.csv", f"{name}_out.csv"):
                assert native.read(f"{FOLDER}/{member}") == python.read(f"{FOLDER}/{member}")
        (fmpy_run,) = check_fmu(native_paths[version][name])
        assert fmpy_run.ok and fmpy_run.rows and all(row.worst == 0.0 for row in fmpy_run.rows), fmpy_run


def test_fmi3_libcosim_is_skipped_and_the_cross_check_bundle_refuses_fmi3(native_paths, native_dirs, tmp_path, capsys):
    code = main(["check", str(native_paths[3]["PDController"]), "--importer", "libcosim"])
    out = capsys.readouterr().out
    assert code == 0 and "[libcosim]: skipped: libcosim runs FMI 2.0 FMUs only, not FMI 3.0" in out
    assert main(["cross-check", "--dest", str(tmp_path), "--fmu-dir", str(native_dirs[3])]) == 1
    assert "FMI 3.0: the FMI cross-check rules list FMI versions 1.0, 2.0 only" in capsys.readouterr().err
    assert not (tmp_path / "fmus").exists()


def test_clocked_fmus_pass_check_through_their_clock_and_ecos_is_skipped(clocked_dir, capsys):
    """fmpy's simulate_fmu drives no clocks: check activates the input clock itself at every sample; the
    clocked FMUs carry the same references, and ecos (no Event Mode) is reported as skipped."""
    for name in ("ConventionalDOb", "HPDOb2", "PDController"):
        (fmpy_run,) = check_fmu(clocked_dir / f"{name}.fmu")
        assert fmpy_run.ok and fmpy_run.rows and all(row.worst == 0.0 for row in fmpy_run.rows), fmpy_run
    assert main(["check", str(clocked_dir / "HPDOb1.fmu"), "--importer", "ecos"]) == 0
    out = capsys.readouterr().out
    assert "[ecos]: skipped: ecos has no FMI 3.0 Event Mode, which a clocked FMU needs" in out
    assert "[fmpy] delta_hat: worst deviation 0 at" in out


def test_a_clocked_fmu_whose_reference_was_edited_fails_check(clocked_dir, tmp_path):
    fmu = tmp_path / "HPDOb2.fmu"
    with zipfile.ZipFile(clocked_dir / "HPDOb2.fmu") as source, zipfile.ZipFile(fmu, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == f"{FOLDER}/HPDOb2_out.csv":
                lines = data.decode().splitlines()
                for i in range(400, 600):  # a 20 ms stretch of tau_hat shifted by 0.5 N.m
                    fields = lines[i].split(",")
                    fields[1] = repr(float(fields[1]) + 0.5)
                    lines[i] = ",".join(fields)
                data = ("\n".join(lines) + "\n").encode()
            target.writestr(item, data)
    (fmpy_run,) = check_fmu(fmu)
    assert not fmpy_run.ok
    assert [row.ok for row in fmpy_run.rows if row.column == "tau_hat"] == [False]
