"""The SITL's pure parts: framing counters, connection strings, personality encodings,
parameter encodings, the telemetry schedule, spawns and the geodetic frame."""

import math
import struct
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fdm.sitl.framing import FrameSplitter, LinkCounters
from fdm.sitl.geo import GeoPoint, geo_to_ned, ned_to_geo
from fdm.sitl.messages import euler_from_quaternion, quaternion
from fdm.sitl.params import ParamStore
from fdm.sitl.personality import ArduCopterMode, ArduPilotPersonality, Px4Mode, Px4Personality
from fdm.sitl.schedule import TelemetrySchedule
from fdm.sitl.spawn import SpawnError, grid_spawns, load_spawns
from fdm.sitl.transport import EndpointSpec, LinkKind, client_urls

M = mavlink


def frame(codec: mavlink.MAVLink, msg: mavlink.MAVLink_message) -> bytes:
    data = bytes(msg.pack(codec))
    codec.seq = (codec.seq + 1) % 256
    return data


def test_splitter_recovers_after_garbage_truncation_and_bad_crc() -> None:
    codec = mavlink.MAVLink(None, 255, 190)
    good = frame(codec, codec.heartbeat_encode(6, 8, 0, 0, 0))
    flipped = bytearray(frame(codec, codec.heartbeat_encode(6, 8, 0, 0, 0)))
    flipped[-3] ^= 0x10
    unknown = struct.pack("<BBBBBBBHB", 0xFD, 2, 0, 0, 0, 255, 190, 0xEA60, 0) + b"\x01\x02\x03\x04"
    counters = LinkCounters()
    splitter = FrameSplitter(mavlink.MAVLink(None), counters)
    # a false start byte inside a bad frame can claim a long frame and hold back the frames after
    # it until enough bytes arrived; the trailing frames let every good one through
    stream = b"\x00\x11junk" + good[:7] + good + bytes(flipped) + unknown + good + 20 * good
    messages = []
    for k in range(0, len(stream), 5):  # arrives in small TCP pieces
        messages += splitter.feed(stream[k : k + 5])
    assert [m.get_type() for m in messages] == ["HEARTBEAT"] * 22
    assert counters.unknown_id >= 1 and counters.bad_crc >= 1
    assert counters.unknown_id + counters.bad_crc >= 3  # truncated (reads as either), flipped, unknown
    assert counters.garbage_bytes >= 6
    splitter.feed(good[:10])
    splitter.end_of_datagram()
    assert counters.truncated == 1


def test_v1_frames_are_accepted() -> None:
    codec = mavlink.MAVLink(None, 255, 190)
    data = bytes(codec.heartbeat_encode(6, 8, 0, 0, 0).pack(codec, force_mavlink1=True))
    counters = LinkCounters()
    assert [m.get_type() for m in FrameSplitter(mavlink.MAVLink(None), counters).feed(data)] == ["HEARTBEAT"]


def test_connection_strings_and_per_instance_ports() -> None:
    tcp = EndpointSpec.parse("tcp:127.0.0.1:5760")
    assert tcp.kind is LinkKind.TCP_SERVER
    assert [tcp.for_instance(i, 10).port for i in range(3)] == [5760, 5770, 5780]
    assert client_urls(tcp.for_instance(1, 10)) == ("tcp:127.0.0.1:5770", "tcpout://127.0.0.1:5770")
    px4 = EndpointSpec.parse("udpout:127.0.0.1:14540").for_instance(2, 1)
    assert client_urls(px4) == ("udpin:0.0.0.0:14542", "udpin://0.0.0.0:14542")
    assert client_urls(EndpointSpec.parse("udpin:0.0.0.0:14550")) == (
        "udpout:127.0.0.1:14550",
        "udpout://127.0.0.1:14550",
    )
    for bad in ("serial:/dev/tty", "udp:1.2.3.4", "tcp:host:x", "tcp:host:70000"):
        with pytest.raises(ValueError, match=r"expected|port"):
            EndpointSpec.parse(bad)


