"""The README and ``docs/`` stay current, short and linked.

- every generated block (``build_scripts/update_docs.py``) holds exactly what its generator writes,
  and a lost marker is an error, not a skipped block;
- the README stays short; every relative link in the README and ``docs/*.md`` reaches an existing
  file and, for a ``#anchor``, an existing heading;
- every "design.md section N" cited anywhere in the repository is a section of ``docs/design.md``;
- numbers that the prose quotes from constants in the code equal those constants;
- CI runs the README's test command verbatim.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
README_LIMIT = 12_000  # bytes

_spec = importlib.util.spec_from_file_location("update_docs", ROOT / "build_scripts" / "update_docs.py")
update_docs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(update_docs)

#: (file, phrase quoted in it, the number inside the phrase, the constant it must equal)
QUOTED = (
    ("README.md", "slaves with a 1e-4 s step", 1e-4, "hpdob_fmu.loop.configurations:TS"),
    ("docs/fmus.md", "slaves with a 1e-4 s step", 1e-4, "hpdob_fmu.loop.configurations:TS"),
    ("docs/paper.md", "`Jn/J = 4.5`", 4.5, "hpdob_fmu.loop.configurations:INERTIA_RATIO"),
    ("docs/paper.md", "(Gauss-Seidel, 8 s each)", 8.0, "hpdob_fmu.loop.configurations:STOP_TIME"),
    ("docs/paper.md", "8 s per run", 8.0, "hpdob_fmu.loop.configurations:STOP_TIME"),
    ("docs/paper.md", "exclude the 20 ms after the load step", 0.020,
     "hpdob_fmu.paper.scenario:LOAD_STEP_EXCLUSION"),
    ("docs/reliability.md", "it\n  is now `1e-6 h + 1e-12 |t|`", 1e-6, "fmu_src:STEP_RTOL"),
    ("docs/reliability.md", "it\n  is now `1e-6 h + 1e-12 |t|`", 1e-12, "fmu_src:TIME_RTOL"),
    ("docs/verification.md", "At a binary step (2^-9 s)", 2.0 ** -9, "hpdob_fmu.verification.matrix:DYADIC_STEP"),
)

_FENCE = re.compile(r"^```.*?^```", re.S | re.M)
_CODE = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"\[[^\]\n]*\]\(([^)\s]+)\)")


def _prose(text: str) -> str:
    """``text`` without fenced code blocks and inline code (neither holds links)."""
    return _CODE.sub("", _FENCE.sub("", text))


def github_anchors(text: str) -> set:
    """The anchors GitHub gives the headings of ``text``: lower case, punctuation dropped,
    spaces as hyphens, ``-1``, ``-2`` ... for repeats."""
    anchors, seen = set(), {}
    for line in _FENCE.sub("", text).splitlines():
        match = re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not match:
            continue
        title = match.group(1).replace("`", "")
        slug = re.sub(r"[^\w\- ]", "", title.lower()).replace(" ", "-")
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        anchors.add(slug if count == 0 else f"{slug}-{count}")
    return anchors


def test_github_anchors_follow_githubs_rule():
    text = "# A title\n## 1. The maths, with the paper's errata\n### What \"error\" means here\n" \
           "## PythonFMU 0.7.0 limitations\n## A title\n```\n# not a heading\n```\n"
    assert github_anchors(text) == {"a-title", "1-the-maths-with-the-papers-errata", "what-error-means-here",
                                    "pythonfmu-070-limitations", "a-title-1"}


@pytest.mark.parametrize("name", sorted(update_docs.BLOCKS))
def test_generated_block_is_current(name):
    block = update_docs.BLOCKS[name]
    text = (ROOT / block.path).read_text()
    assert update_docs.replace_block(text, name, block.render()) == text, (
        f"{block.path}: generated block {name!r} is stale: run python build_scripts/update_docs.py")


def test_a_lost_or_doubled_marker_is_an_error():
    begin, end = update_docs.begin_marker("x"), update_docs.end_marker("x")
    for text in ("no block here", f"{begin}\nbody\n", f"{end}\n{begin}\n", f"{begin}\n{end}\n{begin}\n{end}\n"):
        with pytest.raises(ValueError, match="block 'x'"):
            update_docs.replace_block(text, "x", "body")


def test_an_edited_block_is_seen_as_stale():
    begin, end = update_docs.begin_marker("x"), update_docs.end_marker("x")
    current = f"head\n{begin}\n| a | 1 |\n{end}\ntail\n"
    assert update_docs.replace_block(current, "x", "| a | 1 |") == current
    assert update_docs.replace_block(current.replace("| 1 |", "| 2 |"), "x", "| a | 1 |") == current


def test_a_missing_runtime_constant_is_an_error():
    with pytest.raises(LookupError, match="NO_SUCH_CONSTANT is assigned 0 times"):
        update_docs.runtime_constant("NO_SUCH_CONSTANT")


def test_readme_is_short():
    size = len(README.read_bytes())
    assert size <= README_LIMIT, f"README.md is {size} bytes, the limit is {README_LIMIT}: move detail to docs/"


@pytest.mark.parametrize("path", [README] + DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path):
    broken = []
    for target in _LINK.findall(_prose(path.read_text())):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        file_part, _, anchor = target.partition("#")
        linked = (path.parent / file_part).resolve() if file_part else path
        if not linked.exists():
            broken.append(f"{target}: no file {file_part}")
        elif anchor and linked.suffix == ".md" and anchor not in github_anchors(linked.read_text()):
            broken.append(f"{target}: no heading #{anchor} in {linked.relative_to(ROOT)}")
    assert not broken, f"{path.relative_to(ROOT)}: broken links: {broken}"


def test_cited_design_sections_exist():
    headings = set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", (ROOT / "docs" / "design.md").read_text(), re.M))
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    cites = re.compile(r"design\.md\s+sections?\s+(\d+(?:\.\d+)?)(?:\s*-\s*(\d+))?")
    missing = []
    for name in tracked:
        path = ROOT / name
        if path.suffix not in (".py", ".md") or not path.exists():
            continue
        for match in cites.finditer(path.read_text()):
            for number in filter(None, match.groups()):
                if number not in headings:
                    missing.append(f"{name}: section {number}")
    assert headings and not missing, f"cited sections that docs/design.md does not have: {missing}"


@pytest.mark.parametrize("path, phrase, number, source", QUOTED, ids=[f"{q[0]}:{q[3]}" for q in QUOTED])
def test_quoted_number_equals_its_constant(path, phrase, number, source):
    assert phrase in (ROOT / path).read_text(), f"{path} no longer quotes {phrase!r}: update QUOTED"
    assert number == update_docs.constant_value(source), (
        f"{path} quotes {number!r} in {phrase!r}, but {source} = {update_docs.constant_value(source)!r}")


def test_ci_runs_the_readme_test_command():
    quick_start = README.read_text().split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```sh\n(.*?)\n```", quick_start, re.S)
    assert len(commands) == 2, f"the README's quick start has {len(commands)} commands, expected 2"
    ci_lines = (ROOT / ".ci" / "run").read_text().splitlines()
    assert commands[1] in ci_lines, f".ci/run does not run the README's test command {commands[1]!r}"
