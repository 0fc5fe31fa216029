"""The pytest plugin as a user's test suite sees it (a separate pytest process in a folder of its own), and
the library behind it (:mod:`hpdob_fmu.testing`)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hpdob_fmu.core.errors import SystemDefinitionError
from hpdob_fmu.testing import assert_matches, assert_within_band, cosimulate, monolithic

MODELS = Path(__file__).resolve().parents[2] / "models"
USER_TESTS = '''
from hpdob_fmu import testing
from hpdob_fmu.testing import assert_matches

def test_gauss_seidel_bit_for_bit(hpdob_cosim, hpdob_monolithic):
    values = {"plant.J": 0.2, "observer.g_o": 0.3}
    assert_matches(hpdob_cosim("hpdob1_g0.15", values, stop_time=0.02),
                   hpdob_monolithic("hpdob1_g0.15", values, stop_time=0.02))

def test_pd_only_jacobi_with_the_former_fixture_name(hpdob_cosim, hpdob_reference):
    assert testing.reference is testing.monolithic  # the former names keep working
    assert_matches(hpdob_cosim("pd", schedule="jacobi", stop_time=0.02),
                   hpdob_reference("pd", schedule="jacobi", stop_time=0.02))

def test_a_wrong_expectation_fails(hpdob_cosim, hpdob_monolithic):
    assert_matches(hpdob_cosim("hpdob1_g0.15", stop_time=0.02),
                   hpdob_monolithic("hpdob1_g0.15", {"plant.J": 0.2}, stop_time=0.02), columns=["plant.q"])
'''


def _pytest(folder, *args):
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *map(str, args)],
                          capture_output=True, text=True, cwd=folder, timeout=300)


def test_importing_the_plugin_loads_nothing_heavy():
    done = subprocess.run([sys.executable, "-c", "import sys, hpdob_fmu.pytest_plugin; "
                           "print(sorted(m for m in ('numpy', 'fmpy', 'scipy') if m in sys.modules))"],
                          capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_user_suite_with_a_prebuilt_fmu_dir(fmu_dir, tmp_path):
    (tmp_path / "pytest.ini").write_text("[pytest]\n")
    (tmp_path / "test_user.py").write_text(USER_TESTS)
    done = _pytest(tmp_path, "--hpdob-fmu-dir", fmu_dir)
    assert "1 failed, 2 passed" in done.stdout, done.stdout + done.stderr
    assert "plant.q: " in done.stdout and " rows differ; worst at t = 0.02 s (row 200): " in done.stdout


def test_a_fmu_dir_without_the_fmus_or_an_unknown_flavour_fail_the_tests_that_use_them_only(tmp_path):
    (tmp_path / "pytest.ini").write_text("[pytest]\n")
    (tmp_path / "test_user.py").write_text("def test_no_fmus(hpdob_fmu_dir):\n    pass\n\n"
                                           "def test_unrelated():\n    pass\n\n"
                                           "def test_unknown_flavour(hpdob_fmu_build):\n    hpdob_fmu_build('fortran')\n")
    done = _pytest(tmp_path, "--hpdob-fmu-dir", tmp_path)
    assert "1 failed, 1 passed, 1 error" in done.stdout, done.stdout
    assert f"--hpdob-fmu-dir {tmp_path}: no ConventionalDOb.fmu, HPDOb1.fmu" in done.stdout
    assert "hpdob-fmu: flavour(s) ['fortran'] must be some of pythonfmu, native2, native3" in done.stdout


def test_an_ssd_file_and_its_configuration_give_the_same_monolithic_result(fmu_dir):
    by_key = monolithic("dob_g0.25", fmu_dir, {"observer.g": 0.3}, stop_time=0.01)
    by_file = monolithic(MODELS / "dob_g0.25.ssd", fmu_dir, {"observer.g": 0.3}, stop_time=0.01)
    assert by_key.dtype.names == by_file.dtype.names and len(by_key) == 101
    assert_matches(by_file, by_key)
    assert not np.array_equal(by_key["observer.tau_hat"], monolithic("dob_g0.25", fmu_dir, stop_time=0.01)["observer.tau_hat"])


def test_a_system_not_wired_as_the_design_has_no_monolithic_loop(fmu_dir, tmp_path):
    text = (MODELS / "hpdob2_g0.15.ssd").read_text()
    wire = '<ssd:Connection startElement="observer" startConnector="tau_hat" endElement="controller" endConnector="tau_hat"/>'
    assert wire in text
    (tmp_path / "cut.ssd").write_text(text.replace(wire, ""))
    with pytest.raises(SystemDefinitionError, match=r"not wired as docs/design.md section 4: missing "
                                                    r"\[\(\('observer', 'tau_hat'\), \('controller', 'tau_hat'\)\)\]"):
        monolithic(tmp_path / "cut.ssd", fmu_dir, stop_time=0.01)
    with pytest.raises(SystemDefinitionError, match="start value 'motor.J' must be <component>.<variable>"):
        monolithic("pd", fmu_dir, {"motor.J": 0.1}, stop_time=0.01)
    with pytest.raises(SystemDefinitionError, match="must be a configuration key"):
        cosimulate("no_such_loop", fmu_dir)


def test_tolerance_and_band_assertions_name_column_time_and_deviation(fmu_dir, tmp_path):
    result = cosimulate("hpdob2_g0.15", fmu_dir, stop_time=0.05)
    shifted = result.copy()
    shifted["observer.tau_hat"][300:] += 1e-9
    assert_matches(result, shifted, atol=2e-9)
    with pytest.raises(AssertionError, match=r"observer.tau_hat: 201 of 501 rows differ; worst at t = 0.03\d* s \(row 300\)"):
        assert_matches(result, shifted, atol=5e-10)
    far = result.copy()
    far["plant.q"][100:] += 1.0
    from fmpy.util import validate_result  # the band's own implementation agrees: outliers in plant.q only
    assert validate_result(result, far) > 0 and validate_result(result[["time", "plant.qd"]], far) == 0
    assert_within_band(result[["time", "plant.qd"]], far)
    with pytest.raises(AssertionError, match=r"plant.q: worst deviation 1 at t = 0.01 s, \d+ of 501 samples outside the band"):
        assert_within_band(result, far)
    with pytest.raises(AssertionError, match="result ends at t = 0.025 s, the recorded one at 0.05 s"):
        assert_within_band(result[:251], far)
