"""One MAVLink link to one vehicle, on pymavlink: receive thread, 1 Hz GCS heartbeat, commands.

pymavlink is the codec and the transport; the threads, the ACK waits and the bookkeeping are ours.
Every command registers its ACK wait *before* it is sent (so a fast ACK is never missed), is retried
with an incremented ``confirmation`` and fails with a :class:`CommandError` that names the vehicle.
Anything that arrives from the network is parsed defensively: a malformed frame, a message from
another system or an exception in a subscriber is counted, never fatal.
"""

import collections
import contextlib
import dataclasses
import math
import os
import statistics
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, Protocol

from gcs.clock import MissionClock
from gcs.tlog import TlogWriter

os.environ.setdefault("MAVLINK20", "1")  # signing and extension fields need MAVLink 2

from pymavlink import mavutil

mavlink = mavutil.mavlink

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER
AUTOPILOT_COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1

Message = Any  # a pymavlink MAVLink_message; pymavlink has no useful static types
Subscriber = Callable[[Message], None]

# REQUEST_DATA_STREAM groups (ArduPilot's legacy scheme) that carry each message we ask for.
_LEGACY_STREAM_OF = {
    "HIGHRES_IMU": mavlink.MAV_DATA_STREAM_RAW_SENSORS,
    "SCALED_IMU": mavlink.MAV_DATA_STREAM_RAW_SENSORS,
    "RAW_IMU": mavlink.MAV_DATA_STREAM_RAW_SENSORS,
    "GPS_RAW_INT": mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,  # ArduPilot's group, and the SITL's
    "SCALED_PRESSURE": mavlink.MAV_DATA_STREAM_RAW_SENSORS,
    "SYS_STATUS": mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
    "EXTENDED_SYS_STATE": mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
    "GLOBAL_POSITION_INT": mavlink.MAV_DATA_STREAM_POSITION,
    "LOCAL_POSITION_NED": mavlink.MAV_DATA_STREAM_POSITION,
    "ATTITUDE": mavlink.MAV_DATA_STREAM_EXTRA1,
    "SIM_STATE": mavlink.MAV_DATA_STREAM_EXTRA1,
    "ATTITUDE_TARGET": mavlink.MAV_DATA_STREAM_EXTRA1,
}


def _legacy_stream_of(message_type: str) -> int:
    return _LEGACY_STREAM_OF.get(message_type, mavlink.MAV_DATA_STREAM_ALL)


class ModeLike(Protocol):
    """A flight mode as DO_SET_MODE parameters and the HEARTBEAT custom_mode (gcs.conventions)."""

    name: str
    params: tuple[float, float, float]
    custom_mode: int


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of ZYX Euler angles, as SET_ATTITUDE_TARGET wants it."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


class CommandError(Exception):
    """A command a vehicle refused, or never acknowledged after every retry."""

    def __init__(self, vehicle: str, command: str, reason: str) -> None:
        super().__init__(f"{vehicle}: {command} {reason}")
        self.vehicle = vehicle
        self.command = command
        self.reason = reason


class LinkError(Exception):
    """A link that could not be opened or saw no heartbeat in time."""


def command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD {command}"


def result_name(result: int) -> str:
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT {result}"


def read_signing_key(path: str | Path) -> bytes:
    """A 32-byte MAVLink 2 signing key from a file: 64 hex digits, else the SHA-256 of its text."""
    import hashlib

    text = Path(path).read_text(encoding="utf-8").strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    return key if len(key) == 32 else hashlib.sha256(text.encode("utf-8")).digest()


@dataclasses.dataclass
class LinkCounters:
    """What the link saw: frames from our vehicle, frames it lost (sequence gaps), bad bytes."""

    received: int = 0
    lost: int = 0
    bad_frames: int = 0
    foreign: int = 0
    subscriber_errors: int = 0
    sent: int = 0
    acks_presumed: int = 0  # commands never acknowledged whose effect the HEARTBEAT showed
    sequence_known: bool = True

    @property
    def quality(self) -> float:
        """Fraction of the vehicle's frames that arrived, from MAVLink sequence numbers (NaN when
        the client library hides them, as MAVSDK does)."""
        if not self.sequence_known:
            return math.nan
        total = self.received + self.lost
        return self.received / total if total else 0.0