def test_px4_mode_bytes_and_ardupilot_numbers() -> None:
    px4 = Px4Personality()
    assert Px4Mode.OFFBOARD.custom_mode == 6 << 16
    assert Px4Mode.AUTO_TAKEOFF.custom_mode == (4 << 16) | (2 << 24)
    for mode in Px4Mode:
        assert px4.mode_from_custom(mode.custom_mode) is mode
    assert px4.mode_from_command(4, 6) is Px4Mode.AUTO_LAND
    ap = ArduPilotPersonality()
    assert ap.mode_from_command(20, 0) is ArduCopterMode.GUIDED_NOGPS
    assert ap.mode_from_command(4.5, 0) is None
    assert ap.vertical_demand(0.5, {"PILOT_SPEED_UP": 250, "PILOT_SPEED_DN": 150}) == (0.0, None)
    assert ap.vertical_demand(1.0, {"PILOT_SPEED_UP": 250, "PILOT_SPEED_DN": 150})[0] == pytest.approx(2.5)
    assert ap.vertical_demand(0.0, {"PILOT_SPEED_UP": 250, "PILOT_SPEED_DN": 150})[0] == pytest.approx(-1.5)
    assert px4.vertical_demand(0.6, {}) == (None, 0.6)
    armed = ap.base_mode(ArduCopterMode.GUIDED, armed=True)
    assert armed & M.MAV_MODE_FLAG_SAFETY_ARMED and armed & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def test_param_store_bytewise_and_cast_encodings() -> None:
    gains = {"roll_rate_kp": 45.0}
    px4 = ParamStore(Px4Personality(), 3, gains)
    index = px4.index_of("NAV_DLL_ACT")
    name, value, ptype = px4.get(index)
    assert (name, value, ptype) == ("NAV_DLL_ACT", 1.0, M.MAV_PARAM_TYPE_INT32)
    wire = px4.encode(value, ptype)
    assert struct.pack("<f", wire) == struct.pack("<i", 1)  # PX4 bytewise
    px4.set("NAV_DLL_ACT", struct.unpack("<f", struct.pack("<i", 3))[0], M.MAV_PARAM_TYPE_INT32)
    assert px4.values["NAV_DLL_ACT"] == 3.0
    assert px4.get(px4.index_of("MAV_SYS_ID"))[1] == 3.0
    px4.set("MAV_SYS_ID", 9.0, M.MAV_PARAM_TYPE_INT32)
    assert px4.get(px4.index_of("MAV_SYS_ID"))[1] == 3.0  # read only
    px4.set("AP_ROLL_RATE_KP", 40.0, M.MAV_PARAM_TYPE_REAL32)
    assert gains["roll_rate_kp"] == 40.0
    assert px4.set("NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32) is None
    ap = ParamStore(ArduPilotPersonality(), 1, None)
    assert ap.encode(5.0, M.MAV_PARAM_TYPE_INT32) == 5.0  # ArduPilot casts


def test_schedule_intervals_and_streams() -> None:
    s = TelemetrySchedule()
    att = M.MAVLINK_MSG_ID_ATTITUDE
    assert att in s.due(0.0)
    assert att not in s.due(0.05)
    assert att in s.due(0.1)
    assert s.set_interval_us(att, 20000, 0.1)
    assert sum(att in s.due(0.1 + 0.02 * k) for k in range(50)) == 50
    assert s.set_interval_us(att, -1, 2.0) and s.interval_s(att) is None
    assert s.set_interval_us(att, 0, 2.0) and s.interval_s(att) == pytest.approx(0.1)
    assert not s.set_interval_us(9999, 1000, 2.0)
    assert s.request_stream(M.MAV_DATA_STREAM_POSITION, 5, True, 2.0)
    assert s.interval_s(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT) == pytest.approx(0.2)
    assert s.request_stream(M.MAV_DATA_STREAM_ALL, 0, False, 2.0)
    assert s.interval_s(M.MAVLINK_MSG_ID_SYS_STATUS) is None
    assert s.interval_s(M.MAVLINK_MSG_ID_HEARTBEAT) == 1.0


def test_spawns_are_distinct_and_files_checked(tmp_path: Path) -> None:
    pos, yaw = grid_spawns(10, 3.0)
    gaps = [np.linalg.norm(pos[i] - pos[j]) for i in range(10) for j in range(i)]
    assert min(gaps) == pytest.approx(3.0) and np.allclose(pos[:, 2], 0) and yaw.shape == (10,)
    assert np.allclose(pos.mean(axis=0)[:2], 0, atol=3.0)
    good = tmp_path / "spawn.yaml"
    good.write_text("- [0, 0]\n- [0, 4, 90]\n")
    pos, yaw = load_spawns(good, 2, 1.0)
    assert pos[1, 1] == 4.0 and yaw[1] == pytest.approx(math.pi / 2)
    close = tmp_path / "close.yaml"
    close.write_text("- [0, 0]\n- [0, 0.5]\n")
    with pytest.raises(SpawnError, match=r"0\.50 m apart"):
        load_spawns(close, 2, 1.0)
    with pytest.raises(SpawnError, match="expected a list of 3"):
        load_spawns(good, 3, 1.0)


def test_geo_round_trip_and_quaternions() -> None:
    origin = GeoPoint(47.397742, 8.545594, 488.0)
    point = ned_to_geo(origin, 30.0, -40.0, -5.0)
    assert point.alt_m == pytest.approx(493.0)
    assert geo_to_ned(origin, point) == pytest.approx((30.0, -40.0, -5.0), abs=1e-6)
    euler = (0.1, -0.2, 2.5)
    assert euler_from_quaternion(quaternion(np.array(euler))) == pytest.approx(euler)


def test_spawn_files_with_bytes_booleans_or_far_entries_are_refused(tmp_path: Path) -> None:
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(bytes(range(128, 256)))
    with pytest.raises(SpawnError, match=r"binary\.yaml: cannot read"):
        load_spawns(binary, 1, 1.0)
    booleans = tmp_path / "bool.yaml"
    booleans.write_text("- [true, 0]\n")
    with pytest.raises(SpawnError, match="entry 0"):
        load_spawns(booleans, 1, 1.0)
    far = tmp_path / "far.yaml"
    far.write_text("- [0, 0]\n- [20000.0, 0]\n")
    with pytest.raises(SpawnError, match=r"entry 1 .* within 10000 m"):
        load_spawns(far, 2, 1.0)


def test_longitudes_wrap_across_the_antimeridian() -> None:
    origin = GeoPoint(10.0, 179.99999, 0.0)
    east = ned_to_geo(origin, 0.0, 100.0, 0.0)
    assert -180.0 <= east.lon_deg < -179.99
    assert geo_to_ned(origin, east)[1] == pytest.approx(100.0, abs=1e-6)


def test_integer_telemetry_fields_saturate_instead_of_failing() -> None:
    from fdm.sitl.messages import GpsFix, Snapshot, TelemetryBuilder

    builder = TelemetryBuilder(mavlink.MAVLink(None), GeoPoint(47.0, 8.0, 400.0), np.zeros(3))
    fast = Snapshot(
        time_s=1.0, pos_ned=np.array([0.0, 0.0, -1.0]), vel_ned=np.array([900.0, -900.0, 0.0]),
        euler_rad=np.zeros(3), rates_body=np.zeros(3), accel_body=np.zeros(3), mag_body=np.zeros(3),
        pressure_pa=95000.0, temperature_c=25.0, gps_fix=True, landed=False, armed=True,
        crashed=False, sensors_ok=True,
        gps=GpsFix(
            time_s=1.0, lat_deg=47.0, lon_deg=8.0, alt_m=401.0, vel_ned=np.array([900.0, -900.0, 0.0])
        ),
    )  # fmt: skip
    codec = mavlink.MAVLink(None)
    gpi = codec.decode(bytearray(builder.global_position_int(fast).pack(builder.codec)))
    assert (gpi.vx, gpi.vy) == (32767, -32768)
    raw = codec.decode(bytearray(builder.gps_raw_int(fast).pack(builder.codec)))
    assert raw.vel == 65534
