"""Cross-compiled binaries (zig): every native FMU carries x86_64 Windows and x86_64/aarch64 macOS
binaries (FMI 3.0 also aarch64 Linux) in the folders of its FMI version, each of the right format and
architecture, exporting every function of the standard (the names parsed from fmpy's headers) and no other fmi* name.
Linux binaries are checked by running them (test_c_host.py), Windows ones under wine
(test_wine_win64.py)."""

from __future__ import annotations

import lief
import pytest

from conftest import zig_available
from host_helpers import standard_functions
from hpdob_fmu.core.fmu_variables import FMU_NAMES

lief.logging.disable()  # its Mach-O reader reports an optional command it does not find, harmlessly

pytestmark = pytest.mark.skipif(not zig_available(), reason="cross-compiling needs zig: pip install ziglang "
                                                            "(part of the test extra)")

FORMATS = {".dll": lief.Binary.FORMATS.PE, ".dylib": lief.Binary.FORMATS.MACHO, ".so": lief.Binary.FORMATS.ELF}
FOLDERS = {
    # FMI version -> binaries/<folder> -> (suffix, architecture as LIEF names it)
    2: {"linux64": (".so", "X86_64"), "win64": (".dll", "AMD64"), "darwin64": (".dylib", "X86_64")},
    3: {"x86_64-linux": (".so", "X86_64"), "x86_64-windows": (".dll", "AMD64"),
        "x86_64-darwin": (".dylib", "X86_64"), "aarch64-darwin": (".dylib", "ARM64"),
        "aarch64-linux": (".so", "AARCH64")},
}
CASES = [pytest.param(name, version, folder, id=f"{name}-fmi{version}-{folder}")
         for version in (2, 3) for folder in FOLDERS[version] for name in FMU_NAMES]


def _architecture(binary) -> str:
    header = binary.header
    value = getattr(header, "machine_type", None) or getattr(header, "machine", None) or header.cpu_type
    return str(value).rsplit(".", 1)[-1]


@pytest.mark.parametrize("fmi_version", (2, 3))
def test_binary_folders_are_the_standards(fmi_version, unpacked_native):
    """Exactly the folders of the table (FMI 2.0: no arm64 macOS binary; the standard names none)."""
    for name in FMU_NAMES:
        folders = sorted(p.name for p in (unpacked_native(name, fmi_version) / "binaries").iterdir())
        assert folders == sorted(FOLDERS[fmi_version]), name
        for folder, (suffix, _) in FOLDERS[fmi_version].items():
            files = sorted(p.name for p in (unpacked_native(name, fmi_version) / "binaries" / folder).iterdir())
            assert files == [f"{name}{suffix}"], f"{name} {folder}: {files}"


@pytest.mark.parametrize("name, fmi_version, folder", CASES)
def test_exports_every_function_of_the_standard(name, fmi_version, folder, unpacked_native):
    suffix, architecture = FOLDERS[fmi_version][folder]
    path = unpacked_native(name, fmi_version) / "binaries" / folder / f"{name}{suffix}"
    binary = lief.parse(str(path))
    assert binary is not None and binary.format == FORMATS[suffix], path.name
    assert _architecture(binary) == architecture
    exported = {f.name for f in binary.exported_functions}
    if suffix == ".dylib":  # Mach-O C symbols carry a leading underscore
        exported = {n[1:] for n in exported if n.startswith("_")}
    standard = set(standard_functions(fmi_version))
    assert len(standard) > 40
    assert sorted(standard - exported) == [], "missing exports"
    prefix = f"fmi{fmi_version}"
    assert sorted(n for n in exported if n.startswith(prefix) and n not in standard) == [], "unknown fmi* exports"


@pytest.mark.parametrize("fmi_version", (2, 3))
def test_no_build_path_leaks_into_macos_binaries(fmi_version, unpacked_native):
    """The install name of a dylib is its file name under @rpath, not the temporary build path."""
    for folder, (suffix, _) in FOLDERS[fmi_version].items():
        if suffix != ".dylib":
            continue
        path = unpacked_native("ServoPlant", fmi_version) / "binaries" / folder / f"ServoPlant{suffix}"
        binary = lief.parse(str(path))  # kept alive: its library objects point into it
        names = [library.name for library in binary.libraries]
        assert names[0] == "@rpath/ServoPlant.dylib", names