class AckWaiter:
    """COMMAND_ACKs for one command id as they arrive: (result, result_param2) in order."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.results: collections.deque[tuple[int, int]] = collections.deque()


class RoundTripTimer:
    """The link's round-trip time from MAVLink TIMESYNC (timesync protocol v2): a request carries
    ``tc1 = 0`` and ``ts1`` = our monotonic nanoseconds; the vehicle answers with its own time in
    ``tc1`` (never 0) and our ``ts1`` mirrored, so ``now - ts1`` is one round trip.

    Only replies to a request still pending count, each once (a duplicated frame is not a second
    sample); a round trip below 0 or above ``MAX_S`` is a broken clock or a stale echo and is dropped.
    The estimate is the median of the last samples, so one frame held up in a queue does not move it.
    Thread-safe: requests go out on the heartbeat thread, replies arrive on the receive thread.
    """

    MAX_S = 5.0

    def __init__(self, samples: int = 10, pending: int = 8) -> None:
        self._pending: collections.deque[int] = collections.deque(maxlen=pending)
        self._samples: collections.deque[float] = collections.deque(maxlen=samples)
        self._lock = threading.Lock()

    def request(self, now_ns: int) -> int:
        """Remember a request sent at ``now_ns`` (before it is sent); its ``ts1``."""
        with self._lock:
            self._pending.append(now_ns)
        return now_ns

    def reply(self, tc1: int, ts1: int, now_ns: int) -> bool:
        """Take one TIMESYNC from the vehicle; True when it gave a round-trip sample."""
        if tc1 == 0:  # the vehicle's own request, not an answer to ours
            return False
        with self._lock:
            if ts1 not in self._pending:
                return False
            self._pending.remove(ts1)
            rtt_s = (now_ns - ts1) / 1e9
            if not 0.0 <= rtt_s <= self.MAX_S:
                return False
            self._samples.append(rtt_s)
            return True

    @property
    def seconds(self) -> float:
        """Median round trip of the recent samples, wall seconds (NaN before the first)."""
        with self._lock:
            return statistics.median(self._samples) if self._samples else math.nan


class TelemetryLink:
    """The receive side every link backend shares: the latest message of each type, subscribers,
    COMMAND_ACK waiters, sequence-gap counting, the tlog, and what the vehicle logic reads from
    the telemetry (mode, armed, landed state, pre-arm). Subclasses own the transport."""

    def __init__(
        self, name: str, url: str, system_id: int, clock: MissionClock, tlog_path: Path | None
    ) -> None:
        self.name = name
        self.url = url
        self.system_id = system_id
        self.clock = clock
        self.counters = LinkCounters()
        self._tlog = TlogWriter(tlog_path) if tlog_path is not None else None
        self._state_lock = threading.Lock()
        self._subscribers: dict[str, list[Subscriber]] = collections.defaultdict(list)
        self._latest: dict[str, Message] = {}
        self._latest_at: dict[str, float] = {}
        self._ack_waiters: dict[int, list[AckWaiter]] = collections.defaultdict(list)
        self._last_seq: int | None = None
        self._heartbeat_seen = threading.Event()
        self._last_frame_at: float | None = None

    @property
    def rtt_s(self) -> float:
        """Round-trip time to the vehicle in mission seconds, NaN when the backend does not
        measure it (the MAVSDK link sends no TIMESYNC)."""
        return math.nan

    def subscribe(self, message_type: str, callback: Subscriber) -> None:
        """Call ``callback(msg)`` on the receive thread for every ``message_type`` from the vehicle."""
        with self._state_lock:
            self._subscribers[message_type].append(callback)

    def latest(self, message_type: str) -> Message | None:
        with self._state_lock:
            return self._latest.get(message_type)

    def age_s(self, message_type: str) -> float:
        """Mission seconds since the last ``message_type`` arrived (infinity if never)."""
        with self._state_lock:
            at = self._latest_at.get(message_type)
        return float("inf") if at is None else self.clock.now() - at

    def silence_s(self) -> float:
        """Mission seconds since any frame from the vehicle arrived (infinity if none ever did).

        Telemetry flows at tens of hertz, so silence is a far quicker and surer sign of a lost link
        on a lossy radio than missing 1 Hz heartbeats."""
        at = self._last_frame_at
        return float("inf") if at is None else self.clock.now() - at

    def wait_heartbeat(self, timeout_s: float) -> Message:
        if not self.clock.wait(self._heartbeat_seen, timeout_s):
            raise LinkError(f"{self.name}: no HEARTBEAT from system {self.system_id} on {self.url}")
        heartbeat = self.latest("HEARTBEAT")
        assert heartbeat is not None
        return heartbeat

    def _accept(self, msg: Message) -> None:
        message_type = msg.get_type()
        if message_type in ("BAD_DATA", "BAD_SIGNATURE") or msg.get_msgId() < 0:
            self.counters.bad_frames += 1
            return
        if msg.get_srcSystem() != self.system_id:
            self.counters.foreign += 1
            return
        seq = msg.get_seq()
        if seq is not None:
            self._count_sequence(seq)
        else:
            self.counters.received += 1
        self._last_frame_at = self.clock.now()
        frame = msg.get_msgbuf()
        if self._tlog is not None and frame:
            self._tlog.write(frame)
        if message_type == "HEARTBEAT" and msg.get_srcComponent() != AUTOPILOT_COMPONENT_ID:
            return
        with self._state_lock:
            self._latest[message_type] = msg
            self._latest_at[message_type] = self.clock.now()
            callbacks = list(self._subscribers.get(message_type, ()))
            waiters = list(self._ack_waiters.get(msg.command, ())) if message_type == "COMMAND_ACK" else []
        if message_type == "HEARTBEAT":
            self._heartbeat_seen.set()
        for waiter in waiters:
            waiter.results.append((msg.result, getattr(msg, "result_param2", 0)))
            waiter.event.set()
        for callback in callbacks:
            try:
                callback(msg)
            except Exception:
                self.counters.subscriber_errors += 1

    def _count_sequence(self, seq: int) -> None:
        if self._last_seq is not None:
            self.counters.lost += (seq - self._last_seq - 1) % 256
        self._last_seq = seq
        self.counters.received += 1

    def autopilot_type(self, timeout_s: float) -> int:
        """MAV_AUTOPILOT of the vehicle, from its first HEARTBEAT."""
        return int(self.wait_heartbeat(timeout_s).autopilot)

    def in_mode(self, mode: ModeLike) -> bool:
        heartbeat = self.latest("HEARTBEAT")
        return heartbeat is not None and heartbeat.custom_mode == mode.custom_mode

    def is_armed(self) -> bool:
        heartbeat = self.latest("HEARTBEAT")
        return heartbeat is not None and bool(heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def landed_state(self) -> int | None:
        """MAV_LANDED_STATE from a fresh EXTENDED_SYS_STATE, or None when the vehicle gives none."""
        state = self.latest("EXTENDED_SYS_STATE")
        if state is None or self.age_s("EXTENDED_SYS_STATE") > 2.0:
            return None
        return int(state.landed_state)

    def prearm_ok(self) -> bool | None:
        """SYS_STATUS's pre-arm check bit, or None when the vehicle does not report it."""
        status = self.latest("SYS_STATUS")
        prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
        if status is None or not status.onboard_control_sensors_present & prearm:
            return None
        return bool(status.onboard_control_sensors_health & prearm)


