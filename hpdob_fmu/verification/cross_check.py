"""``hpdob-fmu cross-check --dest DIR``: the FMUs as an FMI cross-check submission.

The layout and files of the FMI cross-check repository's rules (FMI-CROSS-CHECK-RULES.md,
version 4.1, sections 9.1.4, 9.1.5 and appendix B), per FMU and platform::

    fmus/<FMI version>/cs/<platform>/hpdob-fmu/<version>/<Model>/
        <Model>.fmu  <Model>_in.csv  <Model>_ref.csv  <Model>_ref.opt  ReadMe.md

``<platform>`` is each folder of the FMU's ``binaries/`` that the rules name (``linux64``,
``win64``, ``darwin64``, ...).  ``_in.csv`` and ``_ref.csv`` are the FMU's embedded input and
result (:mod:`hpdob_fmu.fmus.embedded_results`: produced by the core, quoted header, ``time`` first and
monotonic, variable names of the model description), the result limited to the first
:data:`MAX_REFERENCE_VARIABLES` outputs; ``_ref.opt`` gives the ``DefaultExperiment``.  The
rules list FMI 1.0 and 2.0 only, so FMI 3.0 FMUs are refused; every file must stay under 1 MB.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path
from typing import List

from .. import __version__
from ..core.errors import SystemDefinitionError
from ..core.fmu_variables import FMU_NAMES, FMUS
from ..cosim.system import model_description
from ..fmus.embedded_results import INPUT_CONFIGURATION, read_embedded_results
from ..fmus.flavours import detect

TOOL = "hpdob-fmu"
FMI_TYPE = "cs"
PLATFORMS = ("c-code", "darwin64", "linux32", "linux64", "win32", "win64")
FMI_VERSIONS = ("1.0", "2.0")
MAX_REFERENCE_VARIABLES = 10
MAX_FILE_BYTES = 1_000_000
REL_TOL = 1e-4  # the rules require RelTol; a fixed-step FMU has no solver tolerance (the template's value)


def _platforms(fmu: Path) -> List[str]:
    with zipfile.ZipFile(fmu) as archive:
        found = {name.split("/")[1] for name in archive.namelist() if name.startswith("binaries/") and name.count("/") >= 2}
    return [p for p in PLATFORMS if p in found]


def _limited(csv_text: str) -> str:
    """The CSV with ``time`` and at most :data:`MAX_REFERENCE_VARIABLES` variables."""
    keep = MAX_REFERENCE_VARIABLES + 1
    return "".join(",".join(line.split(",")[:keep]) + "\n" for line in csv_text.splitlines())


def readme(name: str, fmi_version: str, platform: str, flavour: str) -> str:
    """``ReadMe.md`` of one model folder."""
    declaration = FMUS[name]
    return f"""# {name}

{declaration.description}.

- Exporting tool: {TOOL} {__version__} ({flavour} flavour), FMI {fmi_version} Co-Simulation, platform {platform}.
- `{name}_in.csv`: the input signals of the default experiment, from the closed loop of the paper's
  configuration `{INPUT_CONFIGURATION}` (plant, PD controller, second-order HPDOb) computed by {TOOL}'s core.
- `{name}_ref.csv`: the outputs of the default experiment computed by {TOOL}'s core (not by the FMU),
  with the inputs set before each communication step from `t_k` to `t_k + StepSize`.
- `{name}_ref.opt`: the FMU's DefaultExperiment; RelTol is not used by this fixed-step FMU.

The FMU carries the same files in `extra/org.fmi-standard.fmi-ls-ref/`; `hpdob-fmu check {name}.fmu`
runs it on them in fmpy (and libcosim or ecos with `--importer`). The FMI Compliance Checker was not run.
"""


def check_fmus(fmu_dir: Path) -> str:
    """The flavour of the five FMUs in ``fmu_dir``, each checked to be the model its file is named after
    (a renamed FMU would go under the wrong model's folder)."""
    fmu_dir = Path(fmu_dir)
    flavour = detect(fmu_dir)
    for name in FMU_NAMES:
        model = model_description(fmu_dir / f"{name}.fmu").modelName
        if model != name:
            raise SystemDefinitionError(f"{fmu_dir / f'{name}.fmu'}: its model is {model!r}, not {name!r}: "
                                        "a renamed FMU cannot be bundled under another model's folder")
    return flavour


def write_bundle(fmu_dir: Path, dest: Path) -> List[Path]:
    """Write the cross-check folders of the five FMUs in ``fmu_dir`` below ``dest``; the model folders."""
    fmu_dir, dest = Path(fmu_dir), Path(dest)
    flavour = check_fmus(fmu_dir)  # before anything is written
    written = []
    for name in FMU_NAMES:
        fmu = fmu_dir / f"{name}.fmu"
        md = model_description(fmu)
        version = str(md.fmiVersion)
        if version not in FMI_VERSIONS:
            raise SystemDefinitionError(f"{fmu}: FMI {version}: the FMI cross-check rules list FMI versions "
                                        f"{', '.join(FMI_VERSIONS)} only (use an FMI 2.0 flavour)")
        refs = read_embedded_results(fmu)
        with zipfile.ZipFile(fmu) as archive:
            texts = {role: archive.read(path).decode() for role, path in refs.files.items()}
        experiment = md.defaultExperiment
        options = (f"StartTime, {float(experiment.startTime or 0.0)!r}\nStopTime, {float(experiment.stopTime)!r}\n"
                   f"StepSize, {float(experiment.stepSize)!r}\nRelTol, {REL_TOL!r}\n")
        platforms = _platforms(fmu)
        if not platforms:
            raise SystemDefinitionError(f"{fmu}: no binaries for a platform the rules name ({', '.join(PLATFORMS)})")
        for platform in platforms:
            folder = dest / "fmus" / version / FMI_TYPE / platform / TOOL / __version__ / name
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(fmu, folder / f"{name}.fmu")
            files = {f"{name}_ref.csv": _limited(texts["result"]), f"{name}_ref.opt": options,
                     "ReadMe.md": readme(name, version, platform, flavour)}
            if "input" in texts:
                files[f"{name}_in.csv"] = texts["input"]
            for file_name, text in files.items():
                if len(text.encode()) >= MAX_FILE_BYTES:
                    raise SystemDefinitionError(f"{folder / file_name}: {len(text.encode())} bytes, the rules allow "
                                                f"at most {MAX_FILE_BYTES} (1 MB)")
                (folder / file_name).write_text(text)
            written.append(folder)
    return written
