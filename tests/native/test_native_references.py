"""The native FMUs of both FMI versions carry the same embedded references as the PythonFMU flavour and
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
