"""Inter-vehicle contacts and crash rules, vectorised over the fleet (numpy, no pair loops)."""

import numpy as np


def pair_contacts(pos_ned: np.ndarray, contact_distance_m: float) -> np.ndarray:
    """(N, N) symmetric boolean matrix of pairs closer than ``contact_distance_m``; diagonal False."""
    delta = pos_ned[:, None, :] - pos_ned[None, :, :]
    close = np.einsum("ijk,ijk->ij", delta, delta) < contact_distance_m**2
    np.fill_diagonal(close, False)
    return close


def new_contact_pairs(previous: np.ndarray, current: np.ndarray) -> int:
    """Pairs (i < j) touching now that did not touch at the previous check."""
    return int(np.sum(np.triu(current & ~previous, k=1)))


def tilt_rad(euler_rad: np.ndarray) -> np.ndarray:
    """Angle (N,) between the body z axis and the vertical."""
    cos_tilt = np.cos(euler_rad[:, 0]) * np.cos(euler_rad[:, 1])
    return np.arccos(np.clip(cos_tilt, -1.0, 1.0))


def crash_flags(
    altitude_m: np.ndarray,
    previous_descent_m_s: np.ndarray,
    tilt: np.ndarray,
    horizontal_range_m: np.ndarray,
    *,
    rest_height_m: float,
    crash_speed_m_s: float,
    crash_tilt_rad: float,
    flip_tilt_rad: float,
    geofence_m: float,
) -> np.ndarray:
    """Which vehicles (N,) crashed since the last check.

    A ground strike is touching the ground faster than ``crash_speed_m_s`` (vertical speed at the
    previous check, since the contact stops the vehicle), or near the ground tilted past
    ``crash_tilt_rad`` (tipped over, props in the ground); a flip is tilting past
    ``flip_tilt_rad`` anywhere; a lost vehicle has left the geofence.
    """
    on_ground = altitude_m < rest_height_m + 0.02
    near_ground = altitude_m < rest_height_m + 0.15
    strike = on_ground & (previous_descent_m_s > crash_speed_m_s)
    tipped = near_ground & (tilt > crash_tilt_rad)
    return strike | tipped | (tilt > flip_tilt_rad) | (horizontal_range_m > geofence_m)
