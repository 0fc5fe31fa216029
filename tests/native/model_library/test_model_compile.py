"""Every model file compiles warning-free (-Werror) as C99 under gcc and under zig cc (clang)."""

from __future__ import annotations

import subprocess

import pytest

from . import model_lib as cm

SOURCES = cm.model_sources()


def compilers() -> list:
    cc = cm.system_cc()
    return [pytest.param([cc] if cc else None, id="system-cc"), pytest.param(cm.zig_cc(), id="zig-cc")]


def test_the_library_has_its_sources():
    assert {p.stem for p in SOURCES} >= {"hpdob_discretization", "hpdob_observers", "hpdob_plant",
                                          "hpdob_controller", "hpdob_sampled_plant", "hpdob_random",
                                          "hpdob_errors"}


@pytest.mark.parametrize("cc", compilers())
@pytest.mark.parametrize("source", SOURCES, ids=lambda p: p.name)
def test_model_file_compiles_without_warnings(cc, source, tmp_path):
    if cc is None:
        pytest.skip("compiler not available (system cc not on PATH, or the ziglang package not installed)")
    cmd = [*cc, *cm.CFLAGS, "-c", str(source), "-o", str(tmp_path / "out.o")]
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0 and result.stderr == "", result.stderr


@pytest.mark.parametrize("cc", compilers())
def test_each_header_compiles_alone(cc, tmp_path):
    """Each header is self-contained: it compiles as the only include of a translation unit."""
    if cc is None:
        pytest.skip("compiler not available (system cc not on PATH, or the ziglang package not installed)")
    for header in sorted(cm.MODEL_LIBRARY_DIR.glob("*.h")):
        unit = tmp_path / f"{header.stem}_alone.c"
        unit.write_text(f'#include "{header.name}"\nint hpdob_header_check(void);\nint hpdob_header_check(void) {{ return 0; }}\n')
        cmd = [*cc, *cm.CFLAGS, "-I", str(cm.MODEL_LIBRARY_DIR), "-c", str(unit), "-o", str(tmp_path / "out.o")]
        result = subprocess.run(cmd, capture_output=True, text=True)
        assert result.returncode == 0 and result.stderr == "", (header.name, result.stderr)
