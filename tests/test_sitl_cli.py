"""``uavnav sitl`` as a user runs it: one line per vehicle, a vehicle that answers, a clean stop on
SIGTERM, and one-line errors for bad input."""

import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

LINE = re.compile(r"^sysid=(\d+) url=(\S+) mavsdk=(\S+)$")


def test_prints_endpoints_answers_and_stops_on_sigterm() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavnav", "sitl", "--vehicles", "3", "--endpoint", "tcp:127.0.0.1:0",
         "--speedup", "2", "--home", "52.0,4.3,10", "--seed", "3"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        lines = [proc.stdout.readline().strip() for _ in range(3)]
        matches = [LINE.match(line) for line in lines]
        assert all(matches), lines
        assert [int(m.group(1)) for m in matches] == [1, 2, 3]
        conn = mavutil.mavlink_connection(matches[2].group(2), source_system=255)
        assert conn.wait_heartbeat(timeout=10).autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert conn.target_system == 3
        gpi = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
        assert abs(gpi.lat / 1e7 - 52.0) < 1e-3 and abs(gpi.lon / 1e7 - 4.3) < 1e-3
        conn.mav.command_long_send(3, 1, mavutil.mavlink.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
        assert conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5) is not None
        conn.close()
        time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "stopped" in err and "Traceback" not in err
        report = [line for line in err.splitlines() if line.startswith("uavnav sitl: sysid=3 ")]
        assert len(report) == 1 and "commands_in=1 acks_out=1 tx_dropped=0" in report[0], err
    finally:
        if proc.poll() is None:
            proc.kill()


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavnav", "sitl", *args], capture_output=True, text=True, timeout=60
    )


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    spawn = tmp_path / "spawn.yaml"
    spawn.write_text("- [0, 0]\n")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(bytes(range(128, 256)))
    for args, expected in (
        (("--home", "1,2"), "--home"),
        (("--endpoint", "serial:/dev/ttyS0"), "expected udpin"),
        (("--vehicles", "0"), "--vehicles"),
        (("--speedup", "-1"), "--speedup"),
        (("--vehicles", "2", "--spawn", str(spawn)), "spawn.yaml"),
        (("--signing-key", str(tmp_path / "missing.key")), "missing.key"),
        (("--home", "90,0,0"), "no poles"),
        (("--seed", "-1"), "--seed"),
        (("--vehicles", "2", "--port-stride", "-10"), "--port-stride"),
        (("--vehicles", "2", "--endpoint", "tcp:127.0.0.1:65535"), "65545"),
        (("--spawn", str(binary)), "binary.yaml"),
    ):
        result = run(*args)
        assert result.returncode == 2, (args, result.stderr)
        assert expected in result.stderr and "Traceback" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1


def test_a_port_taken_by_another_program_is_named(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = run("--vehicles", "2", "--endpoint", f"tcp:127.0.0.1:{port - 10}")
    assert result.returncode == 2, result.stderr
    assert f"vehicle 2's endpoint tcp:127.0.0.1:{port}" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
