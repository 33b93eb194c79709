"""The parameter table one vehicle serves over the MAVLink parameter protocol.

Two kinds of entries: the personality's own (failsafe timeouts and actions, geofence, takeoff
altitude, ...; their values feed the flight logic) and the attitude autopilot's gains and limits,
read and written through to ``fdm.Fleet``'s per-vehicle ``autopilot.params``. Autopilot names are
upper-cased and prefixed ``AP_`` (cut to MAVLink's 16 characters). Integer parameters travel in
the float field either cast (ArduPilot) or bit-for-bit (PX4's bytewise encoding).
"""

import contextlib
import math
import struct
from collections.abc import MutableMapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fdm.sitl.personality import ParamSpec, Personality

PARAM_ID_LEN = 16
_INT_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8,
    mavlink.MAV_PARAM_TYPE_INT8,
    mavlink.MAV_PARAM_TYPE_UINT16,
    mavlink.MAV_PARAM_TYPE_INT16,
    mavlink.MAV_PARAM_TYPE_UINT32,
    mavlink.MAV_PARAM_TYPE_INT32,
}


SYSID_PARAMS = frozenset({"SYSID_THISMAV", "MAV_SYS_ID"})  # published, read only here
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


@dataclass
class _Entry:
    name: str
    param_type: int
    autopilot_key: str | None  # None: a personality parameter held in ParamStore.values


class ParamStore:
    def __init__(
        self,
        personality: Personality,
        sysid: int,
        autopilot_params: MutableMapping[str, float] | None,
        read_only: dict[str, float] | None = None,
    ) -> None:
        """``read_only``: extra integer facts to publish (e.g. SIM_RATE_HZ, the physics rate)."""
        self._bytewise = personality.param_bytewise
        self._autopilot = autopilot_params
        self.values: dict[str, float] = {}
        self._entries: list[_Entry] = []
        self._read_only = set(SYSID_PARAMS)
        for spec in personality.params:
            self._add_personality(spec, sysid)
        for name, value in (read_only or {}).items():
            self.values[name] = float(value)
            self._entries.append(_Entry(name, mavlink.MAV_PARAM_TYPE_INT32, None))
            self._read_only.add(name)
        if autopilot_params is not None:
            taken = {e.name for e in self._entries}
            for key in sorted(autopilot_params):
                name = ("AP_" + key.upper())[:PARAM_ID_LEN]
                if name in taken:
                    continue
                taken.add(name)
                self._entries.append(_Entry(name, mavlink.MAV_PARAM_TYPE_REAL32, key))
        self._index = {e.name: i for i, e in enumerate(self._entries)}

    def _add_personality(self, spec: ParamSpec, sysid: int) -> None:
        value = float(sysid) if spec.name in SYSID_PARAMS else float(spec.default)
        self.values[spec.name] = value
        self._entries.append(_Entry(spec.name, spec.param_type, None))

    def __len__(self) -> int:
        return len(self._entries)

    def index_of(self, name: str) -> int | None:
        return self._index.get(name)

    def get(self, index: int) -> tuple[str, float, int]:
        """(name, value, type) of entry ``index``."""
        e = self._entries[index]
        value = self.values[e.name] if e.autopilot_key is None else float(self._autopilot[e.autopilot_key])  # type: ignore[index]
        return e.name, value, e.param_type

    def set(self, name: str, wire_value: float, wire_type: int) -> int | None:
        """Apply a PARAM_SET; returns the entry index, or None for an unknown name.

        A value that cannot be stored (not finite, an integer parameter outside int32, a value the
        autopilot refuses) leaves the parameter unchanged; the index is still returned, because
        the parameter protocol answers every PARAM_SET with the current value."""
        index = self._index.get(name)
        if index is None:
            return None
        e = self._entries[index]
        value = self.decode(wire_value, wire_type)
        if name in self._read_only or not math.isfinite(value):
            return index
        if e.param_type in _INT_TYPES:
            value = float(round(value))
            if not INT32_MIN <= value <= INT32_MAX:
                return index
        if e.autopilot_key is None:
            self.values[name] = value
        else:
            with contextlib.suppress(KeyError, ValueError, TypeError):  # refused: value unchanged
                self._autopilot[e.autopilot_key] = value  # type: ignore[index]
        return index

    def encode(self, value: float, param_type: int) -> float:
        """The float that goes into PARAM_VALUE.param_value."""
        if self._bytewise and param_type in _INT_TYPES:
            as_int = min(max(int(value), INT32_MIN), INT32_MAX)
            return struct.unpack("<f", struct.pack("<i", as_int))[0]
        return float(value)

    def decode(self, wire_value: float, wire_type: int) -> float:
        """The value a PARAM_SET carries, read as the type the sender declares."""
        if self._bytewise and wire_type in _INT_TYPES:
            return float(struct.unpack("<i", struct.pack("<f", wire_value))[0])
        return float(wire_value)
