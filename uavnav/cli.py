"""The ``uavnav`` command line: one entry point, one module per subcommand.

This is the one place that wires the three packages together: a subcommand's ``run`` imports
``fdm`` or ``gcs`` when it needs them, never this module or the rest of ``uavnav`` at import time.
Every :class:`~uavnav.errors.UserError` ends as one line on stderr and its exit code (2).
"""

import argparse
import sys
from collections.abc import Sequence

from uavnav import __version__
from uavnav.commands import COMMANDS
from uavnav.errors import UserError

EPILOG = """\
typical use:
  uavnav sitl --vehicles 3                      a local SITL fleet, one MAVLink endpoint per vehicle
  uavnav gcs --mission configs/missions/three-uav.yaml --sitl
                                                fly the shipped 3-UAV mission on a local SITL fleet
  uavnav train --config configs/train/particle-n3-safe-maddpg.yaml
  uavnav eval --model particle-n3-safe-maddpg --episodes 1000 --seed 7 --json
  uavnav models                                 list the shipped trained models

run 'uavnav COMMAND --help' for the options of one command.
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uavnav",
        description="Multi-UAV navigation with Safe-MADDPG: train policies in a 2D particle world or "
        "a JSBSim quadcopter fleet, simulate vehicles behind MAVLink, and fly them from a ground station.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"uavnav {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in COMMANDS:
        sub = subparsers.add_parser(
            command.NAME,
            help=command.SUMMARY,
            description=command.DESCRIPTION,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        command.add_arguments(sub)
        sub.set_defaults(run=command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args))
    except UserError as exc:
        print(f"uavnav {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"uavnav {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
