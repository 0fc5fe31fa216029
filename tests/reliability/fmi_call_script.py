"""The FMI calls of a fuzz run as a call script of the C host (``tests/native/host``, ``fmi_host --script``).

The fuzz driver makes every call through :meth:`fmi_fuzz_model.Instance.call`; with a
:class:`ScriptWriter` attached to the library, each call is also written as one line of the host's
script format, with the status fmpy saw as the expectation (``FUNCTION ARGS -> STATUS``), so that
the host replays the same sequences in a process without Python (under AddressSanitizer, UBSan
and valgrind) and checks that the FMU answers the same.  The format, as the host reads it::

    Instantiate I NAME - LOGGING_ON        FreeInstance I
    SetupExperiment I TOL_DEFINED TOL START STOP_DEFINED STOP
    EnterInitializationMode I   ExitInitializationMode I   Terminate I   Reset I
    DoStep I T H NO_SET_STATE_PRIOR
    Set<Type> I VR VALUE ...    Get<Type> I VR ...        (Type: Real, Integer, Boolean)
    GetFMUstate I S   SetFMUstate I S   FreeFMUstate I S   SerializedFMUstateSize I S
    SerializeFMUstate I S B     DeSerializeFMUstate I B S
    SetDebugLogging I ON [CATEGORY ...]   GetRealStatus I KIND   GetBooleanStatus I KIND
    corrupt B OFFSET BYTE       truncate B SIZE            (host directives on buffer B)

``I`` is an instance slot, ``S`` an FMU-state slot, ``B`` a buffer slot.  A call the format cannot
express (a String access, a function the host does not call) that was refused with ``fmi2Error`` is
replayed as another refused call (``GetReal I`` of an unknown value reference: the same error
state), counted in ``stand_ins``; a status query answered ``fmi2Discard`` is a comment.  Anything
else the format cannot express (such a call that was answered, a corrupt state that is not a
truncated or byte-patched copy of a buffer the host holds) becomes a ``#`` comment and is counted
in ``skipped``; whatever it would have changed is then absent from the replay, so a sequence with
such a call is cut there (the rest of it becomes comments, except the frees of its instances and of
the states the script holds) and the next sequence starts clean.
"""

from __future__ import annotations

import ctypes
from typing import Dict, List, Optional

STATUS_NAMES = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")
INSTANCE_SLOTS, STATE_SLOTS, BUFFER_SLOTS = 16, 32, 32
MAX_PATCHED_BYTES = 64
UNKNOWN_VR = 2**32 - 1  # a value reference no FMU here has
PLAIN = {"fmi2EnterInitializationMode": "EnterInitializationMode", "fmi2ExitInitializationMode": "ExitInitializationMode",
         "fmi2Terminate": "Terminate", "fmi2Reset": "Reset"}
ACCESS = {"fmi2SetReal": ("SetReal", float), "fmi2SetInteger": ("SetInteger", int),
          "fmi2SetBoolean": ("SetBoolean", int), "fmi2GetReal": ("GetReal", None),
          "fmi2GetInteger": ("GetInteger", None), "fmi2GetBoolean": ("GetBoolean", None)}
STATUS_KINDS = {0: "DoStepStatus", 1: "PendingStatus", 2: "LastSuccessfulTime", 3: "Terminated"}


def _number(x) -> str:
    """A value as the host's ``strtod``/``strtoll`` read it back exactly (``repr`` of a double)."""
    return repr(float(x)) if isinstance(x, float) else str(int(x))


