"""The GCS link against small fake vehicles on loopback UDP: heartbeat, ACK/retry, streams, tlog,
TIMESYNC round trips."""

import math
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from gcs.clock import MissionClock
from gcs.link import CommandError, MavlinkLink, mavlink, mavutil


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


TimesyncAnswer = Callable[[int], list[tuple[float, int, int]]]


class FakeVehicle:
    """A vehicle that heartbeats, drops the first ``drop_first`` commands, and answers the rest
    with ``result`` (SET_MESSAGE_INTERVAL with ``interval_result``). A TIMESYNC request's ``ts1``
    goes to ``timesync``, which returns the replies to send as (delay s, tc1, ts1). Every
    ARM_DISARM it receives, answered or not, sets the armed flag of its HEARTBEAT."""

    def __init__(
        self,
        port: int,
        *,
        system_id: int = 1,
        drop_first: int = 0,
        result: int = mavlink.MAV_RESULT_ACCEPTED,
        interval_result: int = mavlink.MAV_RESULT_ACCEPTED,
        unsupported_intervals: tuple[int, ...] = (),
        timesync: TimesyncAnswer | None = None,
    ) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=system_id, source_component=1
        )
        self.drop_first = drop_first
        self.result = result
        self.interval_result = interval_result
        self.unsupported_intervals = unsupported_intervals  # message ids refused whatever interval_result
        self.commands: list[tuple[int, int]] = []  # (command, confirmation)
        self.data_streams: list[int] = []
        self.data_stream_rates: dict[int, int] = {}
        self.heartbeats_from_gcs = 0
        self.timesync = timesync
        self.timesync_requests = 0
        self.armed = False
        self._replies: list[tuple[float, int, int]] = []  # (due, tc1, ts1)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_heartbeat = 0.0
        while not self._stop.is_set():
            if time.monotonic() >= next_heartbeat:
                base_mode = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
                self.conn.mav.heartbeat_send(
                    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode, 0, 3
                )
                next_heartbeat = time.monotonic() + 0.1
            self._send_due_replies()
            wait = min([0.02] + [due - time.monotonic() for due, _, _ in self._replies])
            msg = self.conn.recv_match(blocking=True, timeout=max(wait, 0.001))
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "TIMESYNC" and msg.tc1 == 0:
                self.timesync_requests += 1
                if self.timesync is not None:
                    now = time.monotonic()
                    self._replies += [(now + d, tc1, ts1) for d, tc1, ts1 in self.timesync(msg.ts1)]
            elif kind == "HEARTBEAT":
                self.heartbeats_from_gcs += 1
            elif kind == "REQUEST_DATA_STREAM":
                self.data_streams.append(msg.req_stream_id)
                self.data_stream_rates[msg.req_stream_id] = msg.req_message_rate
            elif kind == "COMMAND_LONG":
                self.commands.append((msg.command, msg.confirmation))
                if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                    self.armed = msg.param1 == 1
                if len(self.commands) <= self.drop_first:
                    continue
                is_interval = msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
                result = self.interval_result if is_interval else self.result
                if is_interval and int(msg.param1) in self.unsupported_intervals:
                    result = mavlink.MAV_RESULT_UNSUPPORTED
                self.conn.mav.command_ack_send(msg.command, result)

    def _send_due_replies(self) -> None:
        now = time.monotonic()
        for reply in [r for r in self._replies if r[0] <= now]:
            self._replies.remove(reply)
            self.conn.mav.timesync_send(reply[1], reply[2])

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.conn.close()


@pytest.fixture
def port() -> int:
    return free_udp_port()


def open_link(port: int, tmp_path: Path, retries: int = 3, speedup: float = 1.0) -> MavlinkLink:
    link = MavlinkLink(
        "uav1",
        f"udpin:127.0.0.1:{port}",
        1,
        MissionClock(speedup),
        tlog_path=tmp_path / "uav1.tlog",
        ack_timeout_s=0.3,
        retries=retries,
    )
    link.open(timeout_s=2.0)
    return link


def test_a_dropped_first_command_is_retried_with_a_new_confirmation(port: int, tmp_path: Path) -> None:
    vehicle = FakeVehicle(port, drop_first=1)
    link = open_link(port, tmp_path)
    try:
        link.wait_heartbeat(3.0)
        link.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert vehicle.commands == [
            (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0),
            (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1),
        ]
    finally:
        link.close()
        vehicle.close()


