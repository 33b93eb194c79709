"""Thousands of mutated frames at a vehicle in flight: it drops and counts them, keeps answering
and keeps holding its altitude."""

import random
import socket
import struct
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fdm.sitl.server import SitlConfig, SitlFleet

M = mavlink
GUIDED = 4


def wait(conn: mavutil.mavfile, kind: str, timeout: float = 5.0, **fields: object):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if msg is not None and all(getattr(msg, k) == v for k, v in fields.items()):
            return msg
    raise AssertionError(f"no {kind} {fields} within {timeout} s")


def relative_alt_m(conn: mavutil.mavfile) -> float:
    while conn.recv_match(blocking=False) is not None:
        pass
    return wait(conn, "GLOBAL_POSITION_INT").relative_alt / 1000.0


def mutated_frames(rng: random.Random, count: int) -> list[bytes]:
    codec = M.MAVLink(None, 255, 190)
    samples = [
        codec.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0),
        codec.set_attitude_target_encode(0, 1, 1, 7, [0.7, 0.7, 0, 0], 0, 0, 0, 0.0),
        codec.command_long_encode(1, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0),
        codec.param_set_encode(1, 1, b"GUID_TIMEOUT", -5.0, M.MAV_PARAM_TYPE_REAL32),
    ]
    frames = [bytes(m.pack(codec)) for m in samples]
    out = []
    for k in range(count):
        frame = bytearray(rng.choice(frames))
        kind = k % 5
        if kind == 0:  # flip one bit somewhere after the start byte
            i = rng.randrange(1, len(frame))
            frame[i] ^= 1 << rng.randrange(8)
        elif kind == 1:  # truncated
            frame = frame[: rng.randrange(1, len(frame) - 1)]
        elif kind == 2:  # random bytes, some starting like a frame
            frame = bytearray(rng.randbytes(rng.randrange(1, 60)))
            if rng.random() < 0.5:
                frame[0] = 0xFD
        elif kind == 3:  # a well-formed v2 frame with an unknown message id
            payload = rng.randbytes(8)
            header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, k & 0xFF, 255, 190, 0xEA60, 0)
            frame = bytearray(header + payload + rng.randbytes(2))
        else:  # a valid, dangerous command for another system
            frame = bytearray(
                codec.command_long_encode(
                    9, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0
                ).pack(codec)
            )
        out.append(bytes(frame))
    return out


def test_fuzzed_vehicle_keeps_flying_and_answering() -> None:
    config = SitlConfig(num_vehicles=1, personality="ardupilot", speedup=4.0, endpoint="tcp:127.0.0.1:0")
    with SitlFleet(config) as sitl:
        conn = mavutil.mavlink_connection(sitl.endpoints[0].url, source_system=255, source_component=190)
        assert conn.wait_heartbeat(timeout=10)
        conn.set_mode(GUIDED)
        wait(conn, "COMMAND_ACK", command=M.MAV_CMD_DO_SET_MODE)
        conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        assert (
            wait(conn, "COMMAND_ACK", command=M.MAV_CMD_COMPONENT_ARM_DISARM).result == M.MAV_RESULT_ACCEPTED
        )
        conn.mav.command_long_send(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 2.0)
        assert wait(conn, "COMMAND_ACK", command=M.MAV_CMD_NAV_TAKEOFF).result == M.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 10
        while relative_alt_m(conn) < 1.9:
            assert time.monotonic() < deadline
        before = relative_alt_m(conn)

        raw = socket.create_connection((sitl.endpoints[0].spec.host, sitl.endpoints[0].spec.port))
        rng = random.Random(5)
        frames = mutated_frames(rng, 4000)
        for k in range(0, len(frames), 100):
            raw.sendall(b"".join(frames[k : k + 100]))
            time.sleep(0.005)
        time.sleep(0.3)

        conn.mav.command_long_send(
            1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
        )
        assert wait(conn, "COMMAND_ACK", command=M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_ACCEPTED
        after = relative_alt_m(conn)
        assert abs(after - before) < 0.3
        assert sitl.fleet.vehicles[0].autopilot.armed
        assert sitl.links[0].flight.params["GUID_TIMEOUT"] == 3.0
        counters = sitl.links[0].counters
        assert counters.bad_crc > 500
        assert counters.unknown_id > 100
        assert counters.wrong_target > 600  # of 800; a truncated frame before one can swallow it
        assert counters.garbage_bytes > 0
        raw.close()