class ScriptWriter:
    """Writes the calls of one fuzz run; ``counts`` says how much of it the host can replay."""

    def __init__(self, path) -> None:
        self.out = open(path, "w", buffering=1 << 16)
        self.out.write("# FMI call sequences of tests/reliability/fmi_fuzz_driver.py, statuses as fmpy saw them\n")
        self.counts = {"sequences": 0, "calls": 0, "skipped": 0, "cut_sequences": 0}
        self._start()

    def _start(self) -> None:
        self.instances: Dict[str, int] = {}
        self.states: Dict[int, int] = {}     # FMU state pointer -> slot
        self.owners: Dict[int, int] = {}     # FMU state pointer -> instance slot
        self.buffers: Dict[bytes, int] = {}  # serialized bytes -> slot
        self.next_buffer = 0
        self.cut = False

    # -- the driver's hooks ------------------------------------------------------------------------------

    def sequence(self) -> None:
        """A new call sequence: its instances and states are new (the last ones were freed)."""
        self.counts["sequences"] += 1
        self._start()
        self.out.write("# -- new sequence\n")

    def instantiated(self, name: str, logging_on: int, ok: bool) -> None:
        free = sorted(set(range(INSTANCE_SLOTS)) - set(self.instances.values()))
        if not free:
            return self._skip(f"Instantiate {name} (no free instance slot)")
        self.instances[name] = free[0]
        word = name.replace("#", "_").replace(" ", "_")  # '#' starts a comment in a script
        self._line(f"Instantiate {free[0]} {word} - {logging_on}", None, expect_null=not ok)

    def freed(self, name: str) -> None:
        if name in self.instances:
            slot = self.instances.pop(name)
            for pointer, owner in list(self.owners.items()):
                if owner == slot:  # states the cut part of a sequence would have freed
                    self.out.write(f"FreeFMUstate {slot} {self.states[pointer]}\n")
                    del self.owners[pointer], self.states[pointer]
            self.out.write(f"FreeInstance {slot}\n")  # even in a cut sequence: the next one needs the slot

    def call(self, name: str, function: str, args: tuple, status: int, freed_state: Optional[int] = None) -> None:
        """One call ``function(c, *args)`` of instance ``name`` that returned ``status``
        (``freed_state``: the pointer ``fmi2FreeFMUstate`` was given, before it cleared it)."""
        if name not in self.instances:
            return self._skip(f"{function} on an instance the script does not hold")
        if self.cut and function != "fmi2FreeFMUstate":  # the host does not make it: no new slots either
            self.out.write(f"# {function}\n")
            return
        line = self._format(self.instances[name], function, args, status, freed_state)
        if line is None:
            return
        self._line(line, status)

    def close(self) -> dict:
        self.out.close()
        return dict(self.counts)

    # -- formatting ---------------------------------------------------------------------------------------

    def _line(self, text: str, status: Optional[int], expect_null: bool = False) -> None:
        if self.cut:
            self.out.write(f"# {text}\n")
            return
        self.counts["calls"] += 1
        if expect_null:
            text += " -> NULL"
        elif status is not None:
            text += f" -> {STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else status}"
        self.out.write(text + "\n")

    def _skip(self, what: str) -> None:
        if not self.cut:
            self.counts["skipped"] += 1
            self.counts["cut_sequences"] += 1
            self.out.write(f"# not replayable, the rest of this sequence is left out: {what}\n")
        self.cut = True

    def _state_slot(self, pointer: Optional[int]) -> Optional[int]:
        return self.states.get(pointer or 0)

    def _free_state_slot(self) -> Optional[int]:
        free = sorted(set(range(STATE_SLOTS)) - set(self.states.values()))
        return free[0] if free else None

    def _new_state_slot(self, pointer: Optional[int], owner: int) -> Optional[int]:
        state = self._free_state_slot()
        if pointer and state is not None:
            self.states[pointer], self.owners[pointer] = state, owner
        return state

    def _format(self, slot: int, function: str, args: tuple, status: int, freed_state: Optional[int]) -> Optional[str]:
        if function == "fmi2SetupExperiment":
            return f"SetupExperiment {slot} " + " ".join(_number(a) for a in args)
        if function in PLAIN:
            return f"{PLAIN[function]} {slot}"
        if function == "fmi2DoStep":
            return f"DoStep {slot} " + " ".join(_number(a) for a in args)
        if function in ACCESS:
            word, convert = ACCESS[function]
            vrs, n = list(args[0][: args[1]]), args[1]
            if convert is None:
                return " ".join([word, str(slot)] + [str(v) for v in vrs])
            values = list(args[2][:n])
            return " ".join([word, str(slot)] + [f"{v} {_number(convert(x))}" for v, x in zip(vrs, values)])
        if function == "fmi2SetDebugLogging":
            on, n, categories = args
            return f"SetDebugLogging {slot} {int(on)}" + "".join(f" {c.decode()}" for c in categories[:n])
        if function in ("fmi2GetRealStatus", "fmi2GetBooleanStatus") and args[0] in STATUS_KINDS:
            return f"{function[4:]} {slot} {STATUS_KINDS[args[0]]}"
        if function == "fmi2GetFMUstate":
            state = self._new_state_slot(args[0]._obj.value if status <= 1 else None, slot)
            if state is None:
                return self._skip("fmi2GetFMUstate (no free state slot)")
            return f"GetFMUstate {slot} {state}"
        if function in ("fmi2SetFMUstate", "fmi2SerializedFMUstateSize"):
            state = self._state_slot(args[0].value)
            if state is None:
                return self._skip(f"{function} of a state the script does not hold")
            return f"{function[4:]} {slot} {state}"
        if function == "fmi2FreeFMUstate":
            pointer = freed_state
            state = self._state_slot(pointer)
            if state is None:
                return self._skip("fmi2FreeFMUstate of a state the script does not hold")
            del self.states[pointer], self.owners[pointer]
            if self.cut:  # a state the host holds: freed even in the cut part of a sequence
                self.out.write(f"FreeFMUstate {slot} {state}\n")
                return None
            return f"FreeFMUstate {slot} {state}"
        if function == "fmi2SerializeFMUstate":
            state = self._state_slot(args[0].value)
            if state is None or self.next_buffer >= BUFFER_SLOTS:
                return self._skip("fmi2SerializeFMUstate (unknown state or no free buffer slot)")
            buffer = self.next_buffer
            self.next_buffer += 1
            self.buffers.setdefault(bytes(args[1][: args[2]]), buffer)
            return f"SerializeFMUstate {slot} {state} {buffer}"
        if function == "fmi2DeSerializeFMUstate":
            return self._deserialize(slot, bytes(args[0][: args[1]]), args[2]._obj, status)
        return self._stand_in(slot, function, status)

    def _stand_in(self, slot: int, function: str, status: int) -> Optional[str]:
        """A call the format cannot express: one that changed nothing (a status query answered
        fmi2Discard) is a comment; one refused with fmi2Error is replayed as another refused call
        (a get of an unknown value reference), which puts the FMU into the same error state."""
        if status == 2 and function.startswith("fmi2Get") and function.endswith("Status"):
            self.out.write(f"# {function} {slot} -> DISCARD (not in the host's script format; changes nothing)\n")
            return None
        if status == 3:
            self.counts["stand_ins"] = self.counts.get("stand_ins", 0) + 1
            self.out.write(f"# {function} {slot} -> ERROR, replayed as a refused get:\n")
            return f"GetReal {slot} {UNKNOWN_VR}"
        return self._skip(f"{function} (not in the host's script format)")

    def _deserialize(self, slot: int, blob: bytes, state: ctypes.c_void_p, status: int) -> Optional[str]:
        buffer = self.buffers.get(blob)
        if buffer is None:
            patch = self._patch_for(blob)
            if patch is None:
                return self._skip("fmi2DeSerializeFMUstate of a corrupt state not derived from a held buffer")
            buffer, lines = patch
            for line in lines:
                self.out.write(("# " if self.cut else "") + line + "\n")
        target = self._new_state_slot(state.value if status <= 1 else None, slot)
        if target is None:
            return self._skip("fmi2DeSerializeFMUstate (no free state slot)")
        return f"DeSerializeFMUstate {slot} {buffer} {target}"

    def _patch_for(self, blob: bytes):
        """``(buffer, directives)`` that turn a held buffer into ``blob`` (truncation and a few
        patched bytes), or None; the buffer then holds ``blob`` only."""
        for original, buffer in list(self.buffers.items()):
            if len(blob) > len(original):
                continue
            changed = [i for i in range(len(blob)) if blob[i] != original[i]]
            if len(changed) > MAX_PATCHED_BYTES or (not changed and len(blob) == len(original)):
                continue
            lines: List[str] = []
            if len(blob) < len(original):
                lines.append(f"truncate {buffer} {len(blob)}")
            lines += [f"corrupt {buffer} {i} {blob[i]}" for i in changed]
            del self.buffers[original]
            self.buffers[blob] = buffer
            return buffer, lines
        return None
