"""The model library is embeddable: no writable globals, no allocation, no I/O (checked on the objects)."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from . import model_lib as cm

# What the objects may take from the C library: libm, and string/number formatting for the messages.
ALLOWED_IMPORTS = {
    "exp", "expm1", "log", "sin", "cos", "sincos", "sqrt", "tanh", "rint", "fabs",
    "memcpy", "memset", "strcpy", "strlen", "strtod", "strtol", "strtoull", "atoi", "abs",
    "snprintf", "sprintf", "vsnprintf", "__stack_chk_fail",
}
WRITABLE = set("BbDdCGgSs")  # .bss, .data, common, small data


@pytest.fixture(scope="module")
def symbols(tmp_path_factory):
    cc, nm = cm.system_cc(), shutil.which("nm")
    if cc is None or nm is None:
        pytest.skip("needs the system cc and nm")
    tmp = tmp_path_factory.mktemp("objects")
    table = {}
    for source in cm.model_sources():
        obj = tmp / f"{source.stem}.o"
        subprocess.run([cc, *cm.CFLAGS, "-c", str(source), "-o", str(obj)], check=True)
        rows = subprocess.run([nm, str(obj)], capture_output=True, text=True, check=True).stdout.split("\n")
        table[source.name] = [row.split()[-2:] for row in rows if row.strip()]
    return table


def test_no_object_has_writable_globals(symbols):
    writable = {name: [s for kind, s in rows if kind in WRITABLE] for name, rows in symbols.items()}
    assert {name: found for name, found in writable.items() if found} == {}


def test_objects_import_only_maths_and_formatting(symbols):
    defined = {s for rows in symbols.values() for kind, s in rows if kind == "T"}
    imported = {s for rows in symbols.values() for kind, s in rows if kind == "U"} - defined
    assert imported <= ALLOWED_IMPORTS, sorted(imported - ALLOWED_IMPORTS)
    assert "malloc" not in imported and "printf" not in imported
