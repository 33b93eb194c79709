"""``uavnav train``: train MADDPG, PER-MADDPG or Safe-MADDPG from a config"""

import argparse

from uavnav.errors import NotBuiltError

NAME = "train"
SUMMARY = "train MADDPG, PER-MADDPG or Safe-MADDPG from a config"
DESCRIPTION = "train MADDPG, PER-MADDPG or Safe-MADDPG from a config"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    raise NotBuiltError("'uavnav train' is not built yet (issue 3)")
