"""Benchmark ``uavnav sitl``: how many vehicles run in real time with 50 Hz telemetry each.

For N = 1, 5, 10, 15, ... a SITL fleet (ArduPilot personality, speedup 1) runs in a child process;
this process is the GCS: it asks every vehicle for ATTITUDE, GLOBAL_POSITION_INT and
LOCAL_POSITION_NED at 50 Hz (SET_MESSAGE_INTERVAL) and counts what arrives over a measurement
window, while the child counts late physics ticks (run more than one telemetry period behind the
wall clock) and its own CPU time. N passes when < 1 % of ticks were late and every vehicle
delivered >= 95 % of 50 Hz of both attitude and position; a failing N is run once more before
the search stops (other jobs on a shared machine cause hiccups). Meanwhile vehicle 1 gets a
SET_ATTITUDE_TARGET every 0.1 s with a distinct thrust value; the setpoint latency is the time
until an ATTITUDE_TARGET carrying that value arrives.

    python tools/bench_sitl.py [--json] [--max-vehicles 40] [--seconds 4]

``cpu_per_vehicle`` is the child's CPU seconds per wall second per vehicle (fraction of one core)
at the largest passing N. The machine may be shared: run it with ``nice`` and read the figures
as an upper bound on cost.
"""

import argparse
import json
import math
import multiprocessing as mp
import selectors
import socket
import statistics
import sys
import time
from multiprocessing.connection import Connection

from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
RATE_HZ = 50.0
STREAMS = (
    M.MAVLINK_MSG_ID_ATTITUDE,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
)
WARMUP_S = 1.0
MIN_RATE_FRACTION = 0.95
MAX_LATE_FRACTION = 0.01


def _serve(num_vehicles: int, conn: Connection) -> None:
    from fdm.sitl.server import SitlConfig, SitlFleet

    sitl = SitlFleet(SitlConfig(num_vehicles=num_vehicles, speedup=1.0, endpoint="udpin:127.0.0.1:0"))
    conn.send([e.spec.port for e in sitl.endpoints])
    sitl.start()
    conn.recv()  # measurement starts
    ticks0, late0, cpu0, wall0 = sitl.ticks_run, sitl.late_ticks, time.process_time(), time.perf_counter()
    conn.recv()  # measurement ends
    stats = {
        "ticks": sitl.ticks_run - ticks0,
        "late": sitl.late_ticks - late0,
        "cpu_s": time.process_time() - cpu0,
        "wall_s": time.perf_counter() - wall0,
    }
    sitl.stop()
    conn.send(stats)


def _msg_id(datagram: bytes) -> int | None:
    if len(datagram) >= 10 and datagram[0] == 0xFD:
        return datagram[7] | datagram[8] << 8 | datagram[9] << 16
    if len(datagram) >= 6 and datagram[0] == 0xFE:
        return datagram[5]
    return None


