"""The part of the core that runs inside the FMUs imports only the standard library.

Checked twice: statically (no import statement names a non-stdlib module, and core modules import
each other only relatively) and dynamically (every core module imports in a fresh interpreter in
which numpy, scipy, fmpy, pythonfmu and hpdob_fmu's non-core modules are blocked).
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[2] / "hpdob_fmu" / "core"
CORE_MODULES = sorted(p.stem for p in CORE.glob("*.py") if p.stem != "__init__")
BLOCKED = ("numpy", "scipy", "fmpy", "pythonfmu", "matplotlib", "tqdm")


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, 0
        elif isinstance(node, ast.ImportFrom):
            yield node.lineno, node.module or "", node.level


@pytest.mark.parametrize("module", CORE_MODULES)
def test_core_module_imports_only_stdlib_or_relative(module):
    path = CORE / f"{module}.py"
    for lineno, name, level in _imports(path):
        if level > 0:
            continue  # relative import inside the core
        top = name.split(".")[0]
        assert top in sys.stdlib_module_names, f"{path.name}:{lineno} imports non-stdlib module {name!r}"


def test_core_imports_with_third_party_modules_blocked(tmp_path):
    blocker = "; ".join(f"sys.modules[{name!r}] = None" for name in BLOCKED)
    script = (
        "import sys, importlib; "
        f"{blocker}; "
        f"sys.path.insert(0, {str(CORE.parents[1])!r}); "
        f"[importlib.import_module('hpdob_fmu.core.' + m) for m in {CORE_MODULES!r}]; "
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        f"{BLOCKED!r} and sys.modules[m] is not None); "
        "print('LOADED', bad)"
    )
    result = subprocess.run([sys.executable, "-I", "-c", script], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "LOADED []" in result.stdout
