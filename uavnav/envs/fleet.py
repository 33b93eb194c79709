"""The 3D fleet world of thesis Sec. 5.2-5.5: N JSBSim quadcopters flying to their own targets.

It drives any :class:`uavnav.backend.FleetBackend` (the in-process ``fdm.Fleet`` or the MAVLink
fleet of ``gcs``), so it never imports ``fdm``. One world per backend (``num_worlds == 1``).

Episode (Sec. 5.3.2): :meth:`FleetEnv.reset` places the vehicles on the ground, then flies a
deterministic ascent to ``cruise_alt_m`` (level, zero yaw rate, the contract's altitude-hold climb
rate) that is *not* part of the returned transitions; the policy then acts for ``episode_length``
steps of ``1 / control_hz`` seconds with a = [pitch, yaw] in [-1, 1]^2, mapped to setpoints by
:func:`uavnav.contract.fleet_actions_to_setpoints` (roll level, altitude held). Observations come
from :func:`uavnav.contract.fleet_observations`; metrics from :mod:`uavnav.metrics` exactly as in
the particle world (collision events once per contact, success = every agent within the reach
radius at the end). For policies that will fly through a ground station's links,
``action_delay_steps`` (plus a per-episode draw of up to ``action_delay_jitter_steps``) applies every
action that many policy steps late, and ``observe_previous_action`` appends the action each vehicle
was last given to its observation (the contract's ``previous_action`` field).

Reward per agent and step, ``reward: table52`` (thesis Table 5.2, with the table's garbled rows
read as follows; "angle" is the absolute heading error to the own target, "closer" means the 3D
distance to the target shrank during the step):

    angle > 1.5 rad                      -4
    0.1 <= angle <= 1.5, closer / not    +5 / -2
    angle < 0.1, closer / not            +10 / -2
    per other vehicle touched            -10

``reward: shaped`` is a smoother variant for learning: ``progress_weight * (d_prev - d)`` plus
``heading_weight * cos(angle)`` minus ``distance_weight * d``, plus ``reach_bonus`` while within
the reach radius, minus ``collision_penalty`` per other vehicle touched.

Either reward can also charge ``action_rate_weight * |a_t - a_{t-1}|^2`` per agent (the clipped
action given now against the one given last step; zeros before the first): a policy that flies
through a ground station's links should not reverse full pitch from one step to the next, since
each reversal reaches the vehicle a link delay late. With ``observe_previous_action`` the policy
sees a_{t-1}, so the term is a function of what it observes.
"""

import dataclasses
from collections import deque
from typing import Literal

import numpy as np

from uavnav import metrics
from uavnav.backend import AttitudeSetpoints, FleetBackend, FleetState
from uavnav.config import InvalidValue, setting
from uavnav.contract import (
    FleetContractParams,
    ObsActionSpec,
    altitude_hold_climb_rate,
    fleet_actions_to_setpoints,
    fleet_observations,
    fleet_spec,
    heading_error_rad,
    separation_constraints,
)
from uavnav.envs.base import StepResult
from uavnav.errors import ConfigError
from uavnav.flight_log import FlightLogWriter

_MAX_SPAWN_DRAWS = 1000


