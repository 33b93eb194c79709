"""One vehicle's MAVLink endpoint: receive, check, dispatch, answer, and stream telemetry.

Everything from the network passes through :meth:`VehicleLink.receive`, which never raises: bytes
that are not a frame, frames with a bad CRC, unknown message ids, packets for another system and
(with a signing key) unsigned, wrongly signed or replayed packets are dropped and counted in
:attr:`VehicleLink.counters`. Handlers then translate requests into :class:`FlightLogic` calls;
every command is idempotent, so a retried duplicate only repeats its COMMAND_ACK.

Lockstep (this project's extension, see docs/sitl.md): COMMAND_LONG ``MAV_CMD_USER_1`` (31010)
with param1 = step number and param2 = physics ticks asks the fleet to advance; the ACK is sent
when the step has run (by the server, through :meth:`ack_step`). ``MAV_CMD_USER_2`` (31011) asks for
a reset of the fleet to new spawn poses (param1-3 north, east, down in metres in the fleet frame,
param4 yaw in radians, param5 and param6 the high and low 16 bits of the seed); it is acknowledged
by the server through :meth:`ack_reset` once every vehicle has asked.
"""

import math
import struct
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fdm.sitl import messages
from fdm.sitl.flight import AttitudeSetpoint, FlightLogic
from fdm.sitl.framing import FrameSplitter, LinkCounters
from fdm.sitl.messages import Snapshot, TelemetryBuilder, euler_from_quaternion
from fdm.sitl.params import ParamStore
from fdm.sitl.personality import Guidance, Personality, ThrustMeaning
from fdm.sitl.schedule import STREAMED, TelemetrySchedule
from fdm.sitl.signing import SignatureChecker, Verdict, now_timestamp, sign_outgoing
from fdm.sitl.spawn import MAX_SPAWN_DISTANCE_M

M = mavlink
COMPONENT_ID = 1
LOCKSTEP_STEP_COMMAND = M.MAV_CMD_USER_1
LOCKSTEP_RESET_COMMAND = M.MAV_CMD_USER_2
MAX_LOCKSTEP_TICKS = 10_000  # one step request may not hold the fleet's thread for long (50 s at 200 Hz)
THRUST_BODY_SET = 32  # ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET
GCS_AUTOPILOTS = {M.MAV_AUTOPILOT_INVALID}
MAX_STATUSTEXT = 50
MAX_MESSAGE_INTERVAL_ID = 0xFFFF  # MESSAGE_INTERVAL.message_id is a uint16
VERDICT_COUNTER = {
    Verdict.UNSIGNED: "unsigned_rejected",
    Verdict.BAD_SIGNATURE: "bad_signature",
    Verdict.REPLAYED: "replayed",
}

# (step number, ticks, link) -> None; the server collects step requests from every vehicle
StepRequest = Callable[[int, int, "VehicleLink"], None]
# ((north, east, down, yaw), seed, link) -> None; the server collects reset requests likewise
ResetRequest = Callable[[tuple[float, float, float, float], int, "VehicleLink"], None]


