"""``uavnav eval``: evaluate a trained model or checkpoint over test episodes"""

import argparse

from uavnav.errors import NotBuiltError

NAME = "eval"
SUMMARY = "evaluate a trained model or checkpoint over test episodes"
DESCRIPTION = "evaluate a trained model or checkpoint over test episodes"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    raise NotBuiltError("'uavnav eval' is not built yet (issue 3)")
