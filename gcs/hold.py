"""Position hold around a point from the EKF estimate: level-ish attitude setpoints for phases the
policy does not fly (ascent above the spawn point, hover at the target, waiting for the fleet).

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
ALT_GAIN_PER_S = 1.5
MAX_CLIMB_M_S = 1.0


def hold_setpoint(
    pos_ned: np.ndarray, vel_ned: np.ndarray, yaw_rad: float, hold_ned: np.ndarray
) -> tuple[float, float, float, float]:
    """(roll, pitch, yaw rate, climb rate) that bring one vehicle to ``hold_ned`` and keep it there."""
    accel_ne = KP_PER_S2 * (hold_ned[:2] - pos_ned[:2]) - KD_PER_S * vel_ned[:2]
    limit = GRAVITY_M_S2 * math.tan(MAX_TILT_RAD)
    norm = float(np.linalg.norm(accel_ne))
    if norm > limit:
        accel_ne = accel_ne * (limit / norm)
    cos_yaw, sin_yaw = math.cos(yaw_rad), math.sin(yaw_rad)
    forward = cos_yaw * accel_ne[0] + sin_yaw * accel_ne[1]
    right = -sin_yaw * accel_ne[0] + cos_yaw * accel_ne[1]
    pitch = -math.atan2(forward, GRAVITY_M_S2)
    roll = math.atan2(right, GRAVITY_M_S2)
    climb = float(np.clip(ALT_GAIN_PER_S * (pos_ned[2] - hold_ned[2]), -MAX_CLIMB_M_S, MAX_CLIMB_M_S))
    return roll, pitch, 0.0, climb


def as_setpoints(rows: list[tuple[float, float, float, float]]) -> AttitudeSetpoints:
    array = np.array(rows, dtype=float).reshape(-1, 4)
    return AttitudeSetpoints(array[:, 0], array[:, 1], array[:, 2], array[:, 3])
