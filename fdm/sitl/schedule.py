"""Which telemetry message is due when, in simulated time.

Each streamed message has a default interval, changed by SET_MESSAGE_INTERVAL (µs; -1 stops it,
0 restores the default) or by the older REQUEST_DATA_STREAM (a rate in Hz for a group of messages,
grouped as ArduPilot groups them). Intervals shorter than one physics tick are sent every tick.
Time is simulated seconds, so a lockstep client sees the same stream every run.
"""

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
STREAMED: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.1,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 0.1,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
    M.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: 0.1,
    M.MAVLINK_MSG_ID_SCALED_IMU: 0.1,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.5,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_SIM_STATE: 0.1,
}

STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: (
        M.MAVLINK_MSG_ID_SCALED_IMU,
        M.MAVLINK_MSG_ID_HIGHRES_IMU,
        M.MAVLINK_MSG_ID_SCALED_PRESSURE,
    ),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        M.MAVLINK_MSG_ID_SYS_STATUS,
        M.MAVLINK_MSG_ID_GPS_RAW_INT,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        M.MAVLINK_MSG_ID_BATTERY_STATUS,
    ),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    M.MAV_DATA_STREAM_EXTRA1: (
        M.MAVLINK_MSG_ID_ATTITUDE,
        M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
        M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
        M.MAVLINK_MSG_ID_SIM_STATE,
    ),
    M.MAV_DATA_STREAM_EXTRA3: (M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_HOME_POSITION),
}
STREAM_GROUPS[M.MAV_DATA_STREAM_ALL] = tuple(sorted({m for g in STREAM_GROUPS.values() for m in g}))


class TelemetrySchedule:
    """Per-message intervals and next-due times for one vehicle."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._interval: dict[int, float | None] = dict(STREAMED)
        self._due: dict[int, float] = {msg_id: start_s for msg_id in STREAMED}

    def interval_s(self, msg_id: int) -> float | None:
        return self._interval.get(msg_id)

    def restart(self, now_s: float) -> None:
        """Every stream is due at ``now_s`` again, intervals kept (after a lockstep reset rewinds time)."""
        self._due = dict.fromkeys(self._due, now_s)

    def set_interval_us(self, msg_id: int, interval_us: float, now_s: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics; False when the message is not one we stream."""
        if msg_id not in STREAMED or math.isnan(interval_us):
            return False
        if interval_us < 0:
            self._interval[msg_id] = None
        elif interval_us == 0:
            self._interval[msg_id] = STREAMED[msg_id]
        else:
            self._interval[msg_id] = interval_us * 1e-6
        self._due[msg_id] = now_s
        return True

    def request_stream(self, stream_id: int, rate_hz: int, start: bool, now_s: float) -> bool:
        group = STREAM_GROUPS.get(stream_id)
        if group is None:
            return False
        for msg_id in group:
            if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
                continue
            if not start or rate_hz <= 0:
                self._interval[msg_id] = None
            else:
                self._interval[msg_id] = 1.0 / rate_hz
            self._due[msg_id] = now_s
        return True

    def due(self, now_s: float) -> list[int]:
        """Message ids due at ``now_s``; each is rescheduled one interval on (never bunching up)."""
        out = []
        for msg_id, interval in self._interval.items():
            if interval is None or now_s + 1e-9 < self._due[msg_id]:
                continue
            out.append(msg_id)
            nxt = self._due[msg_id] + interval
            self._due[msg_id] = nxt if nxt > now_s else now_s + interval
        return out
