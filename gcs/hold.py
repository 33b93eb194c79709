"""Position hold around a point from the EKF estimate: level-ish attitude setpoints for phases the
policy does not fly (ascent above the spawn point, hover at the target, waiting for the fleet),
and the hard stop of the GCS's guard (:mod:`gcs.guard`).

A PD law on position gives a horizontal acceleration demand, limited by a tilt bound, rotated into
the body frame by the estimated yaw and turned into roll/pitch by small-angle flight mechanics
(a = g tan(tilt)). Altitude is the contract's proportional climb-rate loop.
"""

import math

import numpy as np

from gcs.ekf import GRAVITY_M_S2
from uavnav.backend import AttitudeSetpoints

KP_PER_S2 = 1.2
KD_PER_S = 1.8
MAX_TILT_RAD = math.radians(15.0)
MAX_TILT_ACCEL_M_S2 = GRAVITY_M_S2 * math.tan(MAX_TILT_RAD)  # the horizontal acceleration at the bound
ALT_GAIN_PER_S = 1.5
MAX_CLIMB_M_S = 1.0


def hold_setpoint(
    pos_ned: np.ndarray, vel_ned: np.ndarray, yaw_rad: float, hold_ned: np.ndarray
) -> tuple[float, float, float, float]:
    """(roll, pitch, yaw rate, climb rate) that bring one vehicle to ``hold_ned`` and keep it there."""
    accel_ne = KP_PER_S2 * (hold_ned[:2] - pos_ned[:2]) - KD_PER_S * vel_ned[:2]
    return (*tilt_for(accel_ne, yaw_rad), 0.0, climb_towards(pos_ned, hold_ned))


def brake_setpoint(
    pos_ned: np.ndarray, vel_ned: np.ndarray, yaw_rad: float, hold_ned: np.ndarray
) -> tuple[float, float, float, float]:
    """(roll, pitch, yaw rate, climb rate) that stop one vehicle's horizontal motion: the hold's
    damping alone (at the tilt bound above 1.46 m/s), no pull back to a point; the height held at
    ``hold_ned``'s. A harder gain overshoots into reverse through a link's delay."""
    accel_ne = -KD_PER_S * vel_ned[:2]
    return (*tilt_for(accel_ne, yaw_rad), 0.0, climb_towards(pos_ned, hold_ned))


def tilt_for(accel_ne: np.ndarray, yaw_rad: float) -> tuple[float, float]:
    """(roll, pitch) for a horizontal acceleration demand (north, east), limited to the tilt bound."""
    norm = float(np.linalg.norm(accel_ne))
    if norm > MAX_TILT_ACCEL_M_S2:
        accel_ne = accel_ne * (MAX_TILT_ACCEL_M_S2 / norm)
    cos_yaw, sin_yaw = math.cos(yaw_rad), math.sin(yaw_rad)
    forward = cos_yaw * accel_ne[0] + sin_yaw * accel_ne[1]
    right = -sin_yaw * accel_ne[0] + cos_yaw * accel_ne[1]
    return math.atan2(right, GRAVITY_M_S2), -math.atan2(forward, GRAVITY_M_S2)


def climb_towards(pos_ned: np.ndarray, hold_ned: np.ndarray) -> float:
    return float(np.clip(ALT_GAIN_PER_S * (pos_ned[2] - hold_ned[2]), -MAX_CLIMB_M_S, MAX_CLIMB_M_S))


def as_setpoints(rows: list[tuple[float, float, float, float]]) -> AttitudeSetpoints:
    array = np.array(rows, dtype=float).reshape(-1, 4)
    return AttitudeSetpoints(array[:, 0], array[:, 1], array[:, 2], array[:, 3])
