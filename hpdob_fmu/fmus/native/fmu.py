"""Assemble the native FMUs: ``hpdob-fmu build --dest DIR --native [--fmi-version 3] [--cc CC]``.

For each FMU of :data:`~hpdob_fmu.core.fmu_variables.FMU_NAMES`:

1. **Sources.** The model library ``fmu_src/native/model_library``, the instance core and the FMI layer of
   the version (``fmu_src/native/fmi``), the glue ``fmu_src/native/fmus/<Name>.c``, and the
   generated ``hpdob_timing.h``, ``hpdob_variables.h`` and ``<Name>_fmu.c`` (:mod:`.codegen`) are
   staged in one flat folder; they are also the FMU's ``sources/``.  ``<Name>_fmu.c`` includes the
   other C files: it is the one file compiled, and the one the model description lists.
2. **Binaries.** :func:`.toolchain.compile_binary` for each target triple (default: this machine's;
   zig cross-compiles the others), against fmpy's headers, into ``binaries/<platform>/``.
3. **Description.** ``modelDescription.xml`` (:mod:`.model_description`), FMI 3.0 also
   ``sources/buildDescription.xml``; ``documentation/index.html`` (:mod:`..documentation`, from the
   declaration and the timing constants) with the native flavour's paragraphs.
4. **References**: ``extra/org.fmi-standard.fmi-ls-ref/`` (:func:`..embedded_results.add_embedded_results`,
   the step every flavour shares).
"""

from __future__ import annotations

import html
import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Iterable, List, Mapping, Optional, Sequence

from ... import __version__
from ..documentation import page as documentation_page
from ..embedded_results import add_embedded_results
from ..runtime import FMU_SRC
from ...core import fmu_variables
from ...core.errors import UsageError
from . import codegen
from . import model_description
from ... import toolchain

NATIVE_SRC = FMU_SRC / "native"
MODEL_LIBRARY_DIR = NATIVE_SRC / "model_library"
FMI_DIR = NATIVE_SRC / "fmi"
FMU_GLUE_DIR = NATIVE_SRC / "fmus"
FMI_VERSIONS = (2, 3)


def source_files(name: str, fmi_version: int) -> List[Path]:
    """The repository's C sources and headers that go into FMU ``name`` (generated headers excluded)."""
    if fmi_version not in FMI_VERSIONS:
        raise UsageError(f"--fmi-version must be one of {FMI_VERSIONS}, not {fmi_version!r}")
    glue = FMU_GLUE_DIR / f"{name}.c"
    if not glue.is_file():
        raise UsageError(f"no native glue {glue.relative_to(FMU_SRC)} for FMU {name!r}")
    files = sorted(MODEL_LIBRARY_DIR.glob("*.[ch]"))
    files += [FMI_DIR / "hpdob_instance.h", FMI_DIR / "hpdob_instance.c", FMI_DIR / "hpdob_model_exchange.c",
              FMI_DIR / f"hpdob_fmi{fmi_version}.c"]
    files += sorted(FMU_GLUE_DIR.glob("*.h")) + [glue]
    return files


def unit_order(name: str, fmi_version: int) -> List[str]:
    """The C files that FMU ``name``'s entry file includes, in order: the model library, the instance
    core, the glue (which defines ``hpdob_model``), the FMI layer."""
    c_files = [p.name for p in source_files(name, fmi_version) if p.suffix == ".c"]
    layer, glue = f"hpdob_fmi{fmi_version}.c", f"{name}.c"
    return [c for c in c_files if c not in (layer, glue)] + [glue, layer]


def stage_sources(name: str, fmi_version: int, folder: Path, clocked: bool = False,
                  declaration: Optional[fmu_variables.FmuDeclaration] = None) -> str:
    """Copy and generate the sources of FMU ``name`` into ``folder``; return its instantiation token.
    ``clocked``: the FMI 3.0 variant with Event Mode and an input clock (observers and controller);
    ``declaration``: the FMU's declaration with the build's start values (default: the declared ones)."""
    declaration = declaration or fmu_variables.FMUS[name]
    folder.mkdir(parents=True, exist_ok=True)
    files = source_files(name, fmi_version)
    for path in files:
        shutil.copyfile(path, folder / path.name)
    (folder / "hpdob_timing.h").write_text(codegen.timing_header())
    entry = folder / codegen.entry_name(name)
    entry.write_text(codegen.entry_source(name, fmi_version, unit_order(name, fmi_version)))
    token = codegen.instantiation_token(declaration, [folder / p.name for p in files]
                                        + [folder / "hpdob_timing.h", entry], clocked)
    (folder / "hpdob_variables.h").write_text(codegen.variables_header(declaration, token, clocked))
    return token


_NATIVE_INTRO = ("<p>{summary}. hpdob-fmu {version}, FMI {fmi} Co-Simulation, native: C99 compiled into the "
                 "binary (no Python, no execution tool); the C sources are in <code>sources/</code>.</p>")
_NATIVE_ERRORS = (
    "<p>Parameters are checked at ExitInitializationMode; a violation returns Error (fmi{v}Error) with a "
    "message naming the parameter, its value and the bound (category logStatusError, logged even with "
    "debug logging off). A refused doStep (wrong step size, skipped or repeated sample, past the stop time, "
    "NaN/Inf input or result) returns Error with the reason in the log and leaves the instance as the last "
    "good step left it; a call the FMI state machine forbids, or a bad argument, returns Error too. After an "
    "Error, Reset or a stored FMU state recovers the instance. Discard and Fatal are never returned for a "
    "refusal; the FMU never terminates the simulation by itself.</p>")


