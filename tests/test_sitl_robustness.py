"""Hostile but well-formed requests: absurd command parameters, parameter values the vehicle
cannot hold, a vehicle driven into divergence by its own gains, and the per-stack answers to
SET_MODE. Driven in-process (real frames into vehicle 1's endpoint, the fleet advanced in the
test's thread), so nothing here depends on the wall clock."""

import math
import socket
import struct
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sitl_frames import InProcessGcs as Gcs

from fdm.sitl.params import ParamStore
from fdm.sitl.personality import ArduCopterMode, ArduPilotPersonality, Personality, Px4Personality
from fdm.sitl.server import SitlConfig, SitlFleet

M = mavlink
NAN, INF = math.nan, math.inf


@pytest.fixture(params=["ardupilot", "px4"])
def gcs(request: pytest.FixtureRequest):
    sitl = SitlFleet(SitlConfig(num_vehicles=1, personality=request.param, endpoint="tcp:127.0.0.1:0"))
    try:
        yield Gcs(sitl)
    finally:
        sitl.stop()


COMMANDS = (
    M.MAV_CMD_COMPONENT_ARM_DISARM,
    M.MAV_CMD_DO_SET_MODE,
    M.MAV_CMD_NAV_TAKEOFF,
    M.MAV_CMD_NAV_LAND,
    M.MAV_CMD_SET_MESSAGE_INTERVAL,
    M.MAV_CMD_GET_MESSAGE_INTERVAL,
    M.MAV_CMD_REQUEST_MESSAGE,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
)


def test_every_command_with_absurd_parameters_is_answered_once(gcs: Gcs) -> None:
    gcs.sitl.advance_periods(5)
    for command in COMMANDS:
        for value in (NAN, INF, -INF, 3e38, -3e38):
            gcs.received.clear()
            gcs.send(gcs.codec.command_long_encode(1, 1, command, 0, *([value] * 7)))
            assert len(gcs.acks(command)) == 1, (command, value)
    assert gcs.link.counters.by_type.get("handler_error", 0) == 0
    assert gcs.link.counters.tx_errors == 0
    gcs.received.clear()
    gcs.send(gcs.codec.command_long_encode(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0, 70000, 0, 0, 0, 0, 0, 0))
    assert gcs.acks(M.MAV_CMD_GET_MESSAGE_INTERVAL) == [M.MAV_RESULT_DENIED]  # MESSAGE_INTERVAL id is uint16
    gcs.sitl.advance_periods(5)
    assert not gcs.sitl.fleet.truth().crashed[0]


def test_param_set_that_cannot_be_stored_answers_the_unchanged_value(gcs: Gcs) -> None:
    int_name = "FENCE_ACTION" if gcs.link.personality.name == "ardupilot" else "GF_ACTION"
    before = gcs.link.params.values[int_name]
    # a REAL32-typed huge value for an INT32 parameter, then NaN and infinity
    for value in (3e38, NAN, INF):
        gcs.received.clear()
        gcs.send(gcs.codec.param_set_encode(1, 1, int_name.encode(), value, M.MAV_PARAM_TYPE_REAL32))
        (answer,) = gcs.of_type("PARAM_VALUE")
        assert answer.param_id == int_name
        assert gcs.link.params.values[int_name] == before
    # the whole table still encodes (PX4 packs integers bytewise: an int32 overflow used to raise here)
    gcs.received.clear()
    gcs.send(gcs.codec.param_request_list_encode(1, 1))
    for _ in range(5):
        gcs.sitl.advance_periods(1)
    assert len(gcs.of_type("PARAM_VALUE")) == len(gcs.link.params)
    assert gcs.link.counters.internal_errors == 0


def test_param_store_never_stores_out_of_range_integers() -> None:
    for personality in (ArduPilotPersonality(), Px4Personality()):
        store = ParamStore(personality, 1, None)
        name = "FENCE_ACTION" if personality.name == "ardupilot" else "GF_ACTION"
        assert store.set(name, 2.0**40, M.MAV_PARAM_TYPE_REAL32) == store.index_of(name)
        assert store.values[name] == 2.0
        wire = store.encode(2.0**40, M.MAV_PARAM_TYPE_INT32)  # clamped, never struct.error
        assert math.isfinite(wire) or personality.param_bytewise
    px4 = ParamStore(Px4Personality(), 1, None)
    assert struct.pack("<f", px4.encode(2.0**40, M.MAV_PARAM_TYPE_INT32)) == struct.pack("<i", 2**31 - 1)


