"""``hpdob-fmu verify``: the verification matrix passes on the session's FMUs and fails on bad ones."""

import math
import re
import shutil

import numpy as np
import pytest

from conftest import MODELS
from hpdob_fmu import cli
from hpdob_fmu.verification import matrix as verify

ROW = re.compile(r"^(?:[a-z0-9]+\s{2,})?(\d)\s{2}(.+?)\s{2,}.*?\s(pass|FAIL|skipped)(\s|$)")  # flavour first


def _rows(text):
    """``(item, check, result)`` of every table row in ``text``."""
    return [(int(m.group(1)), m.group(2), m.group(3)) for m in map(ROW.match, text.splitlines()) if m]


def test_verify_quick_passes_every_check(fmu_dir, capsys):
    code = cli.main(["verify", "--quick", "--fmu-dir", str(fmu_dir)])
    out = capsys.readouterr().out
    rows = _rows(out)
    assert code == 0, out
    assert rows and all(result != "FAIL" for _, _, result in rows), out
    passed = {item for item, _, result in rows if result == "pass"}
    assert passed == {1, 2, 3, 4, 5, 6}, out  # every item of the matrix really ran
    assert re.search(r"^\d+ checks: \d+ pass, 0 FAIL, \d+ skipped$", out, re.MULTILINE)
    for name in ("ConventionalDOb", "HPDOb1", "HPDOb2", "ServoPlant", "PDController"):
        assert any(item == 1 and name in check for item, check, _ in rows)
        assert any(item == 5 and name in check for item, check, _ in rows)


@pytest.fixture
def wrong_fmu_dir(fmu_dir, tmp_path):
    """The session's FMUs, but ``HPDOb2.fmu`` is a copy of HPDOb1 and ``ServoPlant.fmu`` is garbage."""
    bad = tmp_path / "bad_fmus"
    shutil.copytree(fmu_dir, bad)
    shutil.copyfile(fmu_dir / "HPDOb1.fmu", bad / "HPDOb2.fmu")
    (bad / "ServoPlant.fmu").write_bytes(b"PK\x03\x04 truncated")
    return bad


def test_verify_fails_on_a_wrong_fmu_and_names_it(wrong_fmu_dir, capsys):
    code = cli.main(["verify", "--quick", "--fmu-dir", str(wrong_fmu_dir), "--checks", "validate", "replay"])
    out = capsys.readouterr().out
    rows = _rows(out)
    assert code == 1, out
    failed = {check for _, check, result in rows if result == "FAIL"}
    assert "validate ServoPlant" in failed
    assert any(check.startswith("replay HPDOb2") for check in failed)
    assert not any(check.startswith(("replay HPDOb1", "replay ConventionalDOb", "validate HPDOb")) for check in failed)
    assert re.search(r"^\d+ checks: \d+ pass, [1-9]\d* FAIL", out, re.MULTILINE)


def test_a_crashing_check_is_a_fail_row_not_an_exception(tmp_path):
    rows = verify.check_gauss_seidel(tmp_path, MODELS, ["dob_g0.15"], 0.01)  # no FMUs in tmp_path
    assert [r.status for r in rows] == [verify.FAIL]
    assert "does not exist" in rows[0].note and math.isnan(rows[0].deviation)


@pytest.mark.parametrize("actual, expected, deviation", [
    ([1.0, 2.0], [1.0, 2.0], 0.0),
    ([1.0, 2.0 + 4e-12], [1.0, 2.0], 2e-12),
    ([0.0, 0.0], [0.0, 0.0], 0.0),
    ([1.0, math.nan], [1.0, 2.0], math.inf),
    ([1.0], [1.0, 2.0], math.inf),
], ids=["identical", "relative-to-peak", "zeros", "nan", "shape"])
def test_relative_deviation(actual, expected, deviation):
    assert verify.relative_deviation(actual, expected) == pytest.approx(deviation, rel=1e-3)


def test_max_deviation_measures_a_column_against_its_component_and_unit():
    expected = {"obs.tau_hat": np.array([0.0, 2.0]), "obs.delta_hat": np.array([0.0, 1e-3]),
                "plant.q": np.array([1e-3, 0.0])}
    actual = {"obs.tau_hat": expected["obs.tau_hat"], "obs.delta_hat": expected["obs.delta_hat"] + [0, 2e-15],
              "plant.q": expected["plant.q"]}
    units = {"obs.tau_hat": "N.m", "obs.delta_hat": "N.m", "plant.q": "rad"}
    d, where = verify.max_deviation(actual, expected, [(c, c) for c in expected], units, np.array([0.0, 0.1]))
    assert d == pytest.approx(1e-15) and where == "worst obs.delta_hat at t = 0.1 s"
    assert verify.max_deviation(actual, expected, [(c, c) for c in expected])[0] == pytest.approx(2e-12)


def test_table_lists_every_row_and_counts_them():
    rows = [verify.verdict(1, "validate X", "fmpy validate", 0, 0),
            verify.verdict(4, "jacobi y", "libcosim", 2e-12, 1e-12),
            verify.Check(4, "jacobi y", "ecos", math.nan, 1e-12, verify.SKIPPED, "ecospy cannot be imported")]
    text = verify.format_table(rows)
    assert [r for _, _, r in _rows(text)] == ["pass", "FAIL", "skipped"]
    assert text.splitlines()[-1] == "3 checks: 1 pass, 1 FAIL, 1 skipped"
    assert verify.failed(rows) and not verify.failed(rows[:1])
