"""One FMI logger callback for the whole process, its messages routed to per-caller sinks.

fmpy's logger proxy (``fmpy.logging.addLoggerProxy``), which formats the variadic FMI log messages
in C, has a single target per process: the callback registered last.  A callback per run, freed
after the run, left it pointing to freed memory, and the next message of any FMU instance in the
process crashed it; two callers each registering their own stole each other's messages.  So every
caller here gets callbacks with the same logger, created once and never freed, and is told apart
by the FMI component environment: :func:`callbacks` registers a sink under a fresh environment
key, :func:`release` removes it.  A message for no registered sink goes to the standard logger
``hpdob_fmu.fmu`` at level INFO.
"""

from __future__ import annotations

import ctypes
import itertools
import logging
from typing import Callable, Dict, List, Optional

from fmpy import calloc, free
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)

Sink = Callable[[Optional[bytes], int, Optional[bytes], Optional[bytes]], None]
"""``sink(instance_name, status, category, message)``, the FMI logger's arguments (bytes or None)."""

STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
"""Names of the ``fmi2Status`` values, by value."""

_SINKS: Dict[int, Sink] = {}
_KEYS = itertools.count(1)
_LOGGER: List = []  # the one ctypes callback, kept alive for the life of the process


def _route(environment, instance_name, status, category, message) -> None:
    sink = _SINKS.get(environment or 0)
    if sink is not None:
        sink(instance_name, status, category, message)
        return
    name = instance_name.decode(errors="replace") if instance_name else "?"
    logging.getLogger("hpdob_fmu.fmu").info("%s: %s", name, message_line(status, message))


def message_line(status: int, message) -> str:
    """An FMU's log message as one line, ``[Label] text``: how the master keeps its FMUs' messages and how
    they reach the ``hpdob_fmu.fmu`` logger."""
    text = " ".join((message.decode(errors="replace") if isinstance(message, bytes) else str(message or "")).split())
    label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
    return f"[{label}] {text}"


def callbacks(sink: Sink):
    """``(fmi2CallbackFunctions, key)``: callbacks whose log messages reach ``sink`` until
    :func:`release` ``(key)``; fmpy's proxy formats them (messages arrive unformatted without it)."""
    if not _LOGGER:
        _LOGGER.append(fmi2CallbackLoggerTYPE(_route))
    key = next(_KEYS)
    _SINKS[key] = sink
    result = fmi2CallbackFunctions()
    result.logger = _LOGGER[0]
    result.componentEnvironment = key
    result.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    result.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:  # fmpy.logging loads a native library of its own: imported here, where its absence is handled
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(result))  # formats the variadic message in C
    except Exception:  # noqa: BLE001 - without the proxy, messages arrive unformatted
        pass
    return result, key


def release(key: int) -> None:
    """Stop routing messages to the sink registered under ``key`` (later ones go to the logger)."""
    _SINKS.pop(key, None)
