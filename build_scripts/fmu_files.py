"""Where each FMU's code is: the tables of ``docs/fmus.md`` block ``fmu-files``, read from the sources.

Nothing here is typed by hand but the order of the columns.  For each FMU of the declaration
(:data:`hpdob_fmu.core.fmu_variables.FMU_NAMES`) the files are found from the code itself:

- the **PythonFMU slave** ``fmu_src/<Name>.py`` and the class of ``fmu_src/plumbing.py`` it derives from;
- the **Python maths**: the core modules the slave uses (its imports, and the core modules the
  methods of its base class in ``plumbing.py`` call), with the core modules they import in turn;
- the **declaration**: the core modules that declare the FMU's variables, defaults, bounds and
  records (``fmu_variables.py``, ``parameters.py``, ``fmu_records.py``);
- the **C glue** ``fmu_src/native/fmus/<Name>.c`` with the glue headers of that folder it includes;
- the **C model library**: the files of ``fmu_src/native/model_library/`` that define the
  ``hpdob_*`` functions the glue calls (and their headers).

The second table names every file of ``fmu_src/`` and of the core once, with the first sentence
of its docstring or leading comment: what it holds.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path
from typing import Dict, Iterable, List, Set

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from another directory
    sys.path.insert(0, str(ROOT))

from hpdob_fmu.core.fmu_variables import FMU_NAMES  # noqa: E402

FMU_SRC = ROOT / "fmu_src"
CORE = ROOT / "hpdob_fmu" / "core"
GLUE = FMU_SRC / "native" / "fmus"
LIBRARY = FMU_SRC / "native" / "model_library"
FMI_LAYER = FMU_SRC / "native" / "fmi"
DECLARATION = ("fmu_variables", "parameters", "fmu_records")
"""The core modules that declare an FMU (variables, defaults and bounds, records); the rest is maths."""
PLACEHOLDER = "_hpdob_bundle"  # the slaves' name for their bundle (hpdob_fmu.fmus.pythonfmu.PLACEHOLDER)


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


ABBREVIATIONS = ("eq", "Eq", "e.g", "i.e", "cf", "Fig", "Figs", "vs", "sec")
"""Words a full stop follows without ending the sentence."""


def first_sentence(text: str) -> str:
    """The first sentence of ``text`` (its first paragraph up to the first full stop), on one line."""
    paragraph = " ".join(text.strip().split("\n\n")[0].split())
    for match in re.finditer(r"\.(\s|$)", paragraph):
        words = paragraph[:match.start()].split()
        if not words or words[-1].lstrip("(") not in ABBREVIATIONS:
            return paragraph[:match.start() + 1]
    return paragraph


def summary(path: Path) -> str:
    """What ``path`` holds: the first sentence of a Python module's docstring, or of a C file's
    leading comment (a README: its first line of text)."""
    text = path.read_text()
    if path.suffix == ".py":
        return first_sentence(ast.get_docstring(ast.parse(text)) or "")
    if path.suffix in (".c", ".h"):
        match = re.match(r"\s*/\*(.*?)\*/", text, re.S)
        comment = re.sub(r"^\s*\* ?", "", match.group(1), flags=re.M) if match else ""
        return first_sentence(comment)
    lines = [line.strip("# ").strip() for line in text.splitlines() if line.strip()]
    return lines[0] if lines else ""


def _core_imports(tree: ast.Module, package: str) -> Set[str]:
    """Core modules imported by a module whose core is ``package`` (``.core``, ``_hpdob_bundle.core``, ``.``)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = ("." * node.level) + (node.module or "")
            if base == package:
                found |= {a.name for a in node.names}
            elif base.startswith(package + ".") if package != "." else base.startswith(".") and node.level == 1:
                found.add(base[len(package) + 1:] if package != "." else base[1:])
    return {m.split(".")[0] for m in found if (CORE / f"{m.split('.')[0]}.py").is_file()}


def _with_core_dependencies(modules: Iterable[str]) -> Set[str]:
    todo, seen = list(modules), set()
    while todo:
        module = todo.pop()
        if module in seen:
            continue
        seen.add(module)
        todo += _core_imports(ast.parse((CORE / f"{module}.py").read_text()), ".")
    return seen


def _classes(tree: ast.Module) -> Dict[str, ast.ClassDef]:
    return {node.name: node for node in tree.body if isinstance(node, ast.ClassDef)}


