"""The master's macro-step loop in C (``kernel.c``), for systems whose FMUs run no Python.

A ctypes call costs about a microsecond, and a macro step of the paper's loop is nine of them
(set, step and get of three FMUs): with native FMUs the Python loop of :mod:`.master`, not the
FMUs, is then the cost of a co-simulation.  ``kernel.c`` makes the same calls, in the same order,
with the same arguments and times (``t0 + k h`` in double, no fused multiply-add), through the same
function pointers that fmpy loaded and the master bound (:mod:`.fmi_calls`), so its results are the
Python loop's bit for bit; the master calls it for chunks of :data:`CHUNK` macro steps and handles
Ctrl-C, the progress bar and errors between them exactly as between macro steps.

It is used when every component declares ``needsExecutionTool="false"`` (the native flavour) and
the native flavour's C compiler (:mod:`hpdob_fmu.toolchain`) can compile it; it is compiled
once per machine into the temporary folder, named by the hash of its source and compiler.
Otherwise — PythonFMU FMUs, whose Python code must see Ctrl-C and run in the calling thread's
interpreter, or no compiler — the master runs its Python loop.  ``HPDOB_FMU_KERNEL=python`` forces
the Python loop.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
import threading
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

SOURCE = Path(__file__).with_name("kernel.c")
CHUNK = 4096
_LOCK = threading.Lock()
_LIBRARY: list = []  # [library or None], once per process


class Component(ctypes.Structure):
    _fields_ = [("version", ctypes.c_int), ("instance", ctypes.c_void_p), ("set", ctypes.c_void_p),
                ("step", ctypes.c_void_p), ("get", ctypes.c_void_p), ("in_vrs", ctypes.c_void_p),
                ("n_in", ctypes.c_size_t), ("in_values", ctypes.c_void_p), ("sources", ctypes.c_void_p),
                ("out_vrs", ctypes.c_void_p), ("n_out", ctypes.c_size_t), ("output_offset", ctypes.c_int64)]


class Failure(ctypes.Structure):
    _fields_ = [("component", ctypes.c_int), ("function", ctypes.c_int), ("status", ctypes.c_int),
                ("k", ctypes.c_int64), ("t", ctypes.c_double)]


def _compile() -> Optional[ctypes.CDLL]:
    try:
        from ..toolchain import compile_binary, find_cc, host_target

        command = find_cc()
        key = hashlib.sha256(SOURCE.read_bytes() + " ".join(command).encode()).hexdigest()[:16]
        suffix = ".dll" if os.name == "nt" else ".dylib" if os.uname().sysname == "Darwin" else ".so"
        path = Path(tempfile.gettempdir()) / f"hpdob-fmu-kernel-{key}-{os.getuid() if hasattr(os, 'getuid') else 0}{suffix}"
        if not path.is_file():
            partial = path.with_name(f"{path.stem}.{os.getpid()}.{threading.get_ident()}{suffix}")
            compile_binary([SOURCE], host_target(), partial)
            os.replace(partial, path)  # atomic: concurrent processes never load a half-written file
        library = ctypes.CDLL(str(path))
    except Exception:  # noqa: BLE001 - no compiler, or it failed: the master's Python loop runs instead
        return None
    run = library.hpdob_kernel_run
    run.restype = ctypes.c_int
    run.argtypes = [ctypes.POINTER(Component), ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64,
                    ctypes.c_double, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                    ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p,
                    ctypes.POINTER(ctypes.c_int64), ctypes.POINTER(Failure)]
    return library


def library() -> Optional[ctypes.CDLL]:
    """The compiled kernel, or None (compiled on first use, once per process)."""
    with _LOCK:
        if not _LIBRARY:
            _LIBRARY.append(None if os.environ.get("HPDOB_FMU_KERNEL") == "python" else _compile())
        return _LIBRARY[0]


def eligible(instances) -> bool:
    """Whether the C loop may run these instances: no FMU needs an execution tool (Python)."""
    return bool(instances) and all(not inst.plan.model.coSimulation.needsExecutionTool for inst in instances)


class Loop:
    """The C loop over one run's instances (see :meth:`run`)."""

    def __init__(self, lib: ctypes.CDLL, instances: Sequence, buffer, jacobi: bool) -> None:
        self.lib, self.instances, self.jacobi = lib, list(instances), jacobi
        self.buffer = buffer
        self.rows_done = 0
        self.keep = []  # the arrays the structs point into
        self.components = (Component * len(self.instances))()
        for component, inst in zip(self.components, self.instances):
            sources = (ctypes.c_int64 * max(inst.n_in, 1))(*inst.plan.input_sources)
            self.keep.append(sources)
            component.version = inst.api.version
            component.instance = inst.c
            component.set = ctypes.cast(inst._set_real, ctypes.c_void_p).value
            component.step = ctypes.cast(inst._do_step, ctypes.c_void_p).value
            component.get = ctypes.cast(inst._get_real, ctypes.c_void_p).value
            component.in_vrs = ctypes.addressof(inst.in_vrs)
            component.n_in = inst.n_in
            component.in_values = ctypes.addressof(inst.in_values)
            component.sources = ctypes.addressof(sources)
            component.out_vrs = ctypes.addressof(inst.out_vrs)
            component.n_out = inst.n_out
            component.output_offset = inst.plan.output_offset

    def run(self, k0: int, k1: int, t0: float, h: float, points, steps, record_index: np.ndarray, decimation: int,
            values: np.ndarray, times: np.ndarray, rows_done: int) -> int:
        """Macro steps ``k0 .. k1 - 1``, rows recorded into ``values``/``times`` from ``rows_done``;
        the new ``rows_done``.  On a status above Warning the instance's ``fail`` raises."""
        record = np.ascontiguousarray(record_index, dtype=np.int64)
        done = ctypes.c_int64(rows_done)
        failure = Failure()
        status = self.lib.hpdob_kernel_run(
            self.components, len(self.instances), int(self.jacobi), k0, k1, t0, h,
            None if points is None else points.ctypes.data, None if steps is None else steps.ctypes.data,
            ctypes.addressof(self.buffer), record.ctypes.data, len(record), decimation,
            values.ctypes.data, times.ctypes.data, ctypes.byref(done), ctypes.byref(failure))
        self.rows_done = done.value
        if status:
            inst = self.instances[failure.component]
            inst.fail(failure.status, (inst.api.set_real, inst.api.do_step, inst.api.get_real)[failure.function],
                      failure.t)
        return done.value
