"""Subcommands of ``uavnav``.

Each module defines ``NAME``, ``SUMMARY`` (one line for ``uavnav --help``), ``DESCRIPTION``,
``add_arguments(parser)`` and ``run(args) -> int``. Modules import nothing heavy (torch, jsbsim,
pymavlink) at import time, so ``uavnav --help`` stays fast; ``run`` imports what it needs.
"""

from types import ModuleType

from uavnav.commands import eval_cmd, gcs_cmd, models_cmd, plot_cmd, sitl_cmd, train_cmd

COMMANDS: tuple[ModuleType, ...] = (train_cmd, eval_cmd, plot_cmd, models_cmd, sitl_cmd, gcs_cmd)
