"""A non-learning baseline for the fleet world: steer by yaw and pitch from the observation alone.

It proves the world is solvable before RL touches it (issue 4) and is the baseline RL must beat;
``uavnav.policy.load_model("fleet-n3-scripted")`` serves it. Roll is held level by the contract,
so a vehicle can only accelerate along its heading: the controller asks for a horizontal
acceleration (towards a speed-limited approach velocity, away from close neighbours), yaws so
that the heading lines up with that acceleration -- near the target also backwards, so braking
needs no U-turn -- and pitches by the acceleration's component along the heading.
"""

import numpy as np

from uavnav.contract import ObsActionSpec

GRAVITY_M_S2 = 9.81


class ScriptedHeadingPolicy:
    """Implements :class:`uavnav.policy.Policy` for ``spec.world == "fleet"``; deterministic."""

    approach_gain_per_s = 0.8  # approach velocity per metre to the target
    max_approach_speed_m_s = 1.5
    velocity_gain_per_s = 2.0  # acceleration per m/s of velocity error
    yaw_gain_per_s = 3.0
    min_steer_accel_m_s2 = 0.15  # below this the heading is left alone (no chatter at the target)
    fold_radius_m = 1.0  # closer than this to the target, fly backwards rather than turn around
    avoid_radius_m = 1.2
    avoid_gain_m_s2 = 2.0
    swerve = 1.0  # sideways share of the avoidance push

    def __init__(self, spec: ObsActionSpec) -> None:
        if spec.world != "fleet":
            raise ValueError(f"ScriptedHeadingPolicy flies the fleet world, not the {spec.world} world")
        self._spec = spec
        p = spec.params
        self._arena = float(p["arena_half_m"])
        self._vel_scale = float(p["velocity_scale_m_s"])
        self._max_pitch = float(p["max_pitch_rad"])
        self._max_yaw_rate = float(p["max_yaw_rate_rad_s"])

    @property
    def spec(self) -> ObsActionSpec:
        return self._spec

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        n = self._spec.num_agents
        vel = obs[..., 3:5] * self._vel_scale
        to_target = obs[..., 9:11] * self._arena
        heading = obs[..., 12:14]  # cos, sin of yaw
        others = obs[..., 16 : 16 + 3 * (n - 1)].reshape(*obs.shape[:-1], n - 1, 3)[..., :2] * self._arena

        distance = np.linalg.norm(to_target, axis=-1, keepdims=True)
        speed = np.minimum(self.approach_gain_per_s * distance, self.max_approach_speed_m_s)
        wanted_vel = to_target / np.maximum(distance, 1e-6) * speed
        accel = self.velocity_gain_per_s * (wanted_vel - vel) + self._avoidance(others)

        forward = np.sum(accel * heading, axis=-1)
        sideways = heading[..., 0] * accel[..., 1] - heading[..., 1] * accel[..., 0]
        # angle from the heading to the acceleration; near the target it is folded into +-90 deg so
        # braking and small corrections are flown backwards instead of turning around
        angle = np.arctan2(sideways, forward)
        folded = np.mod(angle + np.pi / 2, np.pi) - np.pi / 2
        angle = np.where(distance[..., 0] < self.fold_radius_m, folded, angle)
        magnitude = np.linalg.norm(accel, axis=-1)
        yaw_rate = np.where(magnitude > self.min_steer_accel_m_s2, self.yaw_gain_per_s * angle, 0.0)

        max_accel = GRAVITY_M_S2 * np.tan(self._max_pitch)
        pitch_action = np.clip(forward / max_accel, -1.0, 1.0)
        yaw_action = np.clip(yaw_rate / self._max_yaw_rate, -1.0, 1.0)
        return np.stack([pitch_action, yaw_action], axis=-1)

    def _avoidance(self, others: np.ndarray) -> np.ndarray:
        """Horizontal push (..., 2) away from neighbours closer than ``avoid_radius_m``, with a
        sideways part to the right of the line to each neighbour so that two vehicles meeting
        head-on pass each other on the left instead of braking into a stand-off."""
        gap = np.linalg.norm(others, axis=-1, keepdims=True)
        towards = others / np.maximum(gap, 1e-6)
        to_the_right = np.stack([-towards[..., 1], towards[..., 0]], axis=-1)  # NED: north -> east
        strength = self.avoid_gain_m_s2 * np.clip(1.0 - gap / self.avoid_radius_m, 0.0, None)
        return np.sum((self.swerve * to_the_right - towards) * strength, axis=-2)
