"""The GCS's last-resort brake, below the policy and its safety layer.

The safety layer corrects each action with a linear model of the next few policy steps; through a
slow or lossy link its corrections act late, and a vehicle can be too fast to stop when they do.
The guard looks further: every control tick it predicts where each flying vehicle would go if it
kept the acceleration its attitude gives for the reaction time (the link's round trip, one tick,
and the attitude's response) and then braked as :func:`gcs.hold.brake_setpoint` brakes, and stops
that vehicle when

- that path would bring it closer than ``distance_m`` to another airborne vehicle doing the same
  (the pair closing; a pair already too close but parting is left alone), or
- its stopping point would lie outside the geofence less a margin (a box that always keeps the
  vehicle's own target and its reach radius inside), further out than the vehicle is now.

MAVLink names these responses MAV_COLLISION_ACTION_HOVER and FENCE_ACTION_HOLD; here the ground
station takes them, because the vehicles only ever see attitude setpoints. A stopped vehicle
brakes (:func:`gcs.hold.brake_setpoint`) until it is slower than :data:`RELEASE_SPEED_M_S`, holds
where it came to rest, and goes back to its policy once it has been held for :data:`MIN_HOLD_S`
and the policy's own setpoint would not threaten: its path is then predicted from the acceleration
that setpoint asks for, not from the braking attitude. (Judged by its attitude at rest, a pair
left close together looked safe, was released, and its policy flew it into its partner before the
guard could brake again.)
"""

import dataclasses

import numpy as np

from gcs.ekf import GRAVITY_M_S2
from gcs.hold import KD_PER_S, MAX_TILT_ACCEL_M_S2

ATTITUDE_RESPONSE_S = 0.2  # setpoint to tilt: the fdm autopilot's 10-degree pitch rises in 0.12 s
SAMPLE_S = 0.05
MIN_HOLD_S = 0.5
RELEASE_SPEED_M_S = 0.3
CLOSING_TOLERANCE_M = 0.01
GUARD_CAUSES = ("separation", "fence")  # why the guard held a vehicle, as summary.json counts it


@dataclasses.dataclass(frozen=True)
class GuardLimits:
    distance_m: float  # the separation a predicted path must keep
    fence_half_width_m: np.ndarray  # (N, 2) or (2,): the |north|, |east| a stopping point must keep


def horizontal_accel(euler_rad: np.ndarray) -> np.ndarray:
    """The horizontal acceleration (N, 2), north and east, that attitudes (N, 3) give at hover
    thrust (a = g tan(tilt), as :func:`gcs.hold.tilt_for` inverts it), at most the hold's tilt bound."""
    roll, pitch, yaw = (np.asarray(euler_rad, dtype=np.float64)[:, k] for k in range(3))
    forward, right = -GRAVITY_M_S2 * np.tan(pitch), GRAVITY_M_S2 * np.tan(roll)
    accel = np.stack(
        [np.cos(yaw) * forward - np.sin(yaw) * right, np.sin(yaw) * forward + np.cos(yaw) * right], axis=1
    )
    norm = np.linalg.norm(accel, axis=1, keepdims=True)
    limit = MAX_TILT_ACCEL_M_S2
    return np.where(norm > limit, accel * limit / np.maximum(norm, 1e-12), accel)


def braked_distance(speed: np.ndarray, braking_s: np.ndarray) -> np.ndarray:
    """How far a vehicle that starts to brake at ``speed`` has gone ``braking_s`` later under
    :func:`gcs.hold.brake_setpoint`: the tilt bound's deceleration while its demand saturates, then
    an exponential approach to rest at the hold's damping rate (``braking_s`` = inf: the stop)."""
    limit = MAX_TILT_ACCEL_M_S2
    saturated_below = limit / KD_PER_S  # the speed below which the demand KD v is within the bound
    hard_s = np.maximum(0.0, speed - saturated_below) / limit
    hard = np.minimum(braking_s, hard_s)
    hard_distance = speed * hard - 0.5 * limit * hard**2
    soft_speed = np.minimum(speed, saturated_below)
    soft_s = np.maximum(0.0, braking_s - hard_s)
    return hard_distance + soft_speed / KD_PER_S * -np.expm1(-KD_PER_S * soft_s)


def braking_paths(
    pos_ned: np.ndarray, vel_ned: np.ndarray, accel_ne: np.ndarray, reaction_s: np.ndarray
) -> np.ndarray:
    """Positions (T, N, 3) every :data:`SAMPLE_S`, and at rest last, of vehicles that keep their
    horizontal acceleration ``accel_ne`` (N, 2) for ``reaction_s`` (N,) and then brake along their
    velocity (:func:`braked_distance`); heights stay where they are."""
    vel = np.asarray(vel_ned, dtype=np.float64)[:, :2]
    accel = np.asarray(accel_ne, dtype=np.float64)
    late = vel + accel * reaction_s[:, None]  # the velocity when the brake starts to act
    speed = np.linalg.norm(late, axis=1)
    horizon = float(np.max(reaction_s + speed / MAX_TILT_ACCEL_M_S2)) + 3.0 / KD_PER_S
    t = np.append(np.arange(0.0, horizon, SAMPLE_S), np.inf)[:, None]  # (T, 1)
    coasting = np.minimum(t, reaction_s[None, :])[..., None]  # (T, N, 1)
    braked = braked_distance(speed[None, :], np.maximum(0.0, t - reaction_s[None, :]))  # (T, N)
    direction = np.divide(late, speed[:, None], out=np.zeros_like(late), where=speed[:, None] > 1e-9)
    paths = np.repeat(np.asarray(pos_ned, dtype=np.float64)[None], len(t), axis=0)
    coasted = vel[None] * coasting + 0.5 * accel[None] * coasting**2
    paths[..., :2] += coasted + braked[..., None] * direction[None]
    return paths


def threats(
    pos_ned: np.ndarray,
    vel_ned: np.ndarray,
    accel_ne: np.ndarray,
    reaction_s: np.ndarray,
    guarded: np.ndarray,
    airborne: np.ndarray,
    limits: GuardLimits,
) -> tuple[np.ndarray, np.ndarray]:
    """(separation, fence) flags (N,) for the ``guarded`` vehicles: whose braking path
    (:func:`braking_paths` from ``accel_ne``) comes within ``distance_m`` of an ``airborne``
    vehicle's while the pair closes, and whose stopping point leaves the fence's inner box further
    than the vehicle already is."""
    n = len(pos_ned)
    paths = braking_paths(pos_ned, vel_ned, accel_ne, reaction_s)
    separation = np.zeros(n, dtype=bool)
    if n > 1:
        gaps = np.linalg.norm(paths[:, :, None, :] - paths[:, None, :, :], axis=-1)  # (T, N, N)
        closest = gaps.min(axis=0)
        closing = closest < gaps[0] - CLOSING_TOLERANCE_M
        conflict = (closest < limits.distance_m) & closing & airborne[:, None] & airborne[None, :]
        conflict[np.eye(n, dtype=bool)] = False
        separation = guarded & conflict.any(axis=1)
    stop = np.abs(paths[-1, :, :2])
    now = np.abs(np.asarray(pos_ned, dtype=np.float64)[:, :2])
    outward = (stop > limits.fence_half_width_m) & (stop > now + CLOSING_TOLERANCE_M)
    fence = guarded & outward.any(axis=1)
    return separation, fence
