"""uavnav: multi-UAV navigation with Safe-MADDPG.

The learning core (environments, algorithms, the observation/action contract, checkpoints,
evaluation and plots) and the ``uavnav`` command line.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("uavnav")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"
