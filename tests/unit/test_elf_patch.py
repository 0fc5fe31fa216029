"""The build-time fix of PythonFMU 0.7.0's exit-time use-after-free (see hpdob_fmu.elf_patch)."""

import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest

import pythonfmu
from hpdob_fmu.elf_patch import NOOP_SYMBOL, UNLOAD_SYMBOL, ElfPatchError, _sections, _symbol_values, patch_exit_destructor

SHIPPED = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"


def _fini_array_targets(path: Path):
    data = path.read_bytes()
    sections = _sections(data)
    fini, rela = sections[".fini_array"], sections[".rela.dyn"]
    relocated, stored = [], []
    for i in range(rela.size // rela.entsize):
        r_offset, r_info, r_addend = struct.unpack_from("<QQq", data, rela.offset + i * rela.entsize)
        if r_info & 0xFFFFFFFF == 8 and fini.addr <= r_offset < fini.addr + fini.size:
            relocated.append(r_addend)
            stored.append(struct.unpack_from("<Q", data, fini.offset + r_offset - fini.addr)[0])
    return relocated, stored, _symbol_values(data, sections, (UNLOAD_SYMBOL, NOOP_SYMBOL))


@pytest.fixture
def binary(tmp_path):
    copy = tmp_path / "libpythonfmu-export.so"
    shutil.copyfile(SHIPPED, copy)
    return copy


def test_shipped_binary_calls_the_destructor_at_exit(binary):
    relocated, _, symbols = _fini_array_targets(binary)
    assert symbols[UNLOAD_SYMBOL] in relocated


def test_patch_retargets_the_slot_to_the_empty_fini(binary):
    before, _, symbols = _fini_array_targets(binary)
    assert patch_exit_destructor(binary) is True
    relocated, stored, _ = _fini_array_targets(binary)
    assert symbols[UNLOAD_SYMBOL] not in relocated and symbols[UNLOAD_SYMBOL] not in stored
    assert relocated.count(symbols[NOOP_SYMBOL]) == 1
    assert len(relocated) == len(before)  # the other slot (__do_global_dtors_aux) is untouched
    assert sorted(set(before) - {symbols[UNLOAD_SYMBOL]}) == sorted(set(relocated) - {symbols[NOOP_SYMBOL]})


def test_patch_is_idempotent(binary):
    assert patch_exit_destructor(binary) is True
    data = binary.read_bytes()
    assert patch_exit_destructor(binary) is False
    assert binary.read_bytes() == data


def test_patched_library_still_loads(binary):
    patch_exit_destructor(binary)
    script = f"import ctypes; lib = ctypes.CDLL({str(binary)!r}); print(bool(lib.fmi2GetVersion))"
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0 and "True" in result.stdout, result.stderr


def test_refuses_other_files(tmp_path):
    text = tmp_path / "not.so"
    text.write_bytes(b"hello")
    with pytest.raises(ElfPatchError, match="not an ELF64"):
        patch_exit_destructor(text)
    stripped = tmp_path / "stripped.so"
    shutil.copyfile(SHIPPED, stripped)
    if shutil.which("strip") is None:
        pytest.skip("no strip command")
    subprocess.run(["strip", str(stripped)], check=True)
    with pytest.raises(ElfPatchError, match="no symbol table"):
        patch_exit_destructor(stripped)
