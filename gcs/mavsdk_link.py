"""A link to a PX4-style vehicle through MAVSDK (``backend: mavsdk`` in the mission).

MAVSDK does the protocol work here: discovery, its own GCS heartbeat, command retries and ACKs
(Action: arm, disarm, land, hold), the offboard setpoint stream (Offboard: set_attitude, start).
Telemetry comes from MAVSDK's MavlinkDirect plugin as named fields, which are exactly the MAVLink
field names, so the estimator, the health checks and the tlog see the same messages as on the
pymavlink link. Offboard attitude setpoints carry an absolute yaw, so a yaw-rate demand is
integrated into a yaw setpoint kept within a bounded lead of the vehicle's yaw.

What this backend cannot do, it refuses rather than fakes: ArduPilot modes (GUIDED_NOGPS) and
signing are pymavlink-only; MAVSDK hides sequence numbers, so link quality is not known (NaN).
"""

import json
import math
import threading
import time
from typing import Any

from gcs.clock import MissionClock
from gcs.link import CommandError, LinkError, ModeLike, TelemetryLink, mavlink

# An attitude controller turns a yaw error e at K * e (PX4's MC_YAW_P is 2.8 /s, the SITL's 2 /s), so
# flying the contract's 1.5 rad/s takes a lead of 1.5 / K: 0.75 rad on the SITL. A lead capped at
# 0.5 rad held the SITL vehicle to 0.86 rad/s, which made the scripted controller spiral out of the
# fence near its target; 1 rad is enough for any yaw gain from 1.5 /s up.
MAX_YAW_LEAD_RAD = 1.0
_OFFBOARD_MODES = {"OFFBOARD"}


def integrated_yaw_setpoint(
    setpoint_rad: float, yaw_rad: float, yaw_rate_rad_s: float, elapsed_s: float
) -> float:
    """The absolute yaw setpoint that carries a yaw-rate demand: the previous setpoint advanced by
    the demand, kept within ``MAX_YAW_LEAD_RAD`` of the vehicle's yaw so it cannot wind up."""
    lead = math.remainder(setpoint_rad - yaw_rad, math.tau) + yaw_rate_rad_s * elapsed_s
    return yaw_rad + max(-MAX_YAW_LEAD_RAD, min(MAX_YAW_LEAD_RAD, lead))


class DirectMessage:
    """A MAVLink message from MAVSDK's MavlinkDirect JSON, with the pymavlink accessors we use."""

    def __init__(self, raw: Any) -> None:
        self._fields = json.loads(raw.fields_json)
        self._name = raw.message_name
        self._system = raw.system_id
        self._component = raw.component_id
        self.__dict__.update(self._fields)

    def get_type(self) -> str:
        return self._name

    def get_msgId(self) -> int:
        return int(self._fields.get("message_id", -1))

    def get_srcSystem(self) -> int:
        return self._system

    def get_srcComponent(self) -> int:
        return self._component

    def get_seq(self) -> int | None:
        return None

    def get_msgbuf(self) -> bytes | None:
        """The frame re-encoded by pymavlink (for the tlog), or None if it cannot be rebuilt."""
        cls = mavlink.mavlink_map.get(self.get_msgId())
        if cls is None:
            return None
        try:
            values = []
            for name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
                value = self._fields[name]
                values.append(value.encode() if kind == "char" and isinstance(value, str) else value)
            encoder = mavlink.MAVLink(None, srcSystem=self._system, srcComponent=self._component)
            return bytes(cls(*values).pack(encoder))
        except Exception:  # a field pymavlink packs differently: no tlog record, never a failure
            return None


