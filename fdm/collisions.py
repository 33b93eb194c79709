"""Inter-vehicle contacts (numpy over pairs) and the crash rules (one vehicle, scalar math).

The crash rules run per vehicle in plain Python on purpose: for fleets of a few to ten vehicles
at the telemetry rate, a dozen float operations cost less than the per-call overhead of the same
operations as numpy ufuncs on tiny arrays (``tools/bench_fleet.py``).
"""

import dataclasses
import math

import numpy as np


def pair_contacts(pos_ned: np.ndarray, contact_distance_m: float) -> np.ndarray:
    """(N, N) symmetric boolean matrix of pairs closer than ``contact_distance_m``; diagonal False."""
    delta = pos_ned[:, None, :] - pos_ned[None, :, :]
    close = np.einsum("ijk,ijk->ij", delta, delta) < contact_distance_m**2
    np.fill_diagonal(close, False)
    return close


def new_contact_pairs(previous: np.ndarray, current: np.ndarray) -> int:
    """Pairs touching now that did not touch at the previous check (both matrices symmetric)."""
    return int(np.count_nonzero(current & ~previous)) // 2


@dataclasses.dataclass(frozen=True)
class CrashRules:
    """When a vehicle counts as crashed (see :meth:`crashed`)."""

    rest_height_m: float
    crash_speed_m_s: float
    crash_tilt_rad: float
    flip_tilt_rad: float
    geofence_m: float

    def crashed(
        self, altitude_m: float, previous_descent_m_s: float, cos_tilt: float, range_sq_m2: float
    ) -> bool:
        """A ground strike is touching the ground faster than ``crash_speed_m_s`` (the vertical
        speed at the previous check, since the contact stops the vehicle), or near the ground
        tilted past ``crash_tilt_rad`` (tipped over, props in the ground); a flip is tilting past
        ``flip_tilt_rad`` anywhere; a lost vehicle has left the geofence (``range_sq_m2`` is the
        squared horizontal distance from home). ``cos_tilt`` is cos(roll) cos(pitch)."""
        if altitude_m < self.rest_height_m + 0.02 and previous_descent_m_s > self.crash_speed_m_s:
            return True
        if altitude_m < self.rest_height_m + 0.15 and cos_tilt < math.cos(self.crash_tilt_rad):
            return True
        return cos_tilt < math.cos(self.flip_tilt_rad) or range_sq_m2 > self.geofence_m**2