def test_a_refusal_is_reported_at_once_naming_vehicle_and_result(port: int, tmp_path: Path) -> None:
    vehicle = FakeVehicle(port, result=mavlink.MAV_RESULT_DENIED)
    link = open_link(port, tmp_path)
    try:
        link.wait_heartbeat(3.0)
        refused = "uav1: MAV_CMD_COMPONENT_ARM_DISARM refused: MAV_RESULT_DENIED"
        with pytest.raises(CommandError, match=refused):
            link.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert len(vehicle.commands) == 1
    finally:
        link.close()
        vehicle.close()


def test_silence_fails_after_every_retry(port: int, tmp_path: Path) -> None:
    vehicle = FakeVehicle(port, drop_first=100)
    link = open_link(port, tmp_path, retries=2)
    try:
        link.wait_heartbeat(3.0)
        with pytest.raises(CommandError, match="not acknowledged after 3 tries"):
            link.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert [c for _, c in vehicle.commands] == [0, 1, 2]
    finally:
        link.close()
        vehicle.close()


def test_an_arm_whose_acks_are_lost_ends_when_the_heartbeat_shows_it_armed(port: int, tmp_path: Path) -> None:
    vehicle = FakeVehicle(port, drop_first=100)
    link = open_link(port, tmp_path, retries=8)
    try:
        link.wait_heartbeat(3.0)
        link.arm()
        assert link.is_armed()
        assert 1 <= len(vehicle.commands) < 9
        assert link.counters.acks_presumed == 1
        link.disarm()
        assert not link.is_armed()
        assert link.counters.acks_presumed == 2
    finally:
        link.close()
        vehicle.close()


def test_unsupported_message_interval_falls_back_to_request_data_stream(port: int, tmp_path: Path) -> None:
    vehicle = FakeVehicle(port, interval_result=mavlink.MAV_RESULT_UNSUPPORTED)
    link = open_link(port, tmp_path)
    try:
        link.wait_heartbeat(3.0)
        used = link.request_streams({"ATTITUDE": 20.0, "GPS_RAW_INT": 5.0})
        assert used == ["MAV_DATA_STREAM_EXTRA1", "MAV_DATA_STREAM_EXTENDED_STATUS"]  # ArduPilot's groups
        deadline = time.monotonic() + 2.0
        while len(vehicle.data_streams) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert sorted(vehicle.data_streams) == sorted(
            [mavlink.MAV_DATA_STREAM_EXTRA1, mavlink.MAV_DATA_STREAM_EXTENDED_STATUS]
        )
    finally:
        link.close()
        vehicle.close()


def test_a_group_fallback_asks_for_its_fastest_member_so_no_message_is_slowed(
    port: int, tmp_path: Path
) -> None:
    """Only EXTENDED_SYS_STATE's interval is refused; its group also holds GPS_RAW_INT (set to 10 Hz
    on its own), so the group is asked for at 10 Hz, not at the status message's 2 Hz."""
    vehicle = FakeVehicle(port, unsupported_intervals=(mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,))
    link = open_link(port, tmp_path)
    try:
        link.wait_heartbeat(3.0)
        used = link.request_streams({"GPS_RAW_INT": 10.0, "SYS_STATUS": 2.0, "EXTENDED_SYS_STATE": 2.0})
        assert used == ["MAV_DATA_STREAM_EXTENDED_STATUS"]
        deadline = time.monotonic() + 2.0
        while not vehicle.data_stream_rates and time.monotonic() < deadline:
            time.sleep(0.02)
        assert vehicle.data_stream_rates == {mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: 10}
    finally:
        link.close()
        vehicle.close()


def test_gcs_heartbeats_and_both_directions_land_in_a_readable_tlog(port: int, tmp_path: Path) -> None:
    vehicle = FakeVehicle(port)
    link = open_link(port, tmp_path)
    try:
        link.wait_heartbeat(3.0)
        link.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        deadline = time.monotonic() + 2.5  # the GCS heartbeats at 1 Hz
        while vehicle.heartbeats_from_gcs == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert vehicle.heartbeats_from_gcs >= 1
        assert link.counters.quality > 0.9
    finally:
        link.close()
        vehicle.close()
    log = mavutil.mavlink_connection(str(tmp_path / "uav1.tlog"))
    seen = set()
    while (msg := log.recv_match()) is not None:
        seen.add((msg.get_type(), msg.get_srcSystem()))
    assert ("HEARTBEAT", 1) in seen  # from the vehicle
    assert ("HEARTBEAT", 255) in seen  # from the GCS
    assert ("COMMAND_LONG", 255) in seen
    assert ("COMMAND_ACK", 1) in seen


def test_messages_from_another_system_are_ignored(port: int, tmp_path: Path) -> None:
    vehicle = FakeVehicle(port, system_id=7)
    link = open_link(port, tmp_path)
    try:
        time.sleep(0.4)
        assert link.latest("HEARTBEAT") is None
        assert link.counters.foreign > 0
    finally:
        link.close()
        vehicle.close()