def slave_base(name: str) -> str:
    """The class of ``fmu_src/plumbing.py`` that the slave ``name`` derives from."""
    slave = _classes(ast.parse((FMU_SRC / f"{name}.py").read_text()))[name]
    return next(ast.unparse(b).split(".")[-1] for b in slave.bases)


def python_maths(name: str) -> List[str]:
    """The core modules that hold the maths of FMU ``name``'s PythonFMU slave."""
    slave_tree = ast.parse((FMU_SRC / f"{name}.py").read_text())
    used = _core_imports(slave_tree, f"{PLACEHOLDER}.core")
    plumbing = ast.parse((FMU_SRC / "plumbing.py").read_text())
    modules = _core_imports(plumbing, ".core")
    classes, base = _classes(plumbing), slave_base(name)
    while base in classes:  # the base and its bases in plumbing.py: the core modules their methods call
        used |= {n.value.id for n in ast.walk(classes[base])
                 if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id in modules}
        base = next((ast.unparse(b) for b in classes[base].bases), "")
    maths = _with_core_dependencies(used - set(DECLARATION)) - set(DECLARATION) - {"errors"}
    return sorted(maths)


def glue_files(name: str) -> List[Path]:
    """``fmus/<name>.c`` and the glue headers of its folder it includes."""
    files = [GLUE / f"{name}.c"]
    for include in re.findall(r'#include "([^"]+)"', files[0].read_text()):
        if (GLUE / include).is_file():
            files.append(GLUE / include)
    return files


def _definitions() -> Dict[str, Path]:
    """``hpdob_*`` function -> the model library's ``.c`` file that defines it."""
    defined = {}
    for path in sorted(LIBRARY.glob("*.c")):
        for function in re.findall(r"^[A-Za-z][\w \*]*?\b(hpdob_\w+)\(", path.read_text(), re.M):
            defined.setdefault(function, path)
    return defined


def library_files(name: str) -> List[Path]:
    """The model library's files (``.c`` and its ``.h``) that define what FMU ``name``'s glue calls."""
    defined = _definitions()
    called = {f for path in glue_files(name) for f in re.findall(r"\b(hpdob_\w+)\(", path.read_text())}
    todo, files = [defined[f] for f in called if f in defined], set()
    while todo:  # with the library's files those include, and the sources of those headers
        path = todo.pop()
        if path in files or not path.is_file():
            continue
        files.add(path)
        todo += [path.with_suffix(".h"), path.with_suffix(".c")]
        todo += [LIBRARY / h for h in re.findall(r'#include "([^"]+)"', path.read_text())]
    return sorted(files - {LIBRARY / "hpdob.h"})  # the umbrella header includes every file


def _cell(paths: Iterable[str]) -> str:
    return "<br>".join(f"`{p}`" for p in paths)


def fmu_files_block() -> str:
    """The two tables: the files of each FMU, then every file with what it holds."""
    rows = ["| FMU | Python maths (`hpdob_fmu/core/`) | PythonFMU slave | C glue (`fmu_src/native/fmus/`) | "
            "C model library (`fmu_src/native/model_library/`) |", "|---|---|---|---|---|"]
    for name in FMU_NAMES:
        rows.append(f"| {name} | {_cell(f'{m}.py' for m in python_maths(name))} | "
                    f"`fmu_src/{name}.py` (base `plumbing.{slave_base(name)}`) | "
                    f"{_cell(p.name for p in glue_files(name))} | {_cell(p.name for p in library_files(name))} |")
    every = ", ".join(f"`hpdob_fmu/core/{m}.py`" for m in DECLARATION)
    rows += ["", f"Every FMU also has its declaration (`FMUS[\"<Name>\"]` of {every}), the PythonFMU runtime of "
             "`fmu_src/` and the FMI layer of `fmu_src/native/fmi/`; at build time the native flavour generates "
             "`hpdob_variables.h` and `modelDescription.xml` from the declaration (`hpdob_fmu/fmus/native/`), and "
             "both flavours write the embedded results (`hpdob_fmu/fmus/embedded_results.py`).", "",
             "| file | what it holds |", "|---|---|"]
    files = sorted(CORE.glob("*.py")) + sorted(FMU_SRC.glob("*.py"))
    files += [p for folder in (GLUE, LIBRARY, FMI_LAYER) for p in sorted(folder.iterdir()) if p.is_file()]
    for path in files:
        if path.name != "__init__.py":
            rows.append(f"| `{_rel(path)}` | {summary(path).replace('|', chr(92) + '|')} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(fmu_files_block())
