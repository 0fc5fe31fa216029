"""Workarounds for PythonFMU 0.7.0, each of which would otherwise crash the importing process.

Standard library only, so that they can be imported and tested outside an FMU too.

* **Module globals released at each instantiation.**  Every ``fmi2Instantiate`` releases the slave
  module's ``__dict__`` once too often (a borrowed reference from ``PyModule_GetDict`` is
  decremented); a slave module without functions is freed at its first instantiation.  The wrapper
  executes the slave file once more per instantiation, so :func:`hold_module_globals`, called by
  the slave base's ``__init_subclass__``, adds one reference each time a slave class is defined.
* **References dropped after an exception.**  Its error handler and its destructor both release
  the class, the instance and its log queue; :func:`fatal_on_error` adds the missing references
  (:func:`keep_alive_after_raise`) before an exception leaves a slave method.
* **Messages used as printf formats.**  PythonFMU passes ``repr(error)`` and log messages to the
  FMI logger as its printf format, so a ``%n`` (say, from a crafted FMU state) crashed the host:
  :func:`printf_safe` doubles every ``%``.

In each case a PythonFMU without the bug would leak a few references, nothing worse.
"""

from __future__ import annotations

import ctypes
import functools
import sys
from typing import Any, Callable


def incref(obj: object) -> None:
    """Add one reference to ``obj`` (CPython only; elsewhere there is nothing to compensate)."""
    try:
        py_incref = ctypes.pythonapi.Py_IncRef
    except (AttributeError, OSError):
        return
    py_incref(ctypes.py_object(obj))


def hold_module_globals(cls: type, base_module: str) -> None:
    """One more reference to the globals of the module defining ``cls`` (not the base's own)."""
    module = sys.modules.get(cls.__module__)
    if module is not None and cls.__module__ != base_module:
        incref(vars(module))


def keep_alive_after_raise(slave: Any) -> None:
    """Add the references PythonFMU 0.7.0 drops after an exception (module docstring).

    Its handler decrements the class, the instance and the log queue, and ``fmi2FreeInstance``
    decrements them again; one extra reference each keeps the count right (at worst, with a fixed
    PythonFMU, three objects leak).
    """
    for obj in (type(slave), slave, slave.log_queue):
        incref(obj)


def printf_safe_text(text: str) -> str:
    """``text`` with every ``%`` doubled, for a string PythonFMU hands over as a printf format."""
    return text.replace("%", "%%")


def printf_safe(error: BaseException) -> None:
    """Double every ``%`` in ``error``'s arguments (PythonFMU logs ``repr(error)`` as a printf format)."""
    error.args = tuple(printf_safe_text(a) if isinstance(a, str)
                       else printf_safe_text(repr(a)) if "%" in repr(a) else a for a in error.args)


def fatal_on_error(method: Callable) -> Callable:
    """Let an exception of a slave method become ``fmi2Fatal`` without the reference-count crash."""

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except BaseException as error:  # also a KeyboardInterrupt of the host landing in here
            printf_safe(error)
            keep_alive_after_raise(self)
            raise

    return guarded
