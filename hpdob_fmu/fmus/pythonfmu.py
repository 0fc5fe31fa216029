"""Build the five FMI 2.0 Co-Simulation FMUs with PythonFMU 0.7.0, then finish what it cannot say.

``build_all(dest)`` builds every FMU of :data:`FMU_NAMES` into ``dest`` (``hpdob-fmu build --dest
DIR`` and ``build_scripts/build_fmus.py`` call it).  For each FMU:

1. **Bundle.** ``hpdob_fmu/core``, the FMU runtime (every ``fmu_src/*.py`` but the slaves:
   ``plumbing``, ``timing``, ``fmi_states``, ``pythonfmu_fixes``) and PythonFMU's runtime go into a private
   package ``_hpdob_fmu_<version>_<contenthash>_<Name>`` (content hash of everything bundled), and
   the slave ``fmu_src/<Name>.py`` becomes the module ``<package>_slave``, its placeholder imports
   ``_hpdob_bundle`` rewritten to the private name.  All PythonFMU FMUs of a process share one
   interpreter and one ``sys.modules``; with these names an FMU never picks up an installed or
   already imported ``hpdob_fmu`` or ``pythonfmu``, a bundle of another version, or another FMU's
   bundle (whose extraction folder an importer such as ``fmpy.simulate_fmu`` may already have
   deleted), and never shadows them.  Every bundled module is imported when the slave is, so later
   instances never need the files again.  The core imports only the standard library and itself,
   relatively.
2. **PythonFMU.** :meth:`pythonfmu.FmuBuilder.build_FMU` packs the bundle, its C++ wrapper binaries
   and ``documentation/index.html`` (generated from the declarations) and writes the variables.
3. **Post-processing** of ``modelDescription.xml`` from :mod:`hpdob_fmu.core.fmu_variables`: units
   (with ``UnitDefinitions``), ``min``/``max``, exact start values, output ``dependencies=""``,
   ``InitialUnknowns`` with their dependencies, ``DefaultExperiment``, capability flags and a
   deterministic GUID; PythonFMU's public copy ``resources/pythonfmu`` is dropped.
4. **Exit fix** of PythonFMU 0.7.0's Linux wrapper (:func:`patch_exit_bug`): the library cannot be
   unloaded (it has ``STB_GNU_UNIQUE`` symbols), so at process exit its ``__attribute__((destructor))``
   runs after the static ``std::shared_ptr<PyState>`` was destroyed and decrements freed memory; an
   importing process then aborts now and then at exit ("corrupted double-linked list", exit code 134;
   seen in one run of five of this test suite, shown by valgrind).  The destructor only repeats what
   the static destructor already did, so its first jump becomes a ``ret``.  Only the exact 0.7.0
   binary (SHA-256 checked) is patched; any other binary is left as it is.
5. **References**: the default experiment's input and result, computed by the core
   (:func:`.references.add_references`, the step every flavour shares).
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import html
import re
import shutil
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any, Iterable, Iterator, List, Mapping, Optional, Sequence, Tuple

from .. import __version__
from ..atomic import replaced_when_complete
from ..core import fmu_variables
from ..core.errors import UsageError
from .embedded_results import add_references

FMU_NAMES: Tuple[str, ...] = fmu_variables.FMU_NAMES
"""The one list of FMU names (declared in :mod:`hpdob_fmu.core.fmu_variables`)."""

ROOT = Path(__file__).resolve().parents[2]
CORE_DIR = Path(__file__).resolve().parents[1] / "core"


def _fmu_src_dir() -> Path:
    """The folder of the FMU sources: the package ``hpdob_fmu.fmu_src`` (``fmu_src/`` mapped into the
    package by ``setup.py``: the checkout's folder in an editable install, a copy in a wheel), or
    the checkout's ``fmu_src/`` when this package runs uninstalled from a source tree."""
    try:
        from .. import fmu_src
    except ImportError:
        return ROOT / "fmu_src"
    return Path(fmu_src.__file__).resolve().parent


FMU_SRC = _fmu_src_dir()
DEFAULT_DEST = Path("fmus")
PLACEHOLDER = "_hpdob_bundle"
_PLACEHOLDER_IMPORT = re.compile(rf"^(\s*(?:from|import)\s+){PLACEHOLDER}\b", re.MULTILINE)


def _pythonfmu_dir() -> Path:
    import pythonfmu

    return Path(pythonfmu.__file__).parent


def runtime_sources() -> List[Path]:
    """The FMU runtime bundled into every FMU: ``fmu_src/*.py`` but the slaves and ``__init__.py``."""
    return [p for p in sorted(FMU_SRC.glob("*.py")) if p.stem not in FMU_NAMES and p.name != "__init__.py"]


def _bundle_sources() -> List[Tuple[str, Path]]:
    """``(path inside the bundle, source file)`` of everything bundled, slaves excluded."""
    if not (CORE_DIR.is_dir() and (FMU_SRC / "plumbing.py").is_file()):
        raise UsageError(f"FMU sources not found (expected the core in {CORE_DIR} and the FMU runtime "
                         f"fmu_src/plumbing.py in {FMU_SRC})")
    files = [(f"core/{p.name}", p) for p in sorted(CORE_DIR.glob("*.py"))]
    files += [(p.name, p) for p in runtime_sources()]
    files += [(f"pythonfmu/{p.name}", p) for p in sorted(_pythonfmu_dir().glob("*.py"))]
    return files


def bundle_name(fmu: str, starts: Optional[Mapping[str, Any]] = None) -> str:
    """Private package of FMU ``fmu``: ``_hpdob_fmu_<version>_<sha256 of all bundled sources (and the
    build's start values)>[:12]_<fmu>``."""
    digest = hashlib.sha256()
    if starts:
        digest.update(start_values_source(fmu, starts).encode())
    slaves = [(f"{name}.py", FMU_SRC / f"{name}.py") for name in FMU_NAMES]
    for arcname, path in _bundle_sources() + slaves:
        digest.update(arcname.encode() + b"\0" + path.read_bytes() + b"\0")
    version = re.sub(r"\W", "_", __version__)
    return f"_hpdob_fmu_{version}_{digest.hexdigest()[:12]}_{fmu}"


def start_values_source(fmu: str, starts: Mapping[str, Any]) -> str:
    """The bundle's ``core/start_values.py`` for FMU ``fmu`` with the start values ``starts``."""
    body = ",\n".join(f"    {name!r}: {value!r}" for name, value in starts.items())
    return (f'"""Start values of this {fmu} (given to hpdob-fmu build --parameters)."""\n\n'
            f"STARTS: dict = {{{fmu!r}: {{\n{body},\n}}}}\n")


def build_all(dest: Path, names: Optional[Iterable[str]] = None,
              starts: Optional[Mapping[str, Mapping[str, Any]]] = None) -> List[Path]:
    """Build the FMUs ``names`` (default: all of :data:`FMU_NAMES`) into the folder ``dest``.

    ``starts`` (FMU name -> parameter -> value, checked by :func:`hpdob_fmu.core.ssv.bind`) replaces
    declared start values: in the model description, the slave's own defaults, the documentation
    and the embedded results.

    Returns the paths of the written ``<Name>.fmu`` files, in the order of ``names``.

    Raises
    ------
    UsageError
        If a name is not one of :data:`FMU_NAMES` or the sources are missing.
    """
    names = FMU_NAMES if names is None else tuple(names)
    unknown = [n for n in names if n not in fmu_variables.FMUS]
    if unknown:
        raise UsageError(f"unknown FMU name(s) {unknown}; expected some of {list(FMU_NAMES)}")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="hpdob_fmu_build_") as tmp:
        return [_build_one(name, Path(tmp) / name, dest, dict((starts or {}).get(name, {}))) for name in names]


