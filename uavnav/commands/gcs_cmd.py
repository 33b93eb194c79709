"""``uavnav gcs``: fly a mission over MAVLink with the trained policy and the safety layer"""

import argparse

from uavnav.errors import NotBuiltError

NAME = "gcs"
SUMMARY = "fly a mission over MAVLink with the trained policy and the safety layer"
DESCRIPTION = "fly a mission over MAVLink with the trained policy and the safety layer"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    raise NotBuiltError("'uavnav gcs' is not built yet (issue 7)")
