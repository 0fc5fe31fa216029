"""The master's macro-step loop in C (``c_loop.c``), for systems whose FMUs run no Python.

A ctypes call costs about a microsecond, and a macro step of the paper's loop is nine of them
(set, step and get of three FMUs): with native FMUs the Python loop of :mod:`.master`, not the
FMUs, is then the cost of a co-simulation.  ``c_loop.c`` makes the same calls, in the same order,
with the same arguments and times (``t0 + k h`` in double, no fused multiply-add), through the same
function pointers that fmpy loaded, read from the same records as the Python loop
(:class:`~.bound_instances.BoundInstance`), so its results are the Python loop's bit for bit; the
master calls it for chunks of :data:`CHUNK` macro steps and handles Ctrl-C, the progress bar and
errors between them exactly as between macro steps.

It is used when every component declares ``needsExecutionTool="false"`` (the native flavour) and
the native flavour's C compiler (:mod:`hpdob_fmu.toolchain`) can compile it; it is compiled
once per machine into the temporary folder, named by the hash of its source and compiler.
Otherwise — PythonFMU FMUs, whose Python code must see Ctrl-C and run in the calling thread's
interpreter, or no compiler — the master runs its Python loop.  ``HPDOB_FMU_LOOP=python`` forces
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

SOURCE = Path(__file__).with_name("c_loop.c")
CHUNK = 4096
"""Macro steps per call of the C loop; the master also tests ``stop_when`` every CHUNK steps."""
_LOCK = threading.Lock()
_LIBRARY: list = []  # [library or None], once per process


class Component(ctypes.Structure):
    """``HpdobLoopComponent`` of ``c_loop.c``: the fields of one :class:`~.bound_instances.BoundInstance`."""

    _fields_ = [("version", ctypes.c_int), ("instance", ctypes.c_void_p), ("set", ctypes.c_void_p),
                ("step", ctypes.c_void_p), ("get", ctypes.c_void_p), ("in_vrs", ctypes.c_void_p),
                ("n_in", ctypes.c_size_t), ("in_values", ctypes.c_void_p), ("sources", ctypes.c_void_p),
                ("out_vrs", ctypes.c_void_p), ("n_out", ctypes.c_size_t), ("output_offset", ctypes.c_int64)]


class Failure(ctypes.Structure):
    """``HpdobLoopFailure`` of ``c_loop.c``: which component, which call (0 set, 1 doStep, 2 get), when."""

    _fields_ = [("component", ctypes.c_int), ("function", ctypes.c_int), ("status", ctypes.c_int),
                ("k", ctypes.c_int64), ("t", ctypes.c_double)]


def _compile() -> Optional[ctypes.CDLL]:
    try:
        from ..toolchain import compile_binary, find_cc, host_target

        command = find_cc()
        key = hashlib.sha256(SOURCE.read_bytes() + " ".join(command).encode()).hexdigest()[:16]
        suffix = ".dll" if os.name == "nt" else ".dylib" if os.uname().sysname == "Darwin" else ".so"
        path = Path(tempfile.gettempdir()) / f"hpdob-fmu-c-loop-{key}-{os.getuid() if hasattr(os, 'getuid') else 0}{suffix}"
        if not path.is_file():
            partial = path.with_name(f"{path.stem}.{os.getpid()}.{threading.get_ident()}{suffix}")
            compile_binary([SOURCE], host_target(), partial)
            os.replace(partial, path)  # atomic: concurrent processes never load a half-written file
        library = ctypes.CDLL(str(path))
    except Exception:  # noqa: BLE001 - no compiler, or it failed: the master's Python loop runs instead
        return None
    run = library.hpdob_loop_run
    run.restype = ctypes.c_int
    run.argtypes = [ctypes.POINTER(Component), ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64,
                    ctypes.c_double, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                    ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p,
                    ctypes.POINTER(ctypes.c_int64), ctypes.POINTER(Failure)]
    return library


def library() -> Optional[ctypes.CDLL]:
    """The compiled C loop, or None (compiled on first use, once per process)."""
    with _LOCK:
        if not _LIBRARY:
            _LIBRARY.append(None if os.environ.get("HPDOB_FMU_LOOP") == "python" else _compile())
        return _LIBRARY[0]


def eligible(instances) -> bool:
    """Whether the C loop may run these instances: no FMU needs an execution tool (Python)."""
    return bool(instances) and all(not inst.plan.model.coSimulation.needsExecutionTool for inst in instances)


class Loop:
    """The C loop over one run's bound instances (see :meth:`run`)."""

    def __init__(self, lib: ctypes.CDLL, bound: Sequence, buffer, jacobi: bool) -> None:
        self.lib, self.bound, self.jacobi = lib, list(bound), jacobi
        self.buffer = buffer
        self.components = (Component * len(self.bound))()
        self.keep = []  # the arrays the structs point into
        for component, b in zip(self.components, self.bound):
            sources = (ctypes.c_int64 * max(b.n_in, 1))(*(source for _, source in b.inputs))
            self.keep.append(sources)
            component.version = b.version
            component.instance = b.c
            component.set = ctypes.cast(b.set_real, ctypes.c_void_p).value
            component.step = ctypes.cast(b.do_step, ctypes.c_void_p).value
            component.get = ctypes.cast(b.get_real, ctypes.c_void_p).value
            component.in_vrs = ctypes.addressof(b.in_vrs)
            component.n_in = b.n_in
            component.in_values = ctypes.addressof(b.in_values)
            component.sources = ctypes.addressof(sources)
            component.out_vrs = ctypes.addressof(b.out_vrs)
            component.n_out = b.n_out
            component.output_offset = b.output_offset

    def run(self, k0: int, k1: int, t0: float, h: float, points: Optional[np.ndarray], steps: Optional[np.ndarray],
            recorder) -> None:
        """Macro steps ``k0 .. k1 - 1`` (at ``points[k]`` by ``steps[k]`` if given, else ``t0 + k h``
        by ``h``), their rows written into ``recorder``'s arrays (:class:`~.recorder.Recorder`) and
        reported to it, also those of a chunk that failed.  On a status above Warning the
        instance's ``fail`` raises."""
        done = ctypes.c_int64(recorder.rows)
        failure = Failure()
        try:
            status = self.lib.hpdob_loop_run(
                self.components, len(self.bound), int(self.jacobi), k0, k1, t0, h,
                None if points is None else points.ctypes.data, None if steps is None else steps.ctypes.data,
                ctypes.addressof(self.buffer), recorder.index.ctypes.data, len(recorder.index), recorder.decimation,
                recorder.values.ctypes.data, recorder.times.ctypes.data, ctypes.byref(done), ctypes.byref(failure))
        finally:
            recorder.filled_to(done.value)
        if status:
            inst = self.bound[failure.component].instance
            inst.fail(failure.status, (inst.api.set_real, inst.api.do_step, inst.api.get_real)[failure.function],
                      failure.t)