def test_commands_get_through_a_lossy_delayed_link(port: int, tmp_path: Path) -> None:
    from gcs.lossy_proxy import LossyProxy

    proxy = LossyProxy(f"udpin:127.0.0.1:{port}", loss=0.2, delay_s=0.1, seed=5)
    vehicle = FakeVehicle(port)
    link = MavlinkLink("uav1", proxy.gcs_url, 1, MissionClock(1.0), ack_timeout_s=0.4, retries=6)
    link.open(timeout_s=2.0)
    try:
        link.wait_heartbeat(3.0)
        for _ in range(5):
            link.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert proxy.dropped > 0
        assert 0.6 < link.counters.quality < 0.95
    finally:
        link.close()
        vehicle.close()
        proxy.close()


def test_a_closed_proxy_frees_its_ports_for_the_next_mission(port: int) -> None:
    """Missions flown one after another (tools/gcs_loop_eval.py) put a new proxy on the same
    vehicle port each time."""
    from gcs.lossy_proxy import LossyProxy

    for _ in range(2):
        proxy = LossyProxy(f"udpin:127.0.0.1:{port}", loss=0.0, delay_s=0.0, seed=1)
        proxy.close()
    with socket.create_server(("127.0.0.1", 0)) as vehicle_server:
        proxy = LossyProxy(f"tcp:127.0.0.1:{vehicle_server.getsockname()[1]}", loss=0.0, delay_s=0.0, seed=1)
        listening = int(proxy.gcs_url.split(":")[-1])
        proxy.close()
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection(("127.0.0.1", listening), timeout=1.0)


def wait_for(condition: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)
    return condition()


@pytest.mark.parametrize("speedup", [1.0, 2.0])
def test_the_round_trip_is_measured_from_timesync_in_mission_seconds(
    port: int, tmp_path: Path, speedup: float
) -> None:
    delay_s = 0.15  # the vehicle answers this long (wall) after the request arrives
    vehicle = FakeVehicle(port, timesync=lambda ts1: [(delay_s, time.monotonic_ns(), ts1)])
    link = open_link(port, tmp_path, speedup=speedup)
    try:
        assert math.isnan(link.rtt_s)  # nothing measured yet
        link.wait_heartbeat(3.0)
        assert wait_for(lambda: math.isfinite(link.rtt_s), 3.0)
        wall_rtt = link.rtt_s / speedup
        assert delay_s <= wall_rtt < delay_s + 0.1
        assert vehicle.timesync_requests >= 1
    finally:
        link.close()
        vehicle.close()


def test_a_duplicated_timesync_reply_counts_once(port: int, tmp_path: Path) -> None:
    answered: list[int] = []

    def twice_then_silent(ts1: int) -> list[tuple[float, int, int]]:
        answered.append(ts1)
        return [(0.05, 7, ts1), (0.4, 7, ts1)] if len(answered) == 1 else []

    vehicle = FakeVehicle(port, timesync=twice_then_silent)
    link = open_link(port, tmp_path)
    try:
        link.wait_heartbeat(3.0)
        assert wait_for(lambda: len(answered) >= 1, 3.0)
        time.sleep(0.6)  # both replies to the first request are in
        assert 0.05 <= link.rtt_s < 0.15  # the median of 0.05 and 0.4 would be 0.225
    finally:
        link.close()
        vehicle.close()


def test_bogus_and_unsolicited_timesync_replies_are_ignored(port: int, tmp_path: Path) -> None:
    def bogus(ts1: int) -> list[tuple[float, int, int]]:
        return [
            (0.0, 0, ts1),  # tc1 == 0: a request, not an answer
            (0.0, 7, ts1 + 1),  # not a ts1 we sent
            (0.0, 7, 0),
            (0.0, 7, -1),
            (0.0, -(2**63), 2**63 - 1),
            (0.0, 7, ts1 - 10**10),  # an echo ten seconds old
            (0.0, 7, ts1 + 10**9),  # from the future
        ]

    vehicle = FakeVehicle(port, timesync=bogus)
    link = open_link(port, tmp_path)
    try:
        link.wait_heartbeat(3.0)
        assert wait_for(lambda: vehicle.timesync_requests >= 2, 3.0)
        time.sleep(0.2)
        assert math.isnan(link.rtt_s)
        assert link.counters.subscriber_errors == 0
        assert link.latest("TIMESYNC") is not None  # they did arrive
        assert link.age_s("HEARTBEAT") < 0.5  # and the receive thread lives on
    finally:
        link.close()
        vehicle.close()