def test_a_vehicle_diverging_from_its_own_gains_does_not_stop_the_fleet() -> None:
    sitl = SitlFleet(SitlConfig(num_vehicles=2, endpoint="tcp:127.0.0.1:0"))
    try:
        gcs = Gcs(sitl)
        sitl.advance_periods(5)
        assert gcs.acks(M.MAV_CMD_DO_SET_MODE) == []
        gcs.send(gcs.codec.command_long_encode(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0))
        gcs.send(gcs.codec.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        for _ in range(50):  # climb at thrust 0.8 (ArduPilot: climb rate)
            gcs.send(gcs.codec.set_attitude_target_encode(0, 1, 1, 0, [1, 0, 0, 0], 0, 0, 0, 0.8))
            sitl.advance_periods(1)
        assert -sitl.fleet.truth().pos_ned[0, 2] > 0.3
        for name in (b"AP_ROLL_RATE_KP", b"AP_MAX_CLIMB_RATE", b"AP_HOVER_THRUST_"):
            gcs.send(gcs.codec.param_set_encode(1, 1, name, -3e38, M.MAV_PARAM_TYPE_REAL32))
        diverged = False
        for _ in range(400):
            gcs.send(gcs.codec.set_attitude_target_encode(0, 1, 1, 0, [1, 0, 0, 0], 0, 0, 0, 1.0))
            sitl.advance_periods(1)
            pos = sitl.fleet.truth().pos_ned[0]
            if not np.all(np.isfinite(pos)) or np.max(np.abs(pos)) > 1e6:
                diverged = True
                break
        assert diverged, pos
        gcs.received.clear()
        sitl.advance_periods(100)  # two seconds more: heartbeats keep coming from both vehicles
        assert gcs.of_type("HEARTBEAT")
        assert sitl.links[0].counters.tx_errors + sitl.links[0].counters.internal_errors > 0
        other = sitl.links[1]
        assert other.counters.tx_errors == 0 and other.counters.internal_errors == 0
        assert np.all(np.isfinite(sitl.fleet.truth().pos_ned[1]))
    finally:
        sitl.stop()


def test_set_mode_is_acknowledged_as_each_stack_does(gcs: Gcs) -> None:
    gcs.sitl.advance_periods(5)
    if gcs.link.personality.name == "ardupilot":
        custom, expected = int(ArduCopterMode.GUIDED), M.MAVLINK_MSG_ID_SET_MODE  # ArduPilot: ACK of id 11
    else:
        custom, expected = 4 << 16 | 3 << 24, M.MAV_CMD_DO_SET_MODE  # PX4: AUTO_LOITER, ACK of DO_SET_MODE
    gcs.received.clear()
    gcs.send(gcs.codec.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom))
    assert [(a.command, a.result) for a in gcs.of_type("COMMAND_ACK")] == [(expected, M.MAV_RESULT_ACCEPTED)]


def test_lockstep_reset_far_outside_the_frame_is_refused() -> None:
    sitl = SitlFleet(SitlConfig(num_vehicles=1, endpoint="tcp:127.0.0.1:0", lockstep=True))
    try:
        gcs = Gcs(sitl)
        gcs.send(gcs.codec.command_long_encode(1, 1, M.MAV_CMD_USER_2, 0, 1e30, 0, 0, 0, 0, 1, 0))
        assert gcs.acks(M.MAV_CMD_USER_2) == [M.MAV_RESULT_DENIED]
    finally:
        sitl.stop()