class MavsdkLink(TelemetryLink):
    """Same interface as :class:`gcs.link.MavlinkLink`, on MAVSDK (``udpin://HOST:PORT`` etc.)."""

    def __init__(self, name: str, url: str, system_id: int, clock: MissionClock, *, tlog_path=None) -> None:
        super().__init__(name, url, system_id, clock, tlog_path)
        self.counters.sequence_known = False
        self._sdk: Any = None
        self._action: Any = None
        self._offboard: Any = None
        self._param: Any = None
        self._direct: Any = None
        self._lock = threading.Lock()
        self._yaw_setpoint: float | None = None
        self._last_setpoint_at: float | None = None

    def open(self, timeout_s: float) -> None:
        import mavsdk
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.mavlink_direct import MavlinkDirect
        from mavsdk.plugins.offboard import Offboard
        from mavsdk.plugins.param import Param

        self._sdk = mavsdk.Mavsdk(
            mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        )
        result = self._sdk.add_any_connection(self.url)
        if result != mavsdk.ConnectionResult.SUCCESS:
            raise LinkError(f"{self.name}: MAVSDK cannot open {self.url} ({result.name})")
        deadline = self.clock.now() + timeout_s
        system = None
        while system is None:
            system = next(
                (
                    s
                    for s in self._sdk.get_systems()
                    if s.get_system_id() == self.system_id and s.has_autopilot()
                ),
                None,
            )
            if system is None:
                if self.clock.now() > deadline:
                    raise LinkError(f"{self.name}: MAVSDK found no system {self.system_id} on {self.url}")
                time.sleep(0.1)
        self._action = Action(system)
        self._offboard = Offboard(system)
        self._param = Param(system)
        self._direct = MavlinkDirect(system)
        self._direct.subscribe_message("", self._on_direct)

    def _on_direct(self, raw: Any, _user_data: Any = None) -> None:
        try:
            self._accept(DirectMessage(raw))
        except Exception:  # MAVSDK calls us from its own thread: never let it see an exception
            self.counters.bad_frames += 1

    def close(self) -> None:
        if self._sdk is not None:
            try:
                self._sdk.destroy()
            except Exception:
                self.counters.bad_frames += 1
            self._sdk = None
        if self._tlog is not None:
            self._tlog.close()

    def request_streams(self, rates_hz: dict[str, float]) -> list[str]:
        """SET_MESSAGE_INTERVAL for each message, sent through MavlinkDirect (MAVSDK's telemetry
        plugin has no per-message rates for most of these); no ACK is awaited, so it is sent twice."""
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        for message_type, rate in rates_hz.items():
            fields = {
                "target_system": self.system_id,
                "target_component": 1,
                "command": mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                "confirmation": 0,
                "param1": float(getattr(mavlink, f"MAVLINK_MSG_ID_{message_type}")),
                "param2": 1e6 / rate,
                **{f"param{k}": 0.0 for k in range(3, 8)},
            }
            message = MavlinkMessage("COMMAND_LONG", 0, 0, self.system_id, 1, json.dumps(fields))
            for _ in range(2):
                try:
                    self._direct.send_message(message)
                except Exception:
                    self.counters.bad_frames += 1
        return ["unacknowledged SET_MESSAGE_INTERVAL via MAVSDK"]

    def read_param(self, name: str, timeout_s: float) -> float | None:
        try:
            return float(self._param.get_param_float(name))
        except Exception:
            return None

    def _call(self, what: str, function) -> None:
        try:
            with self._lock:
                function()
        except Exception as exc:  # MAVSDK raises ActionError/OffboardError with a result code
            raise CommandError(self.name, what, f"failed in MAVSDK: {exc}") from None

    def set_mode(self, mode: ModeLike) -> None:
        if mode.name in _OFFBOARD_MODES:
            self._call("offboard start", self._offboard.start)
        elif mode.name == "AUTO.LAND":
            self._call("land", self._action.land)
        elif mode.name == "AUTO.LOITER":
            self._call("hold", self._action.hold)
        else:
            raise CommandError(
                self.name, f"mode {mode.name}", "is not available on the mavsdk backend (PX4 only)"
            )

    def arm(self) -> None:
        self._call("arm", self._action.arm)

    def disarm(self) -> None:
        self._call("disarm", self._action.disarm)

    def send_attitude(
        self, roll_rad: float, pitch_rad: float, yaw_rad: float, yaw_rate_rad_s: float, thrust: float
    ) -> None:
        from mavsdk.plugins.offboard import Attitude

        now = self.clock.now()
        if self._yaw_setpoint is None or self._last_setpoint_at is None:
            self._yaw_setpoint = yaw_rad
        else:
            elapsed_s = now - self._last_setpoint_at
            self._yaw_setpoint = integrated_yaw_setpoint(
                self._yaw_setpoint, yaw_rad, yaw_rate_rad_s, elapsed_s
            )
        self._last_setpoint_at = now
        setpoint = Attitude(
            math.degrees(roll_rad), math.degrees(pitch_rad), math.degrees(self._yaw_setpoint), float(thrust)
        )
        try:
            self._offboard.set_attitude(setpoint)
        except Exception:
            self.counters.bad_frames += 1
