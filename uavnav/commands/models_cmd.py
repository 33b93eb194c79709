"""``uavnav models``: list the shipped trained models"""

import argparse

from uavnav.errors import NotBuiltError

NAME = "models"
SUMMARY = "list the shipped trained models"
DESCRIPTION = "list the shipped trained models"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    raise NotBuiltError("'uavnav models' is not built yet (issue 3)")