def _stage_bundle(package: Path, bundle: str) -> None:
    for arcname, path in _bundle_sources():
        target = package / arcname
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
    (package / "__init__.py").write_text(
        f'"""Private bundle of hpdob-fmu {__version__} inside an FMU ({bundle}); see hpdob_fmu.fmus.pythonfmu."""\n'
    )


def slave_source(name: str, bundle: str) -> str:
    """The slave ``fmu_src/<name>.py`` with its placeholder imports bound to ``bundle``."""
    source = (FMU_SRC / f"{name}.py").read_text()
    rewritten, count = _PLACEHOLDER_IMPORT.subn(rf"\g<1>{bundle}", source)
    imported = {top for _, top in imported_modules(rewritten)}
    if count == 0 or not imported <= {bundle} | set(sys.stdlib_module_names):
        raise UsageError(f"fmu_src/{name}.py may import only the standard library and '{PLACEHOLDER}' "
                         f"(at line starts); after rewriting it imports {sorted(imported)}")
    return rewritten


def imported_modules(source: str) -> List[Tuple[int, str]]:
    """``(line, top-level package)`` of every absolute import in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name.split(".")[0]) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            found.append((node.lineno, (node.module or "").split(".")[0]))
    return found


@contextlib.contextmanager
def _build_time_imports(stage: Path, bundle: str) -> Iterator[None]:
    """Let PythonFMU import the staged slave, then leave ``sys.path`` and ``sys.modules`` as found.

    PythonFMU's builder requires the slave class to derive from the *installed* ``Fmi2Slave``, so
    while building ``<bundle>.pythonfmu`` is an alias of it (the FMU itself runs its own copy).  A
    loaded FMU of the same bundle (e.g. one built earlier in this process) is hidden meanwhile.
    """
    import pythonfmu
    import pythonfmu.enums  # noqa: F401  (the plumbing imports it)

    def ours(module_name: str) -> bool:
        return module_name in (bundle, f"{bundle}_slave") or module_name.startswith(bundle + ".")

    saved_path = list(sys.path)
    hidden = {name: module for name, module in sys.modules.items() if ours(name)}
    for name in hidden:
        del sys.modules[name]
    for name, module in list(sys.modules.items()):
        if name == "pythonfmu" or name.startswith("pythonfmu."):
            sys.modules[f"{bundle}.{name}"] = module
    sys.path.insert(0, str(stage))
    try:
        yield
    finally:
        sys.path[:] = saved_path
        for name in [name for name in sys.modules if ours(name)]:
            del sys.modules[name]
        sys.modules.update(hidden)


def _stage(name: str, work: Path, starts: Optional[Mapping[str, Any]] = None) -> Tuple[Path, str, Path]:
    """``(stage, bundle, slave script)``: FMU ``name``'s bundle and slave written below ``work``."""
    bundle = bundle_name(name, starts)
    stage = work / "stage"
    _stage_bundle(stage / bundle, bundle)
    if starts:
        (stage / bundle / "core" / "start_values.py").write_text(start_values_source(name, starts))
    script = stage / f"{bundle}_slave.py"
    script.write_text(slave_source(name, bundle))
    return stage, bundle, script


