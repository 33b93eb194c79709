"""``uavnav gcs``: fly a mission over MAVLink with the trained policy and the safety layer"""

import argparse
import sys
from pathlib import Path

NAME = "gcs"
SUMMARY = "fly a mission over MAVLink with the trained policy and the safety layer"
DESCRIPTION = """\
Connect to every vehicle of a mission file (SITL or real; ArduPilot or PX4 conventions picked from
each HEARTBEAT), fly each to its target with the policy and the safety layer on EKF estimates, then
hover or land. Leaves a run directory: one .tlog per vehicle, flight.csv, summary.json and
trajectory.png. The mission schema is in docs/gcs.md.

example:
  uavnav gcs --mission configs/missions/three-uav.yaml --sitl --speedup 2
"""

# the codes of gcs.outcome.ExitCode (a test checks), written here so --help needs no gcs import
EPILOG = """\
exit codes:
  0    every vehicle reached its target, no separation or geofence violation
  2    bad mission file or flags (nothing flew)
  3    a healthy vehicle did not reach its target within timeouts.reach_s
  4    two vehicles came closer than min_separation_m
  5    a vehicle left the geofence (it was landed)
  6    a vehicle failed: never connected, refused a command, or lost its link
  130  interrupted (Ctrl-C): every vehicle was told to land
  when several kinds happen, the first of 4, 5, 6, 3 wins
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.add_argument("--mission", required=True, type=Path, help="mission YAML file")
    parser.add_argument(
        "--sitl", action="store_true", help="fly every vehicle on a local 'uavnav sitl' fleet started here"
    )
    parser.add_argument("--speedup", type=float, default=None, help="SITL speedup (passed to uavnav sitl)")
    parser.add_argument(
        "--personality", choices=("ardupilot", "px4"), default=None, help="local SITL autopilot conventions"
    )
    parser.add_argument("--out", type=Path, default=None, help="run directory (default: runs/gcs-TIMESTAMP)")
    parser.add_argument("--quiet", action="store_true", help="no live fleet table")


def _interrupt_on_sigterm() -> None:
    """SIGTERM and SIGINT both mean "land everyone and stop" (Ctrl-C even when the shell started
    us with SIGINT ignored, as background jobs are)."""
    import signal

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def run(args: argparse.Namespace) -> int:
    from gcs.mission import Personality, load_mission
    from gcs.mission_run import default_run_dir, fly_mission
    from gcs.pace import SLOW_PACE
    from uavnav.errors import UserError

    if args.speedup is not None and args.speedup <= 0:
        raise UserError(f"--speedup: got {args.speedup}, expected a number > 0")
    mission = load_mission(args.mission)
    _interrupt_on_sigterm()
    out_dir = args.out or default_run_dir()
    code, summary = fly_mission(
        mission,
        str(args.mission),
        out_dir,
        force_sitl=args.sitl,
        speedup=args.speedup,
        personality=Personality(args.personality) if args.personality else None,
        show_table=not args.quiet,
    )
    for vehicle in summary["vehicles"]:
        pace = vehicle["vehicle_clock_pace"]
        if pace is not None and pace < SLOW_PACE:
            print(
                f"uavnav gcs: warning: {vehicle['name']}'s clock ran at {pace:.2f} of mission time: the "
                "vehicle fell behind (a SITL too slow for its speedup?); rates and delays were not what "
                "the mission says, so fly it again at a lower --speedup",
                file=sys.stderr,
            )
    reached = sum(1 for v in summary["vehicles"] if v["reached"])
    print(
        f"{summary['exit_reason']}: {reached}/{len(summary['vehicles'])} vehicles reached their targets, "
        f"min separation {_metres(summary['min_separation_m'])}; run directory {out_dir}"
    )
    return int(code)


def _metres(value: float | None) -> str:
    return "n/a" if value is None else f"{value} m"
