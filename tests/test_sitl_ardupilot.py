"""ArduPilot personality against pymavlink, on loopback TCP: the flow a script written for
ArduPilot SITL uses (GUIDED_NOGPS, arm, SET_ATTITUDE_TARGET with climb-rate thrust), plus
parameters, commands, pre-arm refusal, lockstep and the robustness counters."""

import math
import time

import pytest
from pymavlink import mavutil

from fdm.sitl.server import SitlConfig, SitlFleet

M = mavutil.mavlink
GUIDED_NOGPS = 20
LAND = 9
IGNORE_RATES = 0b0000_0111


@pytest.fixture
def sitl():
    fleet = SitlFleet(
        SitlConfig(num_vehicles=2, personality="ardupilot", speedup=5.0, endpoint="tcp:127.0.0.1:0")
    )
    fleet.start()
    yield fleet
    fleet.stop()


def connect(url: str) -> mavutil.mavfile:
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    assert conn.wait_heartbeat(timeout=10) is not None
    return conn


def wait(conn: mavutil.mavfile, kind: str, timeout: float = 5.0, **fields: object):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if msg is not None and all(getattr(msg, k) == v for k, v in fields.items()):
            return msg
    raise AssertionError(f"no {kind} {fields} within {timeout} s")


def command(conn: mavutil.mavfile, cmd: int, *params: float) -> int:
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(conn.target_system, 1, cmd, 0, *p)
    return wait(conn, "COMMAND_ACK", command=cmd).result


def drain(conn: mavutil.mavfile) -> None:
    while conn.recv_match(blocking=False) is not None:
        pass


def relative_alt_m(conn: mavutil.mavfile) -> float:
    drain(conn)
    return wait(conn, "GLOBAL_POSITION_INT").relative_alt / 1000.0


def fly_attitude(conn: mavutil.mavfile, thrust: float, seconds: float, pitch_rad: float = 0.0) -> None:
    q = [math.cos(pitch_rad / 2), 0.0, math.sin(pitch_rad / 2), 0.0]
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        conn.mav.set_attitude_target_send(0, conn.target_system, 1, IGNORE_RATES, q, 0, 0, 0, thrust)
        time.sleep(0.05)