@contextlib.contextmanager
def staged_slave(name: str, work: Path) -> Iterator[type]:
    """The slave class of FMU ``name`` as its FMU runs it (the same private bundle of the core and
    the FMU runtime), imported in this process without building an FMU, e.g. to test the slave base.

    ``work`` is an empty folder for the staged files; on exit ``sys.path`` and ``sys.modules`` are
    as found.  While staged, the bundle's PythonFMU is the installed one (see
    :func:`_build_time_imports`).
    """
    import importlib

    stage, bundle, _ = _stage(name, Path(work))
    with _build_time_imports(stage, bundle):
        yield getattr(importlib.import_module(f"{bundle}_slave"), name)


def _build_one(name: str, work: Path, dest: Path, starts: Mapping[str, Any]) -> Path:
    from pythonfmu import FmuBuilder

    declaration = fmu_variables.with_start_values(fmu_variables.FMUS[name], starts)
    stage, bundle, script = _stage(name, work, starts)
    docs = work / "docs"
    docs.mkdir()
    (docs / "index.html").write_text(documentation_html(declaration), encoding="utf-8")
    with _build_time_imports(stage, bundle):
        raw = FmuBuilder.build_FMU(
            script, dest=work / "raw", project_files=[stage / bundle], documentation_folder=docs,
            canHandleVariableCommunicationStepSize=not declaration.fixed_step,
            canGetAndSetFMUstate=True, canSerializeFMUstate=True,
        )
    target = dest / f"{name}.fmu"
    with replaced_when_complete(target) as partial, zipfile.ZipFile(raw) as source, \
            zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as out:
        for info in source.infolist():
            if info.filename.startswith("resources/pythonfmu/"):
                continue  # the public copy; the bundle carries its own
            data = source.read(info)
            if info.filename == "modelDescription.xml":
                data = model_description(data, declaration, bundle)
            elif info.filename.startswith("binaries/linux64/"):
                data = patch_exit_bug(data)
            out.writestr(info.filename, data)
        add_references(out, name, starts)
    return target


