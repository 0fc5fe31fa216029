"""``hpdob_fmu.atomic``: a file written under ``<name>.partial`` replaces the target only when
complete; a failure or an interruption leaves the target as it was and no partial file."""

import pytest

from hpdob_fmu.atomic import PARTIAL_SUFFIX, replaced_when_complete


def test_complete_write_replaces_the_target(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with replaced_when_complete(target) as partial:
        assert partial == tmp_path / ("out.csv" + PARTIAL_SUFFIX)
        partial.write_text("new\n")
        assert target.read_text() == "old\n"  # readers see the old file until the end
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt()],
                         ids=["disk_full", "ctrl_c"])
def test_failed_write_leaves_the_target_and_no_partial(tmp_path, error):
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with pytest.raises(type(error)):
        with replaced_when_complete(target) as partial:
            partial.write_text("half")
            raise error
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


def test_a_target_that_did_not_exist_is_not_created_on_failure(tmp_path):
    with pytest.raises(RuntimeError):
        with replaced_when_complete(tmp_path / "new.fmu") as partial:
            partial.write_bytes(b"PK")
            raise RuntimeError("build failed")
    assert list(tmp_path.iterdir()) == []