_CLOCKED_INTRO = (
    " Clocked: Event Mode and one periodic input clock <code>tick</code> of constant interval Ts (the default; "
    "another Ts is refused at ExitInitializationMode). At t_k = t_start + k Ts the importer sets the inputs in "
    "Event Mode, activates tick, gets the outputs of sample k (those of the unclocked FMU after its doStep from "
    "t_k), calls fmi3UpdateDiscreteStates and fmi3EnterStepMode; fmi3DoStep only advances time, up to the next "
    "tick. Also Scheduled Execution: fmi3ActivateModelPartition(tick, t_k). The protocol is in the sources' "
    "repository, fmu_src/native/fmi/README.md.</p>")


_MODEL_EXCHANGE_INTRO = (
    " Also Model Exchange (one binary): the observers and the controller take sample k at the time event t_k = "
    "t_start + k Ts (the outputs after that event are those after the Co-Simulation doStep from t_k); the plant has "
    "the continuous states q_true, qd_true and time events at the sensor's samples (sensor_period) and at "
    "step_time. Enter Event Mode at every nextEventTime the FMU reports. The protocol is in the sources' "
    "repository, fmu_src/native/fmi/README.md.</p>")


def documentation(declaration: fmu_variables.FmuDeclaration, fmi_version: int, clocked: bool = False) -> str:
    """``documentation/index.html`` (:mod:`..documentation`) with the native flavour's intro and errors."""
    intro = _NATIVE_INTRO.format(summary=html.escape(declaration.description), version=html.escape(__version__),
                                 fmi=f"{fmi_version}.0")
    if clocked:
        intro = intro[:-len("</p>")] + _CLOCKED_INTRO
    else:
        intro = intro[:-len("</p>")] + _MODEL_EXCHANGE_INTRO
    native = declaration._replace(variables=fmu_variables.native_variables(declaration), model_exchange=())
    return documentation_page(native, intro, _NATIVE_ERRORS.format(v=fmi_version))


def _build_one(name: str, fmi_version: int, work: Path, dest: Path, cc: Optional[str],
               targets: Sequence[str], clocked: bool = False, starts: Optional[Mapping[str, Any]] = None) -> Path:
    declaration = fmu_variables.with_start_values(fmu_variables.FMUS[name], dict(starts or {}))
    sources = work / "sources"
    token = stage_sources(name, fmi_version, sources, clocked, declaration)
    c_files = [codegen.entry_name(name)]  # the one file to compile; it includes the others
    binaries = []
    for target in targets:
        spec = toolchain.TARGETS[target]
        platform_folder = spec.fmi2_platform if fmi_version == 2 else spec.fmi3_platform
        if platform_folder is None:
            raise UsageError(f"FMI {fmi_version}.0 has no platform folder for target {target}")
        binary = work / "binaries" / platform_folder / f"{name}{spec.suffix}"
        toolchain.compile_binary([sources / f for f in c_files], target, binary, cc=cc, include_dirs=[sources])
        binaries.append(binary)
    if fmi_version == 2:
        description = model_description.fmi2(declaration, token, c_files)
    else:
        description = model_description.fmi3(declaration, token, clocked)
        (sources / "buildDescription.xml").write_bytes(model_description.fmi3_build_description(declaration, c_files))
    out = Path(dest) / f"{name}.fmu"
    partial = Path(dest) / f".{name}.fmu.partial"
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as fmu:
        fmu.writestr("modelDescription.xml", description)
        for binary in binaries:
            fmu.write(binary, binary.relative_to(work).as_posix())
        for path in sorted(sources.iterdir()):
            fmu.write(path, f"sources/{path.name}")
        fmu.writestr("documentation/index.html", documentation(declaration, fmi_version, clocked))
        add_embedded_results(fmu, name, starts)
    os.replace(partial, out)
    return out


def build_native(dest: Path, names: Optional[Iterable[str]] = None, fmi_version: int = 2,
                 cc: Optional[str] = None, targets: Optional[Sequence[str]] = None,
                 clocked: bool = False, starts: Optional[Mapping[str, Mapping[str, Any]]] = None) -> List[Path]:
    """Build the native FMUs ``names`` (default: all) for FMI ``fmi_version`` into ``dest``.

    ``starts`` (FMU name -> parameter -> value) replaces declared start values everywhere: the
    generated C variable table (the binary's own defaults), the model description, the
    documentation and the embedded results.

    ``cc``: see :func:`.toolchain.find_cc`; ``targets``: triples of :data:`.toolchain.TARGETS` whose
    binaries go into each FMU (default: this machine's); ``clocked`` (FMI 3.0 only): the observers
    and the controller with Event Mode and the input clock ``tick``
    (:data:`.model_description.CLOCKED_FMUS`), the ServoPlant unclocked as always.  Returns the FMU
    paths in the order of ``names``.
    """
    names = fmu_variables.fmu_names(names)
    if fmi_version not in FMI_VERSIONS:
        raise UsageError(f"--fmi-version must be one of {FMI_VERSIONS}, not {fmi_version!r}")
    if clocked and fmi_version != 3:
        raise UsageError(f"--clocked needs --fmi-version 3 (FMI {fmi_version}.0 has no clocks)")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="hpdob_fmu_native_") as tmp:
        targets = tuple(targets or (toolchain.host_target(),))
        return [_build_one(name, fmi_version, Path(tmp) / name, dest, cc, targets,
                           clocked and name in model_description.CLOCKED_FMUS, (starts or {}).get(name))
                for name in names]