_PYTHONFMU_LINUX_SHA256 = "4be156a552c16f30eb4395805c59855d8d4086056d0f165442565f6c5fbac0c9"
_EXIT_HOOK_OFFSET = 0x16F30  # onLibraryUnload(): endbr64; jmp finalizePythonInterpreter@plt
_EXIT_HOOK_ORIGINAL = bytes.fromhex("f30f1efae937dcffff")
_EXIT_HOOK_PATCHED = bytes.fromhex("f30f1efac30f1f4000")  # endbr64; ret; nopl 0x0(%rax)


def patch_exit_bug(binary: bytes) -> bytes:
    """PythonFMU 0.7.0's ``libpythonfmu-export.so`` with its use-after-free at exit removed (step 4).

    Returns ``binary`` unchanged unless it is exactly the 0.7.0 Linux wrapper.
    """
    if hashlib.sha256(binary).hexdigest() != _PYTHONFMU_LINUX_SHA256:
        return binary
    end = _EXIT_HOOK_OFFSET + len(_EXIT_HOOK_ORIGINAL)
    assert binary[_EXIT_HOOK_OFFSET:end] == _EXIT_HOOK_ORIGINAL
    return binary[:_EXIT_HOOK_OFFSET] + _EXIT_HOOK_PATCHED + binary[end:]