class MavlinkLink(TelemetryLink):
    """A link to the vehicle with system id ``system_id`` at pymavlink URL ``url``."""

    def __init__(
        self,
        name: str,
        url: str,
        system_id: int,
        clock: MissionClock,
        *,
        tlog_path: Path | None = None,
        signing_key: bytes | None = None,
        ack_timeout_s: float = 1.0,
        retries: int = 4,
    ) -> None:
        super().__init__(name, url, system_id, clock, tlog_path)
        self.ack_timeout_s = ack_timeout_s
        self.retries = retries
        self._signing_key = signing_key
        self._conn: Any = None
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._round_trip = RoundTripTimer()
        self.subscribe("TIMESYNC", self._on_timesync)

    # -- lifecycle ---------------------------------------------------------------------------------

    def open(self, timeout_s: float) -> None:
        """Open the transport (retrying a TCP connect until ``timeout_s``) and start the threads."""
        deadline = self.clock.now() + timeout_s
        last_error = ""
        while True:
            try:
                self._conn = mavutil.mavlink_connection(
                    self.url,
                    source_system=GCS_SYSTEM_ID,
                    source_component=GCS_COMPONENT_ID,
                    autoreconnect=True,
                    dialect="ardupilotmega",
                    retries=0,  # one TCP connect per call: this loop retries, pymavlink would print
                )
                break
            except (OSError, ValueError) as exc:
                last_error = str(exc)
            if self.clock.now() > deadline:
                raise LinkError(f"{self.name}: cannot open {self.url} ({last_error})")
            time.sleep(0.2)
        if self._signing_key is not None:
            self._conn.setup_signing(self._signing_key, sign_outgoing=True)
        self._conn.mav.set_send_callback(self._on_sent)
        for target, label in ((self._receive_loop, "rx"), (self._heartbeat_loop, "hb")):
            thread = threading.Thread(target=target, name=f"{self.name}-{label}", daemon=True)
            thread.start()
            self._threads.append(thread)

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        if self._conn is not None:
            with contextlib.suppress(Exception):
                self._conn.close()
        if self._tlog is not None:
            self._tlog.close()

    @property
    def is_open(self) -> bool:
        return self._conn is not None and not self._stop.is_set()

    # -- receiving ---------------------------------------------------------------------------------

    def _receive_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.05)
            except Exception:  # a transport hiccup (reset TCP peer, bad datagram) must not end the link
                self.counters.bad_frames += 1
                time.sleep(0.05)
                continue
            if msg is None:
                continue
            try:
                self._accept(msg)
            except Exception:
                self.counters.subscriber_errors += 1

    def _on_timesync(self, msg: Message) -> None:
        self._round_trip.reply(int(msg.tc1), int(msg.ts1), time.monotonic_ns())

    @property
    def rtt_s(self) -> float:
        """Median TIMESYNC round trip in mission seconds (the wall round trip times the speedup:
        how much vehicle time passes between a state leaving the vehicle and a reply arriving)."""
        return self._round_trip.seconds * self.clock.speedup

    # -- sending -----------------------------------------------------------------------------------

    def send(self, msg: Message) -> None:
        """Send one encoded message; a transport error is counted, never raised."""
        with self._send_lock:
            try:
                self._conn.mav.send(msg)
            except Exception:
                self.counters.bad_frames += 1

    def _on_sent(self, msg: Message) -> None:
        self.counters.sent += 1
        if self._tlog is not None:
            self._tlog.write(msg.get_msgbuf())

    @property
    def mav(self) -> Any:
        """The pymavlink encoder, for building messages with ``*_encode``."""
        return self._conn.mav

    def _heartbeat_loop(self) -> None:
        """The GCS HEARTBEAT and a TIMESYNC request (for :attr:`rtt_s`), once a mission second."""
        while not self._stop.is_set():
            self.send(
                self.mav.heartbeat_encode(
                    mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE
                )
            )
            self.send(self.mav.timesync_encode(0, self._round_trip.request(time.monotonic_ns())))
            self.clock.wait(self._stop, 1.0)

    @contextlib.contextmanager
    def ack_wait(self, command: int) -> Iterator[AckWaiter]:
        """Register an ACK wait for ``command`` for the duration of the block (before sending)."""
        waiter = AckWaiter()
        with self._state_lock:
            self._ack_waiters[command].append(waiter)
        try:
            yield waiter
        finally:
            with self._state_lock:
                self._ack_waiters[command].remove(waiter)

    def send_command(self, command: int, *params: float, confirmation: int = 0) -> None:
        """Send one COMMAND_LONG without waiting (use inside :meth:`ack_wait`)."""
        args = [float(p) for p in params] + [0.0] * (7 - len(params))
        self.send(
            self.mav.command_long_encode(
                self.system_id, AUTOPILOT_COMPONENT_ID, command, min(confirmation, 255), *args
            )
        )

    def await_ack(self, waiter: AckWaiter, timeout_s: float) -> tuple[int, int] | None:
        """The next final ACK (IN_PROGRESS extends the wait) as (result, result_param2), or None."""
        deadline = self.clock.now() + timeout_s
        while True:
            while waiter.results:
                result = waiter.results.popleft()
                if result[0] == mavlink.MAV_RESULT_IN_PROGRESS:
                    deadline = self.clock.now() + timeout_s
                    continue
                return result
            waiter.event.clear()
            if waiter.results:
                continue
            if not self.clock.wait(waiter.event, deadline - self.clock.now()):
                return None

    def command_long(
        self,
        command: int,
        *params: float,
        retries: int | None = None,
        done: Callable[[], bool] | None = None,
    ) -> None:
        """Send COMMAND_LONG and wait for MAV_RESULT_ACCEPTED, retrying on silence (``retries``
        re-sends, the link's default unless given).

        IN_PROGRESS extends the wait; TEMPORARILY_REJECTED is retried; any other refusal raises
        :class:`CommandError` at once, as does silence after every retry. A command whose effect
        the vehicle reports (its HEARTBEAT shows the mode or the armed flag) passes ``done``: when
        an ACK does not come but ``done()`` holds, the command took effect and its ACK was lost,
        so it is not sent again.
        """
        name = command_name(command)
        with self.ack_wait(command) as waiter:
            last = "was never acknowledged"
            for attempt in range((self.retries if retries is None else retries) + 1):
                self.send_command(command, *params, confirmation=attempt)
                ack = self.await_ack(waiter, self.ack_timeout_s)
                if ack is None:
                    if done is not None and done():
                        self.counters.acks_presumed += 1
                        return
                    last = f"was not acknowledged after {attempt + 1} tries"
                    continue
                outcome = ack[0]
                if outcome == mavlink.MAV_RESULT_ACCEPTED:
                    return
                if outcome == mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                    last = "was temporarily rejected on every try"
                    self.clock.sleep(self.ack_timeout_s / 2)
                    continue
                raise CommandError(self.name, name, f"refused: {result_name(outcome)}")
            raise CommandError(self.name, name, last)

    def read_param(self, name: str, timeout_s: float) -> float | None:
        """A parameter's value via PARAM_REQUEST_READ (retried), or None if it never came.

        Only REAL32 parameters are read this way (PX4's byte-wise integer encoding is not decoded)."""
        got = threading.Event()
        value: list[float] = []

        def on_value(msg: Message) -> None:
            param_id = msg.param_id.decode() if isinstance(msg.param_id, bytes) else msg.param_id
            if param_id.rstrip("\x00") == name and not got.is_set():
                value.append(float(msg.param_value))
                got.set()

        self.subscribe("PARAM_VALUE", on_value)
        try:
            for _ in range(self.retries + 1):
                self.send(
                    self.mav.param_request_read_encode(
                        self.system_id, AUTOPILOT_COMPONENT_ID, name.encode("ascii"), -1
                    )
                )
                if self.clock.wait(got, timeout_s):
                    return value[0]
            return None
        finally:
            with self._state_lock:
                self._subscribers["PARAM_VALUE"].remove(on_value)

    def request_streams(self, rates_hz: dict[str, float]) -> list[str]:
        """Ask for each message at its rate with SET_MESSAGE_INTERVAL; for any the vehicle does not
        accept, fall back to REQUEST_DATA_STREAM for its legacy group. Returns the fallbacks used.

        A group request sets every message of the group, so it asks for the fastest rate wanted of
        any of them: one status message without an ACK must not slow GPS_RAW_INT, its group mate,
        to the status rate (through a lossy link that once left a vehicle on 2 Hz GPS)."""
        refused: dict[int, None] = {}  # the groups to fall back to, in the order they were needed
        for message_type, rate in rates_hz.items():
            message_id = getattr(mavlink, f"MAVLINK_MSG_ID_{message_type}")
            try:
                # few retries: a vehicle that ignores the command gets the legacy request instead
                self.command_long(
                    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 1e6 / rate, retries=min(self.retries, 3)
                )
            except CommandError:
                refused[_legacy_stream_of(message_type)] = None
        fallbacks = {
            group: max(rate for kind, rate in rates_hz.items() if _legacy_stream_of(kind) == group)
            for group in refused
        }
        for group, rate in fallbacks.items():
            self.send(
                self.mav.request_data_stream_encode(
                    self.system_id, AUTOPILOT_COMPONENT_ID, group, max(1, round(rate)), 1
                )
            )
        return [mavlink.enums["MAV_DATA_STREAM"][g].name for g in fallbacks]

    # -- what the vehicle logic asks (the same on every link backend) ----------------------------------

    def set_mode(self, mode: ModeLike) -> None:
        self.command_long(mavlink.MAV_CMD_DO_SET_MODE, *mode.params, done=lambda: self.in_mode(mode))

    def arm(self) -> None:
        self.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, done=self.is_armed)

    def disarm(self) -> None:
        self.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, done=lambda: not self.is_armed())

    def send_attitude(
        self, roll_rad: float, pitch_rad: float, yaw_rad: float, yaw_rate_rad_s: float, thrust: float
    ) -> None:
        """An attitude setpoint: level-ish roll/pitch, the current yaw, a body yaw rate, thrust."""
        self.send_attitude_target(euler_to_quaternion(roll_rad, pitch_rad, yaw_rad), yaw_rate_rad_s, thrust)

    def send_attitude_target(
        self, quaternion: Iterable[float], body_yaw_rate_rad_s: float, thrust: float
    ) -> None:
        """SET_ATTITUDE_TARGET with an attitude quaternion, a body yaw rate and a thrust value;
        roll and pitch rates are ignored (type mask), so the vehicle tracks the attitude."""
        type_mask = (
            mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
        )
        boot_ms = int(self.clock.now() * 1000) & 0xFFFFFFFF
        self.send(
            self.mav.set_attitude_target_encode(
                boot_ms,
                self.system_id,
                AUTOPILOT_COMPONENT_ID,
                type_mask,
                [float(q) for q in quaternion],
                0.0,
                0.0,
                float(body_yaw_rate_rad_s),
                float(thrust),
            )
        )
