"""MAVLink2 signing, accept/reject matrix, against a real endpoint: with a key, only frames signed
with that key and a fresh timestamp act; unsigned, wrong-key and replayed frames are counted and
dropped. Without a key everything is accepted."""

import hashlib
import socket
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fdm.sitl.server import SitlConfig, SitlFleet
from fdm.sitl.signing import SigningKeyError, load_key, now_timestamp

M = mavlink
KEY = hashlib.sha256(b"uavnav test key").digest()
OTHER_KEY = hashlib.sha256(b"someone else").digest()


def codec(key: bytes | None) -> mavlink.MAVLink:
    c = mavlink.MAVLink(None, 255, 190)
    if key is not None:
        c.signing.secret_key = key
        c.signing.sign_outgoing = True
        c.signing.timestamp = now_timestamp()
    return c


def param_set(c: mavlink.MAVLink, value: float) -> bytes:
    frame = bytes(c.param_set_encode(1, 1, b"FENCE_RADIUS", value, M.MAV_PARAM_TYPE_REAL32).pack(c))
    c.seq = (c.seq + 1) % 256
    return frame


def settle(sitl: SitlFleet, predicate: Callable[[], bool]) -> None:
    deadline = time.monotonic() + 3
    while not predicate():
        assert time.monotonic() < deadline, sitl.counters()
        time.sleep(0.02)


@pytest.fixture
def signed_sitl():
    fleet = SitlFleet(SitlConfig(num_vehicles=1, speedup=2.0, signing_key=KEY, endpoint="tcp:127.0.0.1:0"))
    fleet.start()
    yield fleet
    fleet.stop()


def test_accept_reject_matrix(signed_sitl: SitlFleet) -> None:
    spec = signed_sitl.endpoints[0].spec
    sock = socket.create_connection((spec.host, spec.port))
    link = signed_sitl.links[0]

    def radius() -> float:
        return link.flight.params["FENCE_RADIUS"]

    sock.sendall(param_set(codec(None), 11.0))  # unsigned
    settle(signed_sitl, lambda: link.counters.unsigned_rejected == 1)
    sock.sendall(param_set(codec(OTHER_KEY), 12.0))  # wrong key
    settle(signed_sitl, lambda: link.counters.bad_signature == 1)
    assert radius() == 50.0

    good = codec(KEY)
    accepted = param_set(good, 13.0)
    sock.sendall(accepted)
    settle(signed_sitl, lambda: radius() == 13.0)
    sock.sendall(param_set(good, 14.0))
    settle(signed_sitl, lambda: radius() == 14.0)
    sock.sendall(accepted)  # the same signed frame again: a replay
    settle(signed_sitl, lambda: link.counters.replayed == 1)
    stale = codec(KEY)
    stale.signing.timestamp = now_timestamp() - 10 * 60 * 100_000  # ten minutes old, new link id
    stale.signing.link_id = 3
    sock.sendall(param_set(stale, 15.0))
    settle(signed_sitl, lambda: link.counters.replayed == 2)
    assert radius() == 14.0
    counters = link.counters
    assert (counters.unsigned_rejected, counters.bad_signature, counters.replayed) == (1, 1, 2)
    sock.close()


def test_outgoing_frames_are_signed(signed_sitl: SitlFleet) -> None:
    spec = signed_sitl.endpoints[0].spec
    sock = socket.create_connection((spec.host, spec.port))
    sock.settimeout(3)
    data = b""
    while len(data) < 200:
        data += sock.recv(4096)
    start = data.index(bytes([0xFD]))
    assert data[start + 2] & M.MAVLINK_IFLAG_SIGNED
    sock.close()


def test_without_a_key_everything_is_accepted() -> None:
    with SitlFleet(SitlConfig(num_vehicles=1, speedup=2.0, endpoint="tcp:127.0.0.1:0")) as sitl:
        spec = sitl.endpoints[0].spec
        sock = socket.create_connection((spec.host, spec.port))
        link = sitl.links[0]
        sock.sendall(param_set(codec(None), 21.0))
        settle(sitl, lambda: link.flight.params["FENCE_RADIUS"] == 21.0)
        sock.sendall(param_set(codec(OTHER_KEY), 22.0))
        settle(sitl, lambda: link.flight.params["FENCE_RADIUS"] == 22.0)
        assert link.counters.unsigned_rejected == link.counters.bad_signature == 0
        sock.close()


def test_key_file_formats(tmp_path: Path) -> None:
    hex_file = tmp_path / "hex.key"
    hex_file.write_text(KEY.hex() + "\n")
    assert load_key(hex_file) == KEY
    phrase = tmp_path / "phrase.key"
    phrase.write_text("correct horse battery staple\n")
    assert load_key(phrase) == hashlib.sha256(b"correct horse battery staple").digest()
    empty = tmp_path / "empty.key"
    empty.write_text("")
    with pytest.raises(SigningKeyError, match="empty"):
        load_key(empty)
    with pytest.raises(SigningKeyError, match="cannot read"):
        load_key(tmp_path / "missing.key")


def test_outgoing_signatures_follow_the_clock_so_a_late_signed_gcs_accepts_them() -> None:
    """pymavlink advances its signing timestamp by one tick (10 µs) per frame; a vehicle that
    has been up for minutes would sign with a timestamp minutes old, and a signed GCS connecting
    then drops every frame as a stale new stream (more than a minute behind its own clock)."""
    fleet = SitlFleet(SitlConfig(num_vehicles=1, signing_key=KEY, endpoint="tcp:127.0.0.1:0"))
    try:
        link = fleet.links[0]
        sent: list[bytes] = []
        link._send_bytes = sent.append
        link.codec.signing.timestamp = now_timestamp() - 10 * 60 * 100_000  # as after a long uptime
        link.send_heartbeat_now()
        gcs = codec(KEY)  # the GCS's clock is now
        assert gcs.parse_buffer(sent[-1])[0].get_type() == "HEARTBEAT"
    finally:
        fleet.stop()


def test_unsigned_datagrams_cannot_take_the_signed_gcs_out_of_the_peer_list() -> None:
    fleet = SitlFleet(SitlConfig(num_vehicles=1, signing_key=KEY, endpoint="udpin:127.0.0.1:0"))
    fleet.start()
    socks: list[socket.socket] = []
    try:
        spec = fleet.endpoints[0].spec
        transport = fleet.transports[0]
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        socks.append(gcs)
        signed = codec(KEY)
        gcs.sendto(bytes(signed.heartbeat_encode(6, 8, 0, 0, 0).pack(signed)), (spec.host, spec.port))
        settle(fleet, lambda: transport.peer_count == 1)
        unsigned = codec(None)
        heartbeat = bytes(unsigned.heartbeat_encode(6, 8, 0, 0, 0).pack(unsigned))
        for _ in range(2 * 8):  # more source ports than the peer list holds
            attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(attacker)
            attacker.sendto(heartbeat, (spec.host, spec.port))
        settle(fleet, lambda: fleet.links[0].counters.unsigned_rejected == 16)
        assert transport.peer_count == 1
        gcs.settimeout(3.0)
        assert signed.parse_buffer(gcs.recv(65536))  # telemetry still reaches the signed GCS
    finally:
        for sock in socks:
            sock.close()
        fleet.stop()