def model_description(xml: bytes, declaration: fmu_variables.FmuDeclaration, bundle: str) -> bytes:
    """Complete PythonFMU's ``modelDescription.xml`` from the declaration (module docstring, 3.)."""
    root = ET.fromstring(xml)
    root.set("description", declaration.description)
    root.set("version", __version__)
    root.set("author", "hpdob-fmu")
    root.set("guid", "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"hpdob-fmu/{bundle}/{declaration.name}"))
    cosim = root.find("CoSimulation")
    cosim.set("canHandleVariableCommunicationStepSize", str(not declaration.fixed_step).lower())
    for flag in ("canGetAndSetFMUstate", "canSerializeFMUstate"):
        cosim.set(flag, "true")
    cosim.set("canBeInstantiatedOnlyOncePerProcess", "false")

    for tag in ("UnitDefinitions", "DefaultExperiment"):
        for element in root.findall(tag):
            root.remove(element)
    units = ET.Element("UnitDefinitions")
    for unit in sorted({v.unit for v in declaration.variables if v.unit}):
        ET.SubElement(ET.SubElement(units, "Unit", name=unit), "BaseUnit",
                      {base: str(exponent) for base, exponent in fmu_variables.UNITS[unit].items()})
    root.insert(list(root).index(cosim) + 1, units)
    variables_node = root.find("ModelVariables")
    experiment = ET.Element("DefaultExperiment", startTime="0", stopTime=repr(declaration.stop_time),
                            stepSize=repr(declaration.step_size))
    root.insert(list(root).index(variables_node), experiment)

    scalars = variables_node.findall("ScalarVariable")
    names = [s.get("name") for s in scalars]
    if names != [v.name for v in declaration.variables]:
        raise UsageError(f"{declaration.name}: PythonFMU wrote variables {names}, declared differently")
    index = {name: i + 1 for i, name in enumerate(names)}
    for scalar, v in zip(scalars, declaration.variables):
        typed = scalar[0]
        if v.unit:
            typed.set("unit", v.unit)
        if v.causality != "output" and v.type == "Real":
            typed.set("start", repr(float(v.start)))
        for attribute, bound in (("min", v.low), ("max", v.high)):
            if bound is not None:
                typed.set(attribute, repr(float(bound)) if v.type == "Real" else str(int(bound)))

    structure = root.find("ModelStructure")
    structure.clear()
    outputs = [v for v in declaration.variables if v.causality == "output"]
    outputs_node = ET.SubElement(structure, "Outputs")
    initial_node = ET.SubElement(structure, "InitialUnknowns")
    for v in outputs:  # no output depends on an input within a communication point
        ET.SubElement(outputs_node, "Unknown", index=str(index[v.name]), dependencies="")
        knowns = " ".join(str(i) for i in sorted(index[name] for name in v.initial_dependencies))
        ET.SubElement(initial_node, "Unknown", index=str(index[v.name]), dependencies=knowns)
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode").encode() + b"\n"


def runtime_constant(name: str):
    """The literal assigned to module-level ``name`` in the FMU runtime's sources (``fmu_src/``;
    the tolerances are in ``fmu_src/timing.py``).

    Read from the source (exactly one assignment must exist) rather than imported, so that it works
    from an uninstalled checkout too; the documentation quotes the value the FMUs use, not a copy.
    """
    found = []
    for path in sorted(FMU_SRC.rglob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                if any(isinstance(t, ast.Name) and t.id == name for t in targets):
                    found.append(node.value)
    if len(found) != 1:
        raise LookupError(f"{name} is assigned {len(found)} times under fmu_src/, expected once")
    return ast.literal_eval(found[0])


def _timing(fixed_step: bool) -> str:
    if not fixed_step:
        return "Continuous: any positive communication step, contiguous in time; outputs change only in doStep."
    return ("Fixed-step discrete: one doStep is one sample; the communication step must be Ts (within "
            f"a relative {runtime_constant('STEP_RTOL'):g}) and the communication points t_start + k Ts, "
            "k = 0, 1, 2, ... in order (with fmpy: <code>--output-interval Ts</code>; a bare "
            "<code>fmpy simulate</code> runs at Ts). Outputs change only in doStep.")


def documentation_html(declaration: fmu_variables.FmuDeclaration) -> str:
    """``documentation/index.html``: summary, variables table, equations, timing and errors."""
    esc = html.escape
    rows = "\n".join(
        f"<tr><td><code>{esc(v.name)}</code></td><td>{v.causality}</td><td>{v.type}</td>"
        f"<td>{'' if v.causality == 'output' else esc(str(v.start))}</td><td>{esc(v.unit)}</td>"
        f"<td>{esc(fmu_variables.bound_text(v))}</td><td>{esc(v.description)}</td></tr>"
        for v in declaration.variables
    )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(declaration.name)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:auto}}td,th{{border:1px solid #ccc;padding:2px 6px}}
table{{border-collapse:collapse}}</style></head><body>
<h1>{esc(declaration.name)}</h1>
<p>{esc(declaration.description)}. hpdob-fmu {esc(__version__)}, FMI 2.0 Co-Simulation built with
PythonFMU; runs on any Python 3 interpreter with the standard library only.</p>
<h2>Variables</h2>
<table><tr><th>name</th><th>causality</th><th>type</th><th>start</th><th>unit</th><th>bounds</th>
<th>description</th></tr>
{rows}
</table>
<h2>Equations</h2>
<pre>{esc(declaration.equations)}</pre>
<h2>Timing and errors</h2>
<p>{_timing(declaration.fixed_step)}</p>
<p>Parameters are checked at fmi2ExitInitializationMode; a violation returns fmi2Fatal (PythonFMU maps
every Python exception to it) with a message naming the parameter, its value and the bound. A refused
doStep (wrong step, skipped or repeated sample, NaN/Inf input) returns fmi2Discard, leaves the state
unchanged and logs the reason with status fmi2Error. PythonFMU forwards log messages only with debug
logging on (<code>fmpy simulate --debug-logging</code>); they also go to the Python logger
<code>hpdob_fmu.fmu</code>.</p>
<p>FMU state (get/set/serialize) covers every variable and all internal state; fmi2Reset is supported;
instances in one process are independent.</p>
</body></html>
"""


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m hpdob_fmu.fmus.pythonfmu [--dest DIR] [NAME ...]``: build and print the FMU paths."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m hpdob_fmu.fmus.pythonfmu", description=__doc__.split("\n")[0])
    parser.add_argument("--dest", type=Path, default=DEFAULT_DEST, help=f"output folder (default: {DEFAULT_DEST}/)")
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"FMUs to build (default: all of {', '.join(FMU_NAMES)})")
    args = parser.parse_args(argv)
    try:
        paths = build_all(args.dest, args.names or None)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    for path in paths:
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