class VehicleLink:
    def __init__(
        self,
        sysid: int,
        personality: Personality,
        flight: FlightLogic,
        params: ParamStore,
        telemetry: TelemetryBuilder,
        signing_key: bytes | None,
        send: Callable[[bytes], None],
        step_request: StepRequest | None = None,
        reset_request: ResetRequest | None = None,
    ) -> None:
        self.sysid = sysid
        self.personality = personality
        self.flight = flight
        self.params = params
        self.counters = LinkCounters()
        self.codec = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=COMPONENT_ID)
        self._decoder = mavlink.MAVLink(None)  # never holds the key: signatures are checked here, per verdict
        self._signs = signing_key is not None
        if signing_key is not None:
            sign_outgoing(self.codec, signing_key)
        self.telemetry = telemetry
        telemetry.codec = self.codec
        self.schedule = TelemetrySchedule()
        self._checker = SignatureChecker(signing_key)
        self._send_bytes = send
        self._step_request = step_request
        self._reset_request = reset_request
        self._splitters: dict[object, FrameSplitter] = {}
        self._snapshot: Snapshot | None = None
        self._after_ack: list[mavlink.MAVLink_message] = []
        self._param_cursor: int | None = None  # next index of a running PARAM_REQUEST_LIST
        self._lockstep_reply_to = (0, 0)  # (system, component) of the last lockstep request
        self._handlers: dict[int, Callable[[mavlink.MAVLink_message], None]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self._on_heartbeat,
            M.MAVLINK_MSG_ID_COMMAND_LONG: self._on_command_long,
            M.MAVLINK_MSG_ID_COMMAND_INT: self._on_command_int,
            M.MAVLINK_MSG_ID_SET_MODE: self._on_set_mode,
            M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: self._on_set_attitude_target,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._on_param_request_list,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._on_param_request_read,
            M.MAVLINK_MSG_ID_PARAM_SET: self._on_param_set,
            M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: self._on_mission_request_list,
            M.MAVLINK_MSG_ID_MISSION_COUNT: self._on_mission_count,
            M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: self._on_mission_clear_all,
            M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: self._on_request_data_stream,
            M.MAVLINK_MSG_ID_TIMESYNC: self._on_timesync,
        }

    # ---- inbound ------------------------------------------------------------------------------

    def receive(self, peer: object, data: bytes, datagram: bool) -> bool:
        """Bytes from one peer (a TCP connection or a UDP datagram); never raises. True when at
        least one frame in them passed the signature check (every frame does without a key)."""
        splitter = self._splitters.get(peer)
        if splitter is None:
            if len(self._splitters) > 64:
                self._splitters.clear()
            splitter = self._splitters[peer] = FrameSplitter(self._decoder, self.counters)
        try:
            frames = splitter.feed(data)
        except Exception:  # defensive: framing must never take the vehicle down
            self.counters.garbage_bytes += len(data)
            frames = []
        if datagram:
            splitter.end_of_datagram()
        accepted = False
        for msg in frames:
            accepted = self._dispatch(msg) or accepted
        return accepted

    def _dispatch(self, msg: mavlink.MAVLink_message) -> bool:
        """Act on one frame; False when its signature was refused."""
        verdict = self._checker.check(msg)
        if verdict is not Verdict.ACCEPTED:
            name = VERDICT_COUNTER[verdict]
            setattr(self.counters, name, getattr(self.counters, name) + 1)
            return False
        target_sys = getattr(msg, "target_system", 0)
        target_comp = getattr(msg, "target_component", 0)
        if target_sys not in (0, self.sysid) or target_comp not in (0, COMPONENT_ID):
            self.counters.wrong_target += 1
            return True
        name = msg.get_type()
        self.counters.by_type[name] = self.counters.by_type.get(name, 0) + 1
        handler = self._handlers.get(msg.get_msgId())
        if handler is None:
            return True
        try:
            handler(msg)
        except Exception:  # a valid frame with absurd field values must not stop the vehicle
            self.counters.by_type["handler_error"] = self.counters.by_type.get("handler_error", 0) + 1
        return True

    # ---- outbound -----------------------------------------------------------------------------

    def send(self, msg: mavlink.MAVLink_message) -> None:
        """Pack and send; a field the message cannot carry (e.g. a diverged vehicle's NaN state) is
        counted in ``counters.tx_errors`` and the message dropped, never raised."""
        if self._signs:  # the signing clock follows real time, not one tick per frame (pymavlink's)
            self.codec.signing.timestamp = max(self.codec.signing.timestamp, now_timestamp())
        try:
            buf = msg.pack(self.codec)
        except (struct.error, ValueError, OverflowError, TypeError):
            self.counters.tx_errors += 1
            return
        self.codec.seq = (self.codec.seq + 1) % 256
        self._send_bytes(bytes(buf))

    def heartbeat(self) -> mavlink.MAVLink_message:
        p, f = self.personality, self.flight
        armed = f.autopilot.armed
        if self._snapshot is not None and self._snapshot.crashed:
            status = M.MAV_STATE_CRITICAL if armed else M.MAV_STATE_EMERGENCY
        elif f.failsafe is not None and armed:
            status = M.MAV_STATE_CRITICAL
        else:
            status = M.MAV_STATE_ACTIVE if armed else M.MAV_STATE_STANDBY
        return self.codec.heartbeat_encode(
            M.MAV_TYPE_QUADROTOR, p.autopilot, p.base_mode(f.mode, armed), p.custom_mode(f.mode), status
        )

    def stream(self, snapshot: Snapshot) -> None:
        """Send whatever telemetry and status text is due at ``snapshot.time_s``."""
        self._snapshot = snapshot
        if self.flight.target_timed_out(snapshot.time_s):  # ATTITUDE_TARGET shows what is flown
            self.telemetry.set_target((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.5, self.telemetry.target_mask)
        while self.flight.statustext:
            severity, text = self.flight.statustext.popleft()
            self.send(self.codec.statustext_encode(severity, text.encode("utf-8")[:MAX_STATUSTEXT]))
        for msg_id in self.schedule.due(snapshot.time_s):
            self._send_message(msg_id, snapshot)
        if self._param_cursor is not None:
            self._continue_param_list()

    def send_heartbeat_now(self) -> None:
        self.send(self.heartbeat())

    def _send_message(self, msg_id: int, s: Snapshot) -> None:
        try:
            msg = self._build_message(msg_id, s)
        except (ValueError, OverflowError, TypeError):  # e.g. int(NaN) of a diverged vehicle
            self.counters.tx_errors += 1
            return
        if msg is not None:
            self.send(msg)

    def _build_message(self, msg_id: int, s: Snapshot) -> mavlink.MAVLink_message | None:
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat()
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self._autopilot_version()
        if msg_id == M.MAVLINK_MSG_ID_SYS_STATUS:
            return self.telemetry.sys_status(s, prearm_ok=not self.flight.prearm_failure())
        if msg_id == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return self.telemetry.extended_sys_state(s, self._landed_state(s))
        builder = self.telemetry.builders.get(msg_id)
        return builder(s) if builder is not None else None

    def _landed_state(self, s: Snapshot) -> int:
        guidance = self.personality.guidance(self.flight.mode)
        if s.landed or not s.armed:
            return M.MAV_LANDED_STATE_ON_GROUND
        if self.flight.takeoff_target_m is not None:
            return M.MAV_LANDED_STATE_TAKEOFF
        if guidance is Guidance.LAND:
            return M.MAV_LANDED_STATE_LANDING
        return M.MAV_LANDED_STATE_IN_AIR

    def _autopilot_version(self) -> mavlink.MAVLink_message:
        uid = 0x5541_564E_0000_0000 + self.sysid  # "UAVN" + system id
        return self.codec.autopilot_version_encode(
            self.personality.capabilities, self.personality.flight_sw_version, 0, 0, 0,
            [0] * 8, [0] * 8, [0] * 8, 0, 0, uid,
        )  # fmt: skip

    # ---- handlers -----------------------------------------------------------------------------

    def _now(self) -> float:
        return self._snapshot.time_s if self._snapshot is not None else 0.0

    def _on_heartbeat(self, msg: mavlink.MAVLink_message) -> None:
        if msg.autopilot in GCS_AUTOPILOTS or msg.type == M.MAV_TYPE_GCS:
            self.flight.gcs_heartbeat(self._now())

    def _on_command_long(self, msg: mavlink.MAVLink_message) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._command(msg, msg.command, params)

    def _on_command_int(self, msg: mavlink.MAVLink_message) -> None:
        x = msg.x / 1e7 if msg.x else math.nan
        y = msg.y / 1e7 if msg.y else math.nan
        params = (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)
        self._command(msg, msg.command, params)

    def _ack(self, msg: mavlink.MAVLink_message, command: int, result: int, result_param2: int = 0) -> None:
        header = msg.get_header()
        self.counters.acks_sent += 1
        self.send(
            self.codec.command_ack_encode(
                command, result, 0, result_param2, header.srcSystem, header.srcComponent
            )
        )

    def _command(self, msg: mavlink.MAVLink_message, command: int, p: tuple[float, ...]) -> None:
        if command == LOCKSTEP_STEP_COMMAND:
            self._lockstep_request(msg, p)
            return
        if command == LOCKSTEP_RESET_COMMAND:
            self._lockstep_reset_request(msg, p)
            return
        self._after_ack = []
        try:
            result = self._execute(command, p)
        except (ValueError, OverflowError, TypeError):  # absurd parameter values
            result = M.MAV_RESULT_DENIED
        self._ack(msg, command, result)
        for reply in self._after_ack:  # requested messages follow their ACK, as ArduPilot sends them
            self.send(reply)

    def _execute(self, command: int, p: tuple[float, ...]) -> int:
        f = self.flight
        refused = self.personality.arm_failed_result
        if command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            force = _is_int(p[1]) and int(p[1]) in self.personality.force_magic
            if p[0] == 1:
                ok, _ = f.request_arm(force)
            elif p[0] == 0:
                ok, _ = f.request_disarm(force)
            else:
                return M.MAV_RESULT_DENIED
            return M.MAV_RESULT_ACCEPTED if ok else refused
        if command == M.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return M.MAV_RESULT_DENIED
            mode = self.personality.mode_from_command(p[1], p[2])
            if mode is None:
                return M.MAV_RESULT_DENIED
            ok, _ = f.request_mode(mode)
            return M.MAV_RESULT_ACCEPTED if ok else refused
        if command == M.MAV_CMD_NAV_TAKEOFF:
            ok, _ = f.request_takeoff(p[6], self.telemetry.home.alt_m)
            return M.MAV_RESULT_ACCEPTED if ok else refused
        if command == M.MAV_CMD_NAV_LAND:
            ok, _ = f.request_land()
            return M.MAV_RESULT_ACCEPTED if ok else refused
        if command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not _is_int(p[0]):
                return M.MAV_RESULT_DENIED
            ok = self.schedule.set_interval_us(int(p[0]), p[1], self._now())
            return M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED
        if command == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            return self._message_interval(p[0])
        if command in (
            M.MAV_CMD_REQUEST_MESSAGE,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            M.MAV_CMD_GET_HOME_POSITION,
        ):
            msg_id = {
                M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                M.MAV_CMD_GET_HOME_POSITION: M.MAVLINK_MSG_ID_HOME_POSITION,
            }.get(command, p[0])
            return self._request_message(msg_id)
        return M.MAV_RESULT_UNSUPPORTED

    def _request_message(self, msg_id: float) -> int:
        if not _is_int(msg_id) or self._snapshot is None:
            return M.MAV_RESULT_DENIED
        reply = self._build_message(int(msg_id), self._snapshot)
        if reply is None:
            return M.MAV_RESULT_UNSUPPORTED
        self._after_ack.append(reply)
        return M.MAV_RESULT_ACCEPTED

    def _message_interval(self, msg_id: float) -> int:
        if not _is_int(msg_id) or not 0 <= msg_id <= MAX_MESSAGE_INTERVAL_ID:
            return M.MAV_RESULT_DENIED
        msg_id = int(msg_id)
        interval = self.schedule.interval_s(msg_id)
        if msg_id not in STREAMED:
            interval_us = 0
        elif interval is None:
            interval_us = -1
        else:  # MESSAGE_INTERVAL.interval_us is an int32: absurdly long intervals read as the longest
            interval_us = min(round(interval * 1e6), 2**31 - 1)
        self._after_ack.append(self.codec.message_interval_encode(msg_id, interval_us))
        return M.MAV_RESULT_ACCEPTED

    def _lockstep_request(self, msg: mavlink.MAVLink_message, p: tuple[float, ...]) -> None:
        ticks_ok = _is_int(p[1]) and 1 <= p[1] <= MAX_LOCKSTEP_TICKS
        if self._step_request is None or not _is_int(p[0]) or not ticks_ok:
            self._ack(msg, LOCKSTEP_STEP_COMMAND, M.MAV_RESULT_DENIED)
            return
        header = msg.get_header()
        self._lockstep_reply_to = (header.srcSystem, header.srcComponent)
        self._step_request(int(p[0]), int(p[1]), self)

    def ack_step(self, step: int, result: int) -> None:
        """Answer a lockstep step request once the step has run (or was refused)."""
        self.send(
            self.codec.command_ack_encode(
                LOCKSTEP_STEP_COMMAND, result, 0, step & 0x7FFFFFFF, *self._lockstep_reply_to
            )
        )

    def _lockstep_reset_request(self, msg: mavlink.MAVLink_message, p: tuple[float, ...]) -> None:
        seed_parts_ok = all(_is_int(v) and 0 <= v < 2**16 for v in p[4:6])
        pose_ok = all(map(math.isfinite, p[:4])) and max(map(abs, p[:3])) <= MAX_SPAWN_DISTANCE_M
        if self._reset_request is None or not seed_parts_ok or not pose_ok:
            self._ack(msg, LOCKSTEP_RESET_COMMAND, M.MAV_RESULT_DENIED)
            return
        header = msg.get_header()
        self._lockstep_reply_to = (header.srcSystem, header.srcComponent)
        self._reset_request((p[0], p[1], p[2], p[3]), (int(p[4]) << 16) | int(p[5]), self)

    def ack_reset(self, result: int) -> None:
        """Answer a lockstep reset request once the fleet was reset (or the request was refused)."""
        ack = self.codec.command_ack_encode(LOCKSTEP_RESET_COMMAND, result, 0, 0, *self._lockstep_reply_to)
        self.send(ack)

    def restart_streams(self, now_s: float) -> None:
        """After a lockstep reset: streams due again from ``now_s``, the flight logic's memory cleared."""
        self.schedule.restart(now_s)
        self.flight.restart()

    def _on_set_mode(self, msg: mavlink.MAVLink_message) -> None:
        # SET_MODE has no ACK message of its own: ArduPilot answers with a COMMAND_ACK whose command
        # is the message id (11), PX4 turns it into DO_SET_MODE and acknowledges that (176)
        if not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = M.MAV_RESULT_DENIED
        else:
            mode = self.personality.mode_from_custom(msg.custom_mode)
            ok = mode is not None and self.flight.request_mode(mode)[0]
            result = M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED
        self._ack(msg, self.personality.set_mode_ack_command, result)

    def _on_set_attitude_target(self, msg: mavlink.MAVLink_message) -> None:
        mask = msg.type_mask
        now = self._now()
        q = tuple(float(v) for v in msg.q)
        if mask & M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE or not all(map(math.isfinite, q)):
            roll = pitch = 0.0
            yaw = None
        else:
            roll, pitch, yaw_angle = euler_from_quaternion(q)  # type: ignore[arg-type]
            yaw = None if not mask & M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE else yaw_angle
        yaw_rate = 0.0 if mask & M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE else float(msg.body_yaw_rate)
        if mask & M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
            hover = self.params.values.get("MPC_THR_HOVER", 0.5)
            thrust_in = 0.5 if self.personality.thrust is ThrustMeaning.CLIMB_RATE else float(hover)
        elif mask & THRUST_BODY_SET and getattr(msg, "thrust_body", None) is not None:
            thrust_in = -float(msg.thrust_body[2])  # dialects without the extension fall back to thrust
        else:
            thrust_in = float(msg.thrust)
        if not all(map(math.isfinite, (roll, pitch, yaw_rate, thrust_in))):
            return
        climb, thrust = self.personality.vertical_demand(thrust_in, self.params.values)
        self.flight.accept_setpoint(AttitudeSetpoint(roll, pitch, yaw, yaw_rate, climb, thrust, now))
        target_q = messages.quaternion((roll, pitch, yaw if yaw is not None else 0.0))  # type: ignore[arg-type]
        self.telemetry.set_target(target_q, (0.0, 0.0, yaw_rate), thrust_in, mask)

    def _param_value(self, index: int) -> mavlink.MAVLink_message:
        name, value, ptype = self.params.get(index)
        wire = self.params.encode(value, ptype)
        return self.codec.param_value_encode(name.encode("ascii"), wire, ptype, len(self.params), index)

    def _on_param_request_list(self, msg: mavlink.MAVLink_message) -> None:
        self._param_cursor = 0
        self._continue_param_list()

    def _continue_param_list(self) -> None:
        """Send the table in slices so a long list never floods one tick."""
        assert self._param_cursor is not None
        end = min(self._param_cursor + 20, len(self.params))
        for index in range(self._param_cursor, end):
            self.send(self._param_value(index))
        self._param_cursor = None if end >= len(self.params) else end

    def _on_param_request_read(self, msg: mavlink.MAVLink_message) -> None:
        if msg.param_index >= 0:
            index = msg.param_index if msg.param_index < len(self.params) else None
        else:
            index = self.params.index_of(_param_name(msg.param_id))
        if index is not None:
            self.send(self._param_value(index))

    def _on_param_set(self, msg: mavlink.MAVLink_message) -> None:
        index = self.params.set(_param_name(msg.param_id), msg.param_value, msg.param_type)
        if index is not None:
            self.send(self._param_value(index))

    def _on_mission_request_list(self, msg: mavlink.MAVLink_message) -> None:
        header = msg.get_header()
        self.send(self.codec.mission_count_encode(header.srcSystem, header.srcComponent, 0, msg.mission_type))

    def _on_mission_count(self, msg: mavlink.MAVLink_message) -> None:
        header = msg.get_header()
        self.send(
            self.codec.mission_ack_encode(
                header.srcSystem, header.srcComponent, M.MAV_MISSION_UNSUPPORTED, msg.mission_type
            )
        )

    def _on_mission_clear_all(self, msg: mavlink.MAVLink_message) -> None:
        header = msg.get_header()
        self.send(
            self.codec.mission_ack_encode(
                header.srcSystem, header.srcComponent, M.MAV_MISSION_ACCEPTED, msg.mission_type
            )
        )

    def _on_request_data_stream(self, msg: mavlink.MAVLink_message) -> None:
        self.schedule.request_stream(
            msg.req_stream_id, msg.req_message_rate, bool(msg.start_stop), self._now()
        )

    def _on_timesync(self, msg: mavlink.MAVLink_message) -> None:
        if msg.tc1 == 0:
            self.send(self.codec.timesync_encode(time.monotonic_ns(), msg.ts1))


def _is_int(value: float) -> bool:
    return math.isfinite(value) and float(value).is_integer()


def _param_name(raw: bytes | str) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]
