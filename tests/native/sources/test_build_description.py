"""The FMI 3.0 build description is complete: a generic CMake build that reads nothing but
``sources/buildDescription.xml`` (source files, include directories, language, libraries) gives a
library that loads (``RTLD_NOW``: every symbol resolved) into a C host that does not link libm; and the
shared libraries built from the sources export the FMI functions only."""

from __future__ import annotations

import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import pytest

from hpdob_fmu.core.fmu_variables import FMU_NAMES
from hpdob_fmu.toolchain import fmi_headers

LANGUAGES = {"C89": 90, "C90": 90, "C99": 99, "C11": 11, "C17": 17}

HOST = r"""
#include <dlfcn.h>
#include <stdio.h>
int main(int argc, char **argv) {
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (argc != 2) return 2;
    if (!library) { printf("%s\n", dlerror()); return 1; }
    printf("%s\n", ((const char *(*)(void))dlsym(library, "fmi3GetVersion"))());
    return 0;
}
"""


def generic_cmake(description: ET.Element) -> str:
    """A CMakeLists.txt from the build description alone (no knowledge of these FMUs)."""
    configuration = description.find("BuildConfiguration")
    file_set = configuration.find("SourceFileSet")
    name = configuration.get("modelIdentifier")
    sources = " ".join(f"sources/{f.get('name')}" for f in file_set.findall("SourceFile"))
    includes = " ".join(f"sources/{d.get('name')}" for d in file_set.findall("IncludeDirectory"))
    libraries = " ".join(lib.get("name") for lib in configuration.findall("Library"))
    return "\n".join([
        "cmake_minimum_required(VERSION 3.16)", f"project({name} C)",
        f"add_library({name} SHARED {sources})",
        f"target_include_directories({name} PRIVATE {includes} ${{FMI_HEADERS}})",
        f'set_target_properties({name} PROPERTIES PREFIX "" C_STANDARD {LANGUAGES[file_set.get("language")]})',
        f"target_link_libraries({name} PRIVATE {libraries})" if libraries else "", ""])


@pytest.fixture(scope="module")
def host_without_libm(tmp_path_factory):
    if shutil.which("cc") is None or shutil.which("cmake") is None:
        pytest.skip("needs cc and cmake on PATH")
    folder = tmp_path_factory.mktemp("host_without_libm")
    (folder / "host.c").write_text(HOST)
    host = folder / "host"
    subprocess.run(["cc", "-std=c99", str(folder / "host.c"), "-o", str(host), "-ldl"], check=True)
    needed = subprocess.run(["readelf", "-d", str(host)], capture_output=True, text=True, check=True).stdout
    assert "libm" not in needed and "libc" in needed
    return host


@pytest.mark.parametrize("name", FMU_NAMES)
def test_the_build_description_alone_builds_a_library_a_host_without_libm_loads(native_paths, tmp_path,
                                                                               host_without_libm, name):
    with zipfile.ZipFile(native_paths[3][name]) as fmu:
        fmu.extractall(tmp_path / "fmu")
    description = ET.parse(tmp_path / "fmu" / "sources" / "buildDescription.xml").getroot()
    (tmp_path / "fmu" / "CMakeLists.txt").write_text(generic_cmake(description))
    build = tmp_path / "build"
    for argv in (["cmake", "-S", tmp_path / "fmu", "-B", build, f"-DFMI_HEADERS={fmi_headers()}"],
                 ["cmake", "--build", build]):
        result = subprocess.run([str(a) for a in argv], capture_output=True, text=True)
        assert result.returncode == 0, result.stdout + result.stderr
    library = build / f"{name}.so"
    loaded = subprocess.run([str(host_without_libm), str(library)], capture_output=True, text=True)
    assert (loaded.returncode, loaded.stdout.strip()) == (0, "3.0"), loaded.stdout
    assert exported(library) == exported(next((tmp_path / "fmu" / "binaries").glob(f"*/{name}.so")))


def exported(library) -> set:
    """The names of the defined dynamic symbols of ``library`` (``nm -D --defined-only``)."""
    text = subprocess.run(["nm", "-D", "--defined-only", str(library)], capture_output=True, text=True,
                          check=True).stdout
    return {line.split()[-1] for line in text.splitlines() if line.strip()}


@pytest.mark.parametrize("version", (2, 3))
def test_the_shipped_libraries_export_the_fmi_functions_only(native_paths, tmp_path, version):
    if shutil.which("nm") is None:
        pytest.skip("needs nm (binutils)")
    for name in FMU_NAMES:
        with zipfile.ZipFile(native_paths[version][name]) as fmu:
            (member,) = [m for m in fmu.namelist() if "linux" in m and m.endswith(".so")]
            fmu.extract(member, tmp_path / name)
        names = exported(tmp_path / name / member)
        assert len(names) > 40 and sorted(n for n in names if not n.startswith(f"fmi{version}")) == [], name


@pytest.mark.parametrize("version", (2, 3))
def test_an_entry_file_with_the_prefix_macro_defines_the_prefixed_fmi_functions_only(native_paths, tmp_path,
                                                                                      version):
    """Compiled with ``-DFMI<v>_FUNCTION_PREFIX=<Name>_``, the object of each FMU's entry file defines no
    external symbol but ``<Name>_fmi<v>*``: the five objects link into one program (test_same_bits)."""
    if shutil.which("cc") is None or shutil.which("nm") is None:
        pytest.skip("needs cc and nm")
    for name in FMU_NAMES:
        with zipfile.ZipFile(native_paths[version][name]) as fmu:
            fmu.extractall(tmp_path / name)
        obj = tmp_path / f"{name}.o"
        subprocess.run(["cc", "-std=c99", "-O0", "-c", f"-DFMI{version}_FUNCTION_PREFIX={name}_", "-isystem",
                        str(fmi_headers()), str(tmp_path / name / "sources" / f"{name}_fmu.c"), "-o", str(obj)],
                       check=True)
        text = subprocess.run(["nm", "--defined-only", "--extern-only", str(obj)], capture_output=True, text=True,
                              check=True).stdout
        names = [line.split()[-1] for line in text.splitlines() if line.strip()]
        assert len(names) > 40 and [n for n in names if not n.startswith(f"{name}_fmi{version}")] == [], name
