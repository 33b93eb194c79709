"""``uavnav plot``: draw the thesis figures from run directories or flight logs"""

import argparse

from uavnav.errors import NotBuiltError

NAME = "plot"
SUMMARY = "draw the thesis figures from run directories or flight logs"
DESCRIPTION = "draw the thesis figures from run directories or flight logs"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    raise NotBuiltError("'uavnav plot' is not built yet (issue 3)")