@pytest.mark.parametrize(
    ("endpoint", "stride", "vehicles", "match"),
    [
        ("tcp:127.0.0.1:65535", 10, 2, "65545"),
        ("tcp:127.0.0.1:5760", -1, 2, "stride"),
        ("udpin:127.0.0.1:14550", 0, 2, "same listening port"),
    ],
)
def test_port_plans_that_cannot_work_are_refused_before_any_socket(
    endpoint: str, stride: int, vehicles: int, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        SitlFleet(SitlConfig(num_vehicles=vehicles, endpoint=endpoint, port_stride=stride))


def test_lockstep_step_of_absurd_length_is_refused_without_running() -> None:
    sitl = SitlFleet(SitlConfig(num_vehicles=1, endpoint="tcp:127.0.0.1:0", lockstep=True))
    try:
        gcs = Gcs(sitl)
        gcs.send(gcs.codec.command_long_encode(1, 1, M.MAV_CMD_USER_1, 0, 1, 2e9, 0, 0, 0, 0, 0))
        assert gcs.acks(M.MAV_CMD_USER_1) == [M.MAV_RESULT_DENIED]
        assert sitl.ticks_run == 0
        gcs.send(gcs.codec.command_long_encode(1, 1, M.MAV_CMD_USER_1, 0, 1, 4, 0, 0, 0, 0, 0))
        assert gcs.acks(M.MAV_CMD_USER_1) == [M.MAV_RESULT_DENIED, M.MAV_RESULT_ACCEPTED]
        assert sitl.ticks_run == 4
    finally:
        sitl.stop()


def test_a_connection_flood_costs_only_the_oldest_clients() -> None:
    from fdm.sitl.transport import MAX_TCP_CLIENTS

    sitl = SitlFleet(SitlConfig(num_vehicles=1, endpoint="tcp:127.0.0.1:0", speedup=2.0)).start()
    clients: list[socket.socket] = []
    try:
        spec = sitl.endpoints[0].spec
        for _ in range(MAX_TCP_CLIENTS + 2):
            clients.append(socket.create_connection((spec.host, spec.port)))
            time.sleep(0.02)  # accepted in order
        deadline = time.monotonic() + 5
        while sitl.transports[0].peer_count < MAX_TCP_CLIENTS and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.2)
        assert sitl.transports[0].peer_count == MAX_TCP_CLIENTS
        clients[0].settimeout(3.0)
        while clients[0].recv(65536):  # the oldest was closed by the vehicle (after any telemetry)
            pass
        clients[-1].settimeout(3.0)
        assert mavlink.MAVLink(None).parse_buffer(clients[-1].recv(65536))  # the newest hears it
    finally:
        for client in clients:
            client.close()
        sitl.stop()


@pytest.mark.parametrize("personality", [ArduPilotPersonality(), Px4Personality()])
def test_takeoff_to_an_infinite_altitude_means_the_default_one(personality: Personality) -> None:
    for alt in (INF, -INF, NAN):
        assert personality.takeoff_altitude(alt, 488.0, 2.5) == 2.5


def test_absurd_message_interval_reads_back_as_the_longest_one(gcs: Gcs) -> None:
    gcs.sitl.advance_periods(2)
    hb = M.MAVLINK_MSG_ID_HEARTBEAT
    gcs.send(gcs.codec.command_long_encode(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, hb, 3e38, 0, 0, 0, 0, 0))
    gcs.received.clear()
    gcs.send(gcs.codec.command_long_encode(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0, hb, 0, 0, 0, 0, 0, 0))
    assert gcs.acks(M.MAV_CMD_GET_MESSAGE_INTERVAL) == [M.MAV_RESULT_ACCEPTED]
    assert [m.interval_us for m in gcs.of_type("MESSAGE_INTERVAL")] == [2**31 - 1]
    assert gcs.link.counters.tx_errors == 0


def test_thrust_body_flag_without_the_extension_field_uses_thrust(gcs: Gcs) -> None:
    gcs.sitl.advance_periods(2)
    thrust_body_set = 32
    gcs.send(gcs.codec.set_attitude_target_encode(0, 1, 1, thrust_body_set, [1, 0, 0, 0], 0, 0, 0, 0.7))
    assert gcs.link.counters.by_type.get("handler_error", 0) == 0
    assert gcs.link.flight.setpoint is not None


def test_autopilot_version_reports_each_stacks_own_release(gcs: Gcs) -> None:
    gcs.sitl.advance_periods(2)
    gcs.received.clear()
    gcs.send(gcs.codec.command_long_encode(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0))
    (version,) = gcs.of_type("AUTOPILOT_VERSION")
    major = version.flight_sw_version >> 24
    assert major == (4 if gcs.link.personality.name == "ardupilot" else 1)