def run_fleet(num_vehicles: int, seconds: float) -> dict[str, float]:
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_serve, args=(num_vehicles, child), daemon=True)
    proc.start()
    ports = parent.recv()
    codec = mavlink.MAVLink(None, 255, 190)
    selector = selectors.DefaultSelector()
    socks = []
    for i, port in enumerate(ports):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.connect(("127.0.0.1", port))
        sock.setblocking(False)
        selector.register(sock, selectors.EVENT_READ, i)
        socks.append(sock)

    def send(i: int, msg: mavlink.MAVLink_message) -> None:
        socks[i].send(bytes(msg.pack(codec)))
        codec.seq = (codec.seq + 1) % 256

    for i in range(num_vehicles):
        send(i, codec.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0))
        for msg_id in (*STREAMS, M.MAVLINK_MSG_ID_ATTITUDE_TARGET):
            send(
                i,
                codec.command_long_encode(
                    i + 1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / RATE_HZ, 0, 0, 0, 0, 0
                ),
            )
    counts = [dict.fromkeys(STREAMS, 0) for _ in range(num_vehicles)]
    decoder = mavlink.MAVLink(None)
    latencies: list[float] = []
    pending: dict[int, float] = {}
    start = time.perf_counter()
    measuring = False
    next_setpoint = start
    marker = 0
    while True:
        now = time.perf_counter()
        if not measuring and now - start >= WARMUP_S:
            measuring = True
            measure_start = now
            parent.send("start")
            counts = [dict.fromkeys(STREAMS, 0) for _ in range(num_vehicles)]
        if measuring and now - measure_start >= seconds:
            break
        if now >= next_setpoint:
            marker = marker % 400 + 1
            thrust = 0.3 + marker * 0.001
            send(0, codec.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, thrust))
            if measuring:
                pending[marker] = now
            next_setpoint = now + 0.1
        wake = min(next_setpoint, measure_start + seconds if measuring else start + WARMUP_S)
        for key, _ in selector.select(max(0.0, wake - time.perf_counter())):
            sock, i = key.fileobj, key.data
            while True:
                try:
                    data = sock.recv(2048)
                except BlockingIOError:
                    break
                msg_id = _msg_id(data)
                if msg_id in counts[i]:
                    counts[i][msg_id] += 1
                elif msg_id == M.MAVLINK_MSG_ID_ATTITUDE_TARGET and i == 0 and pending:
                    thrust = decoder.decode(bytearray(data)).thrust
                    got = round((thrust - 0.3) / 0.001)
                    if got in pending:
                        latencies.append((time.perf_counter() - pending.pop(got)) * 1000.0)
    elapsed = time.perf_counter() - measure_start
    parent.send("stop")
    stats = parent.recv()
    proc.join(timeout=10)
    for sock in socks:
        sock.close()
    rates = [
        min(
            c[M.MAVLINK_MSG_ID_ATTITUDE],
            c[M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT],
            c[M.MAVLINK_MSG_ID_LOCAL_POSITION_NED],
        )
        / elapsed
        for c in counts
    ]
    late_fraction = stats["late"] / max(stats["ticks"], 1)
    return {
        "vehicles": num_vehicles,
        "late_fraction": late_fraction,
        "min_rate_hz": min(rates),
        "cpu_per_vehicle": stats["cpu_s"] / stats["wall_s"] / num_vehicles,
        "latency_ms_p50": statistics.median(latencies) if latencies else float("nan"),
        "passed": late_fraction < MAX_LATE_FRACTION and min(rates) >= MIN_RATE_FRACTION * RATE_HZ,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--max-vehicles", type=int, default=40, help="largest N to try, >= 1 (default 40)")
    parser.add_argument(
        "--seconds", type=float, default=4.0, help="measurement window per N, > 0 (default 4)"
    )
    args = parser.parse_args(argv)
    if args.max_vehicles < 1:
        parser.error(f"--max-vehicles {args.max_vehicles}: expected an integer >= 1")
    if not (args.seconds > 0 and math.isfinite(args.seconds)):
        parser.error(f"--seconds {args.seconds}: expected a number > 0")
    sizes = [1, *range(5, args.max_vehicles + 1, 5)]
    best: dict[str, float] | None = None
    results = []
    for n in sizes:
        result = run_fleet(n, args.seconds)
        if not result["passed"]:  # a shared machine hiccups: a failing N gets one more try
            results.append(result)
            result = run_fleet(n, args.seconds)
        results.append(result)
        if not args.json:
            r = result
            print(
                f"N={n:3d}  late={r['late_fraction'] * 100:5.2f}%  min rate={r['min_rate_hz']:5.1f} Hz  "
                f"cpu/vehicle={r['cpu_per_vehicle']:.3f}  latency p50={r['latency_ms_p50']:.1f} ms  "
                f"{'pass' if r['passed'] else 'FAIL'}",
                flush=True,
            )
        if not result["passed"]:
            break
        best = result
    summary = {
        "max_realtime_vehicles": int(best["vehicles"]) if best else 0,
        "cpu_per_vehicle": round(best["cpu_per_vehicle"], 4) if best else None,
        "setpoint_latency_ms_p50": round(best["latency_ms_p50"], 2) if best else None,
        "telemetry_hz": RATE_HZ,
        "runs": results,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        keys = ("max_realtime_vehicles", "cpu_per_vehicle", "setpoint_latency_ms_p50")
        print(" ".join(f"{k}={summary[k]}" for k in keys))
    return 0


if __name__ == "__main__":
    sys.exit(main())
