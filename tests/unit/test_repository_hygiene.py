"""The repository describes behaviour, not this machine or a tracker: no absolute paths of a
particular machine (home, root, work or temporary folders) and no issue or ticket numbers in any
tracked text file."""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MACHINE_PATH = re.compile("/(" + "|".join(("work", "root", "home", "tmp")) + ")/")
TRACKER_NUMBER = re.compile(r"\b[Ii]ssues? \d|(?:^|[\s(])#\d+\b")  # "#12" as a ticket; "x.md#1-..." is a link


def _tracked_text_files():
    try:
        listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    for name in listed.decode().split("\0"):
        path = ROOT / name
        if name and path.is_file():
            data = path.read_bytes()
            if b"\0" not in data:
                yield name, data.decode("utf-8", errors="replace")


@pytest.mark.parametrize("pattern", [MACHINE_PATH, TRACKER_NUMBER], ids=["machine_path", "tracker_number"])
def test_no_tracked_file_has(pattern):
    found = [f"{name}:{number}: {line.strip()[:100]}" for name, text in _tracked_text_files()
             for number, line in enumerate(text.splitlines(), 1) if pattern.search(line)]
    assert found == []


@pytest.mark.parametrize("line, pattern", [
    ("cd /wor" + "k/main && python", MACHINE_PATH), ("see /tm" + "p/x.csv", MACHINE_PATH),
    ('"""Iss' + 'ue 7.2, numerical guards', TRACKER_NUMBER), ("(iss" + "ue 2, item 1)", TRACKER_NUMBER),
    ("fixed in #" + "42", TRACKER_NUMBER),
])
def test_the_patterns_catch_what_they_are_for(line, pattern):
    assert pattern.search(line)


def test_links_to_numbered_headings_are_not_tracker_numbers():
    assert not TRACKER_NUMBER.search("[design.md section 4](design.md#4-schedules)")