@dataclasses.dataclass(frozen=True)
class FleetEnvConfig:
    """The fleet world: arena, timing, task, reward, and the vehicle-side options. SI units."""

    num_agents: int = setting(3, ge=1)
    arena_half_m: float = setting(5.0, gt=0)  # the arena is [-arena_half_m, arena_half_m]^2
    cruise_alt_m: float = setting(1.0, gt=0)
    control_hz: float = setting(10.0, gt=0)  # policy rate; divides the fleet's telemetry rate
    episode_length: int = setting(200, ge=1)  # policy steps after the ascent
    reach_radius_m: float = setting(0.3, gt=0)
    collision_distance_m: float = setting(0.4, gt=0)  # centres closer than this touch
    spawn_separation_m: float = setting(1.0, gt=0)
    spawn_margin_m: float = setting(0.5, ge=0)  # spawns and targets stay this far inside the arena
    safety_margin_m: float = setting(0.2, ge=0)  # safety constraints keep collision distance + this
    ascent_tolerance_m: float = setting(0.05, gt=0)
    max_ascent_s: float = setting(8.0, gt=0)
    reward: Literal["table52", "shaped"] = "table52"
    progress_weight: float = setting(10.0, ge=0)  # shaped reward weights
    heading_weight: float = setting(0.5, ge=0)
    distance_weight: float = setting(0.1, ge=0)
    reach_bonus: float = setting(1.0, ge=0)
    collision_penalty: float = setting(10.0, ge=0)
    action_rate_weight: float = setting(0.0, ge=0)  # either reward: - w |a_t - a_{t-1}|^2
    # contract scales and limits (uavnav.contract.FleetContractParams)
    velocity_scale_m_s: float = setting(2.0, gt=0)
    max_pitch_rad: float = setting(0.2618, gt=0, lt=0.61)
    max_yaw_rate_rad_s: float = setting(1.5, gt=0)
    altitude_gain_per_s: float = setting(1.5, gt=0)
    max_climb_rate_m_s: float = setting(1.0, gt=0)
    # vehicle side (fdm.FleetConfig, built by uavnav.commands.fleet_backends)
    airframe: str = "mavic"
    physics_hz: float = setting(200.0, gt=0)
    telemetry_hz: float = setting(20.0, gt=0)
    sensors: bool = False  # sample the fleet's sensor models (the env itself flies on truth)
    # "ekf": observations from the GCS's EKF on the noisy sensors (gcs.estimated_fleet; needs sensors)
    observations: Literal["truth", "ekf"] = "truth"
    wind_north_m_s: float = 0.0
    wind_east_m_s: float = 0.0
    turbulence: Literal["none", "milspec"] = "none"
    turbulence_severity: int = setting(3, ge=1, le=7)
    # link latency, as a ground station's policy meets it: each episode applies every action
    # action_delay_steps + U{0, ..., action_delay_jitter_steps} policy steps late (level and no
    # yaw until the first arrives); observe_previous_action shows each vehicle the action it was
    # last given, the one still in flight
    action_delay_steps: int = setting(0, ge=0)
    action_delay_jitter_steps: int = setting(0, ge=0)
    observe_previous_action: bool = False

    def __post_init__(self) -> None:
        if self.observations == "ekf" and not self.sensors:
            raise InvalidValue("observations", self.observations, "'truth' unless sensors is true")
        if self.spawn_margin_m >= self.arena_half_m:
            expected = f"a number < arena_half_m ({self.arena_half_m})"
            raise InvalidValue("spawn_margin_m", self.spawn_margin_m, expected)

    @property
    def contract(self) -> FleetContractParams:
        return FleetContractParams(
            arena_half_m=self.arena_half_m,
            velocity_scale_m_s=self.velocity_scale_m_s,
            max_pitch_rad=self.max_pitch_rad,
            max_yaw_rate_rad_s=self.max_yaw_rate_rad_s,
            cruise_alt_m=self.cruise_alt_m,
            altitude_gain_per_s=self.altitude_gain_per_s,
            max_climb_rate_m_s=self.max_climb_rate_m_s,
        )

    @property
    def target_separation_m(self) -> float:
        """Targets this far apart let every vehicle sit inside its reach sphere untouched."""
        return self.collision_distance_m + 2.0 * self.reach_radius_m

    @property
    def safety_distance_m(self) -> float:
        return self.collision_distance_m + self.safety_margin_m


def table52_rewards(angle_rad: np.ndarray, closer: np.ndarray) -> np.ndarray:
    """Thesis Table 5.2 without the collision term, per agent (see the module docstring)."""
    approach = np.where(angle_rad < 0.1, 10.0, 5.0)
    return np.where(angle_rad > 1.5, -4.0, np.where(closer, approach, -2.0))


