"""The last-resort handler: a bug (an exception no command foresaw) is one line on stderr that says
where the full report went, never a traceback; the report holds the traceback and the command line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hpdob_fmu import cli
from hpdob_fmu.commands import analyze
from .reliability_helpers import ROOT


def _report(line: str) -> Path:
    assert "full report in " in line, line
    return Path(line.split("full report in ", 1)[1].split(";", 1)[0])


@pytest.mark.parametrize("error", [ZeroDivisionError("division by zero"), KeyError("J"),
                                   ValueError("two\nlines")], ids=["zero-division", "key", "two-lines"])
def test_a_bug_is_one_line_and_a_report(error, tmp_path, monkeypatch, capsys):
    def broken(args):
        raise error

    monkeypatch.setattr(analyze, "run", broken)
    monkeypatch.setenv(cli.CRASH_DIR_VARIABLE, str(tmp_path))
    assert cli.main(["analyze", "--dest", str(tmp_path / "out")]) == cli.EXIT_ERROR
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("hpdob-fmu analyze: internal error: " + type(error).__name__)
    assert "Traceback" not in captured.err + captured.out
    report = _report(lines[0]).read_text()
    assert report.startswith("hpdob-fmu ") and "command line: hpdob-fmu analyze --dest" in report
    assert "Traceback (most recent call last)" in report and "in broken" in report


def test_a_bug_on_the_real_command_line(tmp_path):
    """The same through a real process: its stderr is the one line, the report lies in the folder named."""
    code = ("import sys; from hpdob_fmu.commands import analyze; "
            "analyze.run = lambda args: [][1]; from hpdob_fmu.cli import main; sys.exit(main())")
    env = dict(os.environ, **{cli.CRASH_DIR_VARIABLE: str(tmp_path)},
               PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    done = subprocess.run([sys.executable, "-c", code, "analyze", "--dest", str(tmp_path / "out")], cwd=tmp_path,
                          capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 1 and done.stdout == ""
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "internal error: IndexError" in lines[0], done.stderr
    assert _report(lines[0]).parent == tmp_path and "IndexError" in _report(lines[0]).read_text()


def test_an_unwritable_report_folder_is_said_too(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(analyze, "run", lambda args: 1 / 0)
    monkeypatch.setenv(cli.CRASH_DIR_VARIABLE, str(tmp_path / "no" / "such"))
    assert cli.main(["analyze", "--dest", str(tmp_path / "out")]) == cli.EXIT_ERROR
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "the report could not be written" in lines[0]
