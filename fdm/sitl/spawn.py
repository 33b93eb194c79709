"""Where the vehicles of a SITL fleet start: distinct, collision-free, around one home.

Default: a square grid centred on home with ``spacing_m`` between neighbours, all facing north.
A spawn file (YAML) lists one entry per vehicle, ``[north_m, east_m]`` or
``[north_m, east_m, yaw_deg]``; entries closer than ``min_separation_m`` or farther than
``MAX_SPAWN_DISTANCE_M`` from home are refused.
"""

import math
from pathlib import Path

import numpy as np
import yaml

from fdm.errors import FdmConfigError

MAX_SPAWN_DISTANCE_M = 10_000.0  # the flat-earth frame of fdm.sitl.geo is good to a few km


class SpawnError(FdmConfigError):
    """A spawn file that cannot be used; the message names the file, entry and problem."""


def grid_spawns(num_vehicles: int, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) NED positions on the ground (down = 0) and (N,) yaw, centred on the origin."""
    cols = math.ceil(math.sqrt(num_vehicles))
    rows = math.ceil(num_vehicles / cols)
    idx = np.arange(num_vehicles)
    north = (idx // cols - (rows - 1) / 2.0) * spacing_m
    east = (idx % cols - (cols - 1) / 2.0) * spacing_m
    return np.stack([north, east, np.zeros(num_vehicles)], axis=1), np.zeros(num_vehicles)


def load_spawns(path: Path, num_vehicles: int, min_separation_m: float) -> tuple[np.ndarray, np.ndarray]:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise SpawnError(f"{path}: cannot read spawn file ({exc})") from exc
    if isinstance(data, dict):
        data = data.get("spawns")
    if not isinstance(data, list) or len(data) != num_vehicles:
        got = len(data) if isinstance(data, list) else type(data).__name__
        raise SpawnError(
            f"{path}: expected a list of {num_vehicles} [north_m, east_m(, yaw_deg)] entries, got {got}"
        )
    pos = np.zeros((num_vehicles, 3))
    yaw = np.zeros(num_vehicles)
    for i, entry in enumerate(data):
        ok = isinstance(entry, list) and len(entry) in (2, 3)
        ok = ok and all(_is_number(v) for v in entry)
        if not ok:
            raise SpawnError(
                f"{path}: entry {i} is {entry!r}; expected [north_m, east_m] or [north_m, east_m, yaw_deg]"
            )
        if max(abs(entry[0]), abs(entry[1])) > MAX_SPAWN_DISTANCE_M:
            raise SpawnError(
                f"{path}: entry {i} is {entry!r}; "
                f"expected north and east within {MAX_SPAWN_DISTANCE_M:g} m of home"
            )
        pos[i, :2] = entry[:2]
        yaw[i] = math.radians(entry[2]) if len(entry) == 3 else 0.0
    for i in range(num_vehicles):
        for j in range(i):
            gap = float(np.linalg.norm(pos[i, :2] - pos[j, :2]))
            if gap < min_separation_m:
                raise SpawnError(
                    f"{path}: entries {j} and {i} are {gap:.2f} m apart; "
                    f"expected at least {min_separation_m} m"
                )
    return pos, yaw


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