def test_heartbeat_identity_and_capabilities(sitl: SitlFleet) -> None:
    conn = connect(sitl.endpoints[1].url)
    hb = wait(conn, "HEARTBEAT")
    assert conn.target_system == 2
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == M.MAV_STATE_STANDBY
    assert (
        command(conn, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
    )
    caps = wait(conn, "AUTOPILOT_VERSION").capabilities
    for bit in (
        M.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
        M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
        M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
    ):
        assert caps & bit
    status = wait(conn, "SYS_STATUS")
    assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    assert command(conn, 42424) == M.MAV_RESULT_UNSUPPORTED
    conn.mav.mission_request_list_send(2, 1)
    assert wait(conn, "MISSION_COUNT").count == 0
    gpi = wait(conn, "GLOBAL_POSITION_INT")
    assert abs(gpi.lat / 1e7 - sitl.home.lat_deg) < 1e-3 and abs(gpi.lon / 1e7 - sitl.home.lon_deg) < 1e-3


def test_guided_nogps_climb_hold_and_timeout(sitl: SitlFleet) -> None:
    conn = connect(sitl.endpoints[0].url)
    conn.set_mode(GUIDED_NOGPS)
    assert wait(conn, "COMMAND_ACK", command=M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
    assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED  # retried duplicate
    hb = wait(conn, "HEARTBEAT")
    assert hb.custom_mode == GUIDED_NOGPS and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    fly_attitude(conn, 0.8, 1.0)  # climb at 1.5 m/s for ~5 simulated seconds
    climbed = relative_alt_m(conn)
    assert climbed > 2.0
    fly_attitude(conn, 0.5, 0.6, pitch_rad=-0.1)  # 0.5 = hold altitude, nose down 0.1 rad
    drain(conn)
    assert wait(conn, "ATTITUDE").pitch == pytest.approx(-0.1, abs=0.02)
    held = relative_alt_m(conn)
    assert abs(held - climbed) < 0.6
    # stop streaming: after GUID_TIMEOUT (3 s) the target goes level, climb 0; the mode stays
    time.sleep(1.5)
    later = relative_alt_m(conn)
    assert abs(later - held) < 1.0
    drain(conn)
    att = wait(conn, "ATTITUDE")
    assert abs(att.roll) < 0.05 and abs(att.pitch) < 0.05
    target = wait(conn, "ATTITUDE_TARGET")
    assert target.thrust == 0.5 and target.q[0] == 1.0  # the level, hold-altitude target it flies
    assert wait(conn, "HEARTBEAT").custom_mode == GUIDED_NOGPS
    assert wait(conn, "EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_IN_AIR
    assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 0) != M.MAV_RESULT_ACCEPTED  # no disarm in flight
    assert command(conn, M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    assert wait(conn, "HEARTBEAT").custom_mode == LAND


def test_params_read_and_write(sitl: SitlFleet) -> None:
    conn = connect(sitl.endpoints[0].url)
    conn.mav.param_request_read_send(1, 1, b"GUID_TIMEOUT", -1)
    value = wait(conn, "PARAM_VALUE", param_id="GUID_TIMEOUT")
    assert value.param_value == pytest.approx(3.0)
    conn.mav.param_set_send(1, 1, b"GUID_TIMEOUT", 1.5, M.MAV_PARAM_TYPE_REAL32)
    assert wait(conn, "PARAM_VALUE", param_id="GUID_TIMEOUT").param_value == pytest.approx(1.5)
    assert sitl.links[0].flight.params["GUID_TIMEOUT"] == pytest.approx(1.5)
    conn.mav.param_set_send(1, 1, b"AP_ALTITUDE_KP", 1.25, M.MAV_PARAM_TYPE_REAL32)
    assert wait(conn, "PARAM_VALUE", param_id="AP_ALTITUDE_KP").param_value == pytest.approx(1.25)
    assert sitl.fleet.vehicles[0].autopilot.params["altitude_kp"] == pytest.approx(1.25)
    conn.mav.param_request_list_send(1, 1)
    names = set()
    first = wait(conn, "PARAM_VALUE")
    names.add(first.param_id)
    while len(names) < first.param_count:
        names.add(wait(conn, "PARAM_VALUE").param_id)
    assert {"FENCE_RADIUS", "FS_GCS_TIMEOUT", "AP_ROLL_RATE_KP", "PILOT_SPEED_UP"} <= names


def test_prearm_refusal_reports_reason(sitl: SitlFleet) -> None:
    conn = connect(sitl.endpoints[0].url)
    conn.set_mode(LAND)
    wait(conn, "COMMAND_ACK", command=M.MAV_CMD_DO_SET_MODE)
    assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
    assert "PreArm: Mode not armable" in wait(conn, "STATUSTEXT").text


def test_message_interval_and_wrong_target(sitl: SitlFleet) -> None:
    conn = connect(sitl.endpoints[0].url)
    assert (
        command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SIM_STATE, -1) == M.MAV_RESULT_ACCEPTED
    )
    assert sitl.links[0].schedule.interval_s(M.MAVLINK_MSG_ID_SIM_STATE) is None
    assert (
        command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 20000)
        == M.MAV_RESULT_ACCEPTED
    )
    assert sitl.links[0].schedule.interval_s(M.MAVLINK_MSG_ID_ATTITUDE) == pytest.approx(0.02)
    conn.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_POSITION, 25, 1)
    deadline = time.monotonic() + 2
    while sitl.links[0].schedule.interval_s(M.MAVLINK_MSG_ID_LOCAL_POSITION_NED) != pytest.approx(0.04):
        assert time.monotonic() < deadline
        time.sleep(0.02)
    before = sitl.links[0].counters.wrong_target
    conn.mav.command_long_send(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    conn.mav.command_long_send(1, 42, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    deadline = time.monotonic() + 2
    while sitl.links[0].counters.wrong_target < before + 2:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert not sitl.fleet.vehicles[0].autopilot.armed


def test_gcs_that_vanishes_mid_flight(sitl: SitlFleet) -> None:
    conn = connect(sitl.endpoints[0].url)
    conn.set_mode(4)  # GUIDED
    wait(conn, "COMMAND_ACK", command=M.MAV_CMD_DO_SET_MODE)
    assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert command(conn, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == M.MAV_RESULT_ACCEPTED
    deadline = time.monotonic() + 10
    while relative_alt_m(conn) < 1.9:
        assert time.monotonic() < deadline
    conn.close()  # no goodbye; no heartbeat was ever sent, so no GCS-loss failsafe either
    time.sleep(1.0)
    again = connect(sitl.endpoints[0].url)
    assert relative_alt_m(again) == pytest.approx(2.0, abs=0.2)
    assert command(again, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
    assert wait(again, "HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_lockstep_advances_only_on_steps() -> None:
    fleet = SitlFleet(
        SitlConfig(num_vehicles=2, personality="ardupilot", lockstep=True, endpoint="tcp:127.0.0.1:0")
    )
    fleet.start()
    try:
        conns = [connect(e.url) for e in fleet.endpoints]
        t0 = fleet.sim_time_s
        time.sleep(0.3)
        assert fleet.sim_time_s == t0
        for step in (1, 2):
            conns[0].mav.command_long_send(1, 1, M.MAV_CMD_USER_1, 0, step, 40, 0, 0, 0, 0, 0)
            time.sleep(0.1)
            assert fleet.lockstep_step == step - 1  # waits for every vehicle
            conns[1].mav.command_long_send(2, 1, M.MAV_CMD_USER_1, 0, step, 40, 0, 0, 0, 0, 0)
            for conn in conns:
                last_attitude_ms = None
                while True:  # the step's telemetry arrives before its ACK
                    msg = conn.recv_match(type=["ATTITUDE", "COMMAND_ACK"], blocking=True, timeout=5)
                    assert msg is not None
                    if msg.get_type() == "ATTITUDE":
                        last_attitude_ms = msg.time_boot_ms
                    elif msg.command == M.MAV_CMD_USER_1:
                        break
                assert (msg.result, msg.result_param2) == (M.MAV_RESULT_ACCEPTED, step)
                assert last_attitude_ms == round(fleet.sim_time_s * 1000)
        assert fleet.sim_time_s == pytest.approx(t0 + 2 * 40 * fleet.fleet.physics_dt_s)
        conns[0].mav.command_long_send(1, 1, M.MAV_CMD_USER_1, 0, 2, 40, 0, 0, 0, 0, 0)  # repeat: harmless
        assert wait(conns[0], "COMMAND_ACK", command=M.MAV_CMD_USER_1).result == M.MAV_RESULT_ACCEPTED
        conns[0].mav.command_long_send(1, 1, M.MAV_CMD_USER_1, 0, 9, 40, 0, 0, 0, 0, 0)  # out of order
        ack = wait(conns[0], "COMMAND_ACK", command=M.MAV_CMD_USER_1)
        assert (ack.result, ack.result_param2) == (M.MAV_RESULT_DENIED, 2)
        assert fleet.sim_time_s == pytest.approx(t0 + 2 * 40 * fleet.fleet.physics_dt_s)
        # reset (MAV_CMD_USER_2): new spawn poses, seed split in two 16-bit halves, time back to 0
        for k, conn in enumerate(conns):
            conn.mav.command_long_send(k + 1, 1, M.MAV_CMD_USER_2, 0, 10.0, 5.0 * k, 0, 0, 0, 7, 0)
        for conn in conns:
            assert wait(conn, "COMMAND_ACK", command=M.MAV_CMD_USER_2).result == M.MAV_RESULT_ACCEPTED
        assert (fleet.sim_time_s, fleet.lockstep_step) == (0.0, 0)
        assert fleet.fleet.truth().pos_ned[1, :2] == pytest.approx([10.0, 5.0], abs=0.05)
    finally:
        fleet.stop()


def test_gps_raw_int_is_the_noisy_receiver_and_global_position_the_truth(sitl: SitlFleet) -> None:
    """A vehicle resting on the ground: GPS_RAW_INT scatters with the GPS noise model (0.3 m by
    default), GLOBAL_POSITION_INT (the simulator's own position) stays put."""
    conn = connect(sitl.endpoints[0].url)
    command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GPS_RAW_INT, 100_000)
    drain(conn)
    raw_lat, true_lat = [], []
    while len(raw_lat) < 20 or len(true_lat) < 20:
        msg = conn.recv_match(type=["GPS_RAW_INT", "GLOBAL_POSITION_INT"], blocking=True, timeout=5)
        assert msg is not None
        (raw_lat if msg.get_type() == "GPS_RAW_INT" else true_lat).append(msg.lat)
    metres_per_unit = 1e-7 * math.pi / 180.0 * 6_371_000.0
    raw_spread_m = (max(raw_lat) - min(raw_lat)) * metres_per_unit
    true_spread_m = (max(true_lat) - min(true_lat)) * metres_per_unit
    assert raw_spread_m > 0.2
    assert true_spread_m < 0.02
