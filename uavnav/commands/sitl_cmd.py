"""``uavnav sitl``: run a simulated fleet, one MAVLink endpoint per JSBSim quadcopter"""

import argparse

from uavnav.errors import NotBuiltError

NAME = "sitl"
SUMMARY = "run a simulated fleet, one MAVLink endpoint per JSBSim quadcopter"
DESCRIPTION = "run a simulated fleet, one MAVLink endpoint per JSBSim quadcopter"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    raise NotBuiltError("'uavnav sitl' is not built yet (issue 5)")
