"""Build-time fix of PythonFMU 0.7.0's Linux binary: a use-after-free at process exit.

The wrapper ``libpythonfmu-export.so`` keeps its interpreter guard in a static
``std::shared_ptr<PyState> pyState`` and also resets it from a function marked
``__attribute__((destructor))`` (``onLibraryUnload``).  At process exit glibc first runs the C++
static destructors (registered with ``__cxa_atexit``), which destroy ``pyState``, and only then
``_dl_fini``, which calls ``onLibraryUnload`` -> ``finalizePythonInterpreter`` -> ``pyState =
nullptr`` on the destroyed object: its stale control block is released a second time.  valgrind
shows it as an invalid read in ``finalizePythonInterpreter`` called from ``_dl_call_fini``; without
valgrind it corrupts the heap and, depending on the layout, the process aborts with ``corrupted
double-linked list`` after it has finished (measured: 4 runs in 6 of ``benchmarks/run.py --smoke``
exited with status 134).  It hits every Linux process that loaded one of these FMUs.

The destructor is redundant: the static destructor of ``pyState`` already releases the guard (and
finalises Python when the wrapper started it), and when the library is unloaded by ``dlclose``
the two run in the safe order anyway.  So the fix retargets the ``.fini_array`` slot of
``onLibraryUnload`` to ``_fini``, the library's empty termination function.  The slot is found by
symbol, patched in its ``R_X86_64_RELATIVE`` relocation (what the loader uses) and in the section
data, and the patch refuses to guess: no symbol, no slot, or more than one slot is an error.

Standard library only; ELF64 little-endian (x86-64), the only Linux binary PythonFMU ships.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Dict, NamedTuple, Union

from .core.errors import HpdobError

UNLOAD_SYMBOL = "_ZN12_GLOBAL__N_115onLibraryUnloadEv"
NOOP_SYMBOL = "_fini"
R_X86_64_RELATIVE = 8
SHT_SYMTAB, SHT_RELA = 2, 4


class ElfPatchError(HpdobError, RuntimeError):
    """The binary is not the one this patch understands."""


class Section(NamedTuple):
    name: str
    type: int
    addr: int
    offset: int
    size: int
    link: int
    entsize: int


def _sections(data: bytes) -> Dict[str, Section]:
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise ElfPatchError("not an ELF64 little-endian file")
    (shoff,) = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    raw = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    names_offset = raw[shstrndx][4]

    def name(offset: int) -> str:
        end = data.index(b"\0", names_offset + offset)
        return data[names_offset + offset:end].decode()

    return {name(r[0]): Section(name(r[0]), r[1], r[3], r[4], r[5], r[6], r[9]) for r in raw}


def _symbol_values(data: bytes, sections: Dict[str, Section], wanted) -> Dict[str, int]:
    symtab = sections.get(".symtab")
    if symtab is None or symtab.type != SHT_SYMTAB:
        raise ElfPatchError("the binary has no symbol table (.symtab): cannot locate the destructor")
    strtab = list(sections.values())[symtab.link]
    found = {}
    for i in range(symtab.size // symtab.entsize):
        st_name, _, _, _, st_value, _ = struct.unpack_from("<IBBHQQ", data, symtab.offset + i * symtab.entsize)
        end = data.index(b"\0", strtab.offset + st_name)
        symbol = data[strtab.offset + st_name:end].decode(errors="replace")
        if symbol in wanted:
            found[symbol] = st_value
    missing = [w for w in wanted if w not in found]
    if missing:
        raise ElfPatchError(f"symbols {missing} not found")
    return found


def patch_exit_destructor(path: Union[str, Path]) -> bool:
    """Retarget the ``onLibraryUnload`` slot of ``.fini_array`` to ``_fini``, in place.

    Returns True if the file was patched, False if it was already patched.

    Raises
    ------
    ElfPatchError
        If the binary does not have exactly the structure described in the module docstring.
    """
    path = Path(path)
    data = bytearray(path.read_bytes())
    sections = _sections(bytes(data))
    symbols = _symbol_values(bytes(data), sections, (UNLOAD_SYMBOL, NOOP_SYMBOL))
    unload, noop = symbols[UNLOAD_SYMBOL], symbols[NOOP_SYMBOL]
    fini = sections.get(".fini_array")
    rela = sections.get(".rela.dyn")
    if fini is None or rela is None or rela.type != SHT_RELA:
        raise ElfPatchError("no .fini_array or .rela.dyn section")
    slots = {unload: [], noop: []}
    for i in range(rela.size // rela.entsize):
        at = rela.offset + i * rela.entsize
        r_offset, r_info, r_addend = struct.unpack_from("<QQq", data, at)
        if r_info & 0xFFFFFFFF == R_X86_64_RELATIVE and fini.addr <= r_offset < fini.addr + fini.size:
            if r_addend in slots:
                slots[r_addend].append((at, r_offset))
    if not slots[unload] and len(slots[noop]) == 1:
        return False  # patched before
    if len(slots[unload]) != 1:
        raise ElfPatchError(f"expected one .fini_array relocation of {UNLOAD_SYMBOL}, found {len(slots[unload])}")
    at, r_offset = slots[unload][0]
    struct.pack_into("<q", data, at + 16, noop)  # the relocation's addend: what the loader writes
    struct.pack_into("<Q", data, fini.offset + (r_offset - fini.addr), noop)  # and the stored value
    path.write_bytes(bytes(data))
    return True