class FleetEnv:
    """One fleet world over a :class:`FleetBackend`; implements :class:`uavnav.envs.base.MultiAgentEnv`."""

    def __init__(self, config: FleetEnvConfig, backend: FleetBackend) -> None:
        if backend.num_vehicles != config.num_agents:
            raise ConfigError(
                f"num_agents: got {config.num_agents}, the fleet backend has {backend.num_vehicles} vehicles"
            )
        if not np.isclose(backend.control_period_s * config.control_hz, 1.0):
            raise ConfigError(
                f"control_hz: got {config.control_hz}, the fleet backend steps {backend.control_period_s} s"
            )
        self._config = config
        self._backend = backend
        self._params = config.contract
        self._spec = fleet_spec(config.num_agents, self._params, config.observe_previous_action)
        n = config.num_agents
        self._targets = np.zeros((n, 3))
        self._state: FleetState | None = None
        self._distance = np.zeros(n)
        self._touching = np.zeros((n, n), dtype=bool)
        self._setpoints = AttitudeSetpoints(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n))
        self._t = config.episode_length
        self._log: FlightLogWriter | None = None
        self._previous_actions = np.zeros((n, 2))
        self._in_flight: deque[np.ndarray] = deque()

    # -- MultiAgentEnv --------------------------------------------------------------------------

    @property
    def config(self) -> FleetEnvConfig:
        return self._config

    @property
    def spec(self) -> ObsActionSpec:
        return self._spec

    @property
    def num_worlds(self) -> int:
        return 1

    @property
    def num_agents(self) -> int:
        return self._config.num_agents

    @property
    def episode_length(self) -> int:
        return self._config.episode_length

    @property
    def step_seconds(self) -> float:
        return 1.0 / self._config.control_hz

    @property
    def targets(self) -> np.ndarray:
        return self._targets[None].copy()

    @property
    def backend(self) -> FleetBackend:
        return self._backend

    @property
    def state(self) -> FleetState:
        """The backend's state after the last reset or step (for flight logs and plots)."""
        if self._state is None:
            raise RuntimeError("FleetEnv.state before reset()")
        return self._state

    @property
    def setpoints(self) -> AttitudeSetpoints:
        """The setpoints sent in the last step (or the ascent)."""
        return self._setpoints

    @property
    def steps_taken(self) -> int:
        return self._t

    @property
    def action_delay_steps(self) -> int:
        """How many policy steps late this episode applies each action."""
        return len(self._in_flight)

    def record_to(self, log: FlightLogWriter | None) -> None:
        """Write every policy step (and the state after each ascent) to ``log``; None stops."""
        self._log = log

    def reset(self, seed: int) -> np.ndarray:
        """Spawn on the ground, draw targets at cruise altitude, fly the ascent; observations (1, N, D)."""
        cfg = self._config
        rng = np.random.default_rng(seed)
        n = cfg.num_agents
        half = cfg.arena_half_m - cfg.spawn_margin_m
        spawn = np.zeros((n, 3))
        spawn[:, :2] = _spread_points(rng, n, half, cfg.spawn_separation_m, "spawn points")
        self._targets = np.zeros((n, 3))
        self._targets[:, :2] = _spread_points(rng, n, half, cfg.target_separation_m, "targets")
        self._targets[:, 2] = -cfg.cruise_alt_m
        yaw = rng.uniform(-np.pi, np.pi, size=n)
        backend_seed = int(rng.integers(2**31))
        delay = cfg.action_delay_steps
        if cfg.action_delay_jitter_steps:
            delay += int(rng.integers(cfg.action_delay_jitter_steps + 1))
        self._in_flight = deque(np.zeros((n, 2)) for _ in range(delay))
        self._previous_actions = np.zeros((n, 2))
        self._state = self._backend.reset(spawn, yaw, backend_seed)
        self._ascend()
        state = self.state
        self._distance = _norm(self._targets - state.pos_ned)
        self._touching = metrics.contacts(state.pos_ned, cfg.collision_distance_m)
        self._t = 0
        self._write_log(self._distance <= cfg.reach_radius_m)
        return self._observations()[None]

    def step(self, actions: np.ndarray) -> StepResult:
        cfg = self._config
        n = cfg.num_agents
        if self._t >= cfg.episode_length:
            raise RuntimeError("FleetEnv.step() before reset() or after the episode ended")
        if np.shape(actions) != (1, n, 2):
            raise ValueError(f"actions: shape {np.shape(actions)}, expected (1, {n}, 2)")
        state = self.state
        given = np.array(actions[0], dtype=np.float64)  # a copy; the contract clips it in both uses
        applied = given
        if self._in_flight:
            self._in_flight.append(given)
            applied = self._in_flight.popleft()
        action_change = np.clip(given, -1.0, 1.0) - np.clip(self._previous_actions, -1.0, 1.0)
        self._previous_actions = given
        self._setpoints = fleet_actions_to_setpoints(applied, -state.pos_ned[:, 2], self._params)
        self._state = state = self._backend.step(self._setpoints)
        self._t += 1

        pos = state.pos_ned
        distance = _norm(self._targets - pos)
        angle = np.abs(heading_error_rad(pos, state.euler_rad[:, 2], self._targets))
        reached = distance <= cfg.reach_radius_m
        distances = metrics.pair_distances(pos)
        touching = metrics.contacts_from_distances(distances, cfg.collision_distance_m)
        collisions = metrics.new_contact_events(self._touching, touching)
        partners = touching.sum(axis=0) + touching.sum(axis=1)
        if cfg.reward == "table52":
            rewards = table52_rewards(angle, distance < self._distance)
        else:
            rewards = (
                cfg.progress_weight * (self._distance - distance)
                + cfg.heading_weight * np.cos(angle)
                - cfg.distance_weight * distance
                + cfg.reach_bonus * reached
            )
        rewards = rewards - cfg.collision_penalty * partners
        rewards = rewards - cfg.action_rate_weight * np.sum(action_change**2, axis=-1)
        self._distance = distance
        self._touching = touching
        self._write_log(reached)
        return StepResult(
            obs=self._observations()[None],
            rewards=rewards[None],
            dones=np.array([self._t >= cfg.episode_length]),
            collisions=np.array([collisions]),
            reached=reached[None],
            min_separation=np.array([float(np.min(distances))]),
            positions=pos[None].copy(),
        )

    def constraint_values(self) -> np.ndarray:
        return separation_constraints(self.state.pos_ned[None], self._config.safety_distance_m)

    # -- internals -----------------------------------------------------------------------------

    def _ascend(self) -> None:
        """Level climb to the cruise altitude; ends when every vehicle is within tolerance and slow."""
        cfg = self._config
        n = cfg.num_agents
        zeros = np.zeros(n)
        for _ in range(int(np.ceil(cfg.max_ascent_s * cfg.control_hz))):
            state = self.state
            altitude = -state.pos_ned[:, 2]
            settled = (np.abs(altitude - cfg.cruise_alt_m) < cfg.ascent_tolerance_m) & (
                np.abs(state.vel_ned[:, 2]) < 0.1
            )
            if settled.all():
                return
            climb = altitude_hold_climb_rate(altitude, self._params)
            self._setpoints = AttitudeSetpoints(zeros, zeros, zeros, climb)
            self._state = self._backend.step(self._setpoints)

    def _write_log(self, reached: np.ndarray) -> None:
        if self._log is not None:
            log, targets = self._log, self._targets
            log.write_state(self.state, setpoints=self._setpoints, targets_ned=targets, reached=reached)

    def _observations(self) -> np.ndarray:
        # a backend that estimates (gcs.estimated_fleet) reports truth plus what the GCS would see
        state = getattr(self.state, "estimate", self.state)
        previous = self._previous_actions if self._config.observe_previous_action else None
        return fleet_observations(
            state.pos_ned,
            state.vel_ned,
            state.rates_body,
            state.euler_rad[:, 2],
            self._targets,
            self._params,
            previous,
        )


def _norm(vectors: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("...i,...i->...", vectors, vectors))


def _spread_points(rng: np.random.Generator, n: int, half: float, separation: float, what: str) -> np.ndarray:
    """N uniform points in [-half, half]^2, pairwise at least ``separation`` apart (rejection)."""
    points = rng.uniform(-half, half, size=(n, 2))
    earlier = np.tril(np.ones((n, n), dtype=bool), k=-1)
    for _ in range(_MAX_SPAWN_DRAWS):
        too_close = np.any((metrics.pair_distances(points) < separation) & earlier, axis=-1)
        if not too_close.any():
            return points
        points[too_close] = rng.uniform(-half, half, size=(int(too_close.sum()), 2))
    raise ConfigError(
        f"cannot place {n} {what} {separation:g} m apart in [{-half:g}, {half:g}]^2 m; "
        "use fewer agents, a larger arena_half_m or a smaller separation"
    )
