"""The 2D particle world of thesis Sec. 5.1: N UAVs, each flying to its own target, in B worlds at once.

The physics is the multi-agent particle environment's damped point mass (MPE, Lowe et al. 2017),
vectorised with numpy over B independent worlds: per policy step of ``dt`` seconds ::

    v <- (1 - damping) v + acceleration * a * dt        a in [-1, 1]^2 (clipped)
    v <- v * min(1, max_speed / |v|)                    speed cap
    p <- p + v dt                                       then clamped to the arena if ``walls``

With the defaults (dt 0.1 s, damping 0.25, acceleration 5, max speed 1.5) an agent at full action
reaches the speed cap after 3 steps and crosses the whole [-1, 1] arena (corner to corner, 2.7
units) in 18 of the 60 steps. Agents have no collision response: they pass through each other.

Reward of agent i after a step, thesis Table 5.1 (read as a function of the state after the step):
``-distance_weight * |target_i - p_i|``, plus ``reach_bonus`` while within ``reach_radius`` of its
target (or only the first time, see :class:`ReachBonus`), minus ``collision_penalty`` for every other
agent it touches (or only when a contact begins, see :class:`CollisionPenalty`). Two agents touch when
their centres are closer than twice ``agent_radius``; collision *events* (``StepResult.collisions``)
are counted once per contact by :mod:`uavnav.metrics`. docs/particle-world.md explains the choices.
"""

import dataclasses
import enum
import functools

import numpy as np

from uavnav import metrics
from uavnav.config import InvalidValue, setting
from uavnav.contract import ObsActionSpec, particle_observations, particle_spec, separation_constraints
from uavnav.envs.base import StepResult
from uavnav.errors import ConfigError

_MAX_SPAWN_DRAWS = 1000


class ReachBonus(enum.Enum):
    """When the reach bonus is paid."""

    EVERY_STEP = "every_step"  # each step the agent is within the reach radius (a function of the state)
    FIRST_REACH = "first_reach"  # once per episode, on the first step within the reach radius


class CollisionPenalty(enum.Enum):
    """When the collision penalty is charged, per other agent touched."""

    PER_STEP = "per_step"  # each step two agents touch (a function of the state)
    PER_CONTACT = "per_contact"  # once per contact event, as the collision metric counts them


@dataclasses.dataclass(frozen=True)
class ParticleWorldConfig:
    """The particle world: arena, bodies, physics and reward. Lengths in arena units, time in seconds."""

    num_agents: int = setting(3, ge=1)
    arena_half: float = setting(1.0, gt=0)  # the arena is [-arena_half, arena_half]^2
    agent_radius: float = setting(0.05, gt=0)  # agents touch below 2 * agent_radius between centres
    reach_radius: float = setting(0.1, gt=0)  # an agent has reached its target within this distance
    episode_length: int = setting(60, ge=1)  # policy steps (thesis Table 5.4)
    dt: float = setting(0.1, gt=0)  # seconds of physics per policy step
    damping: float = setting(0.25, ge=0, lt=1)  # fraction of velocity lost per step (MPE)
    acceleration: float = setting(5.0, gt=0)  # arena units / s^2 per unit of action
    max_speed: float = setting(1.5, gt=0)  # arena units / s
    walls: bool = True  # inelastic walls: agents stay in the arena, stopped across the wall
    distance_weight: float = setting(0.1, ge=0)  # thesis constant C (Sec. 5.5.1)
    reach_bonus: float = setting(10.0, ge=0)
    reach_bonus_mode: ReachBonus = ReachBonus.EVERY_STEP
    collision_penalty: float = setting(10.0, ge=0)
    collision_penalty_mode: CollisionPenalty = CollisionPenalty.PER_STEP
    spawn_margin: float = setting(0.05, ge=0)  # spawned agents are >= collision distance + this apart
    safety_margin: float = setting(0.05, ge=0)  # safety constraints keep collision distance + this

    def __post_init__(self) -> None:
        if self.agent_radius >= self.arena_half:
            raise InvalidValue(
                "agent_radius", self.agent_radius, f"a number < arena_half ({self.arena_half})"
            )

    @property
    def collision_distance(self) -> float:
        """Centre distance below which two agents touch."""
        return 2.0 * self.agent_radius

    @property
    def spawn_separation(self) -> float:
        """Smallest distance between two agents at reset."""
        return self.collision_distance + self.spawn_margin

    @property
    def target_separation(self) -> float:
        """Smallest distance between two targets: every agent can sit in its reach circle untouched."""
        return self.collision_distance + 2.0 * self.reach_radius

    @property
    def safety_distance(self) -> float:
        """The separation the safety-layer constraints ask for."""
        return self.collision_distance + self.safety_margin


class ParticleEnv:
    """B particle worlds stepped together; implements :class:`uavnav.envs.base.MultiAgentEnv`.

    All worlds share one clock: they start at :meth:`reset` and end together after
    ``episode_length`` steps, when :meth:`step` reports ``dones`` and refuses to go on until reset.
    """

    def __init__(self, config: ParticleWorldConfig, num_worlds: int = 1) -> None:
        if num_worlds < 1:
            raise ConfigError(f"num_worlds: got {num_worlds!r}, expected an integer >= 1")
        self._config = config
        self._spec = particle_spec(config.num_agents)
        shape = (num_worlds, config.num_agents, 2)
        self._pos = np.zeros(shape)
        self._vel = np.zeros(shape)
        self._targets = np.zeros(shape)
        self._scratch = np.zeros(shape)
        self._touching = np.zeros((num_worlds, config.num_agents, config.num_agents), dtype=bool)  # i < j
        self._ever_reached = np.zeros(shape[:2], dtype=bool)
        self._t = config.episode_length  # no episode until reset()

    @property
    def config(self) -> ParticleWorldConfig:
        return self._config

    @property
    def spec(self) -> ObsActionSpec:
        return self._spec

    @property
    def num_worlds(self) -> int:
        return self._pos.shape[0]

    @property
    def num_agents(self) -> int:
        return self._config.num_agents

    @property
    def episode_length(self) -> int:
        return self._config.episode_length

    @property
    def step_seconds(self) -> float:
        return self._config.dt

    @property
    def targets(self) -> np.ndarray:
        return self._targets.copy()

    @property
    def positions(self) -> np.ndarray:
        return self._pos.copy()

    @property
    def velocities(self) -> np.ndarray:
        return self._vel.copy()

    @property
    def steps_taken(self) -> int:
        """Policy steps since the last reset."""
        return self._t

    def reset(self, seed: int) -> np.ndarray:
        """New agents and targets in every world, drawn from ``numpy.random.default_rng(seed)``."""
        rng = np.random.default_rng(seed)
        cfg = self._config
        half = cfg.arena_half - cfg.agent_radius
        self._pos[:] = _spread_points(rng, self._pos.shape, half, cfg.spawn_separation, "agents")
        self._targets[:] = _spread_points(rng, self._targets.shape, half, cfg.target_separation, "targets")
        self._vel[:] = 0.0
        self._touching[:] = metrics.contacts(self._pos, cfg.collision_distance)
        self._ever_reached[:] = False
        self._t = 0
        return self._observations()

    def set_state(self, positions: np.ndarray, velocities: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Start an episode from given arrays (B, N, 2); for tests, plots and scripted scenarios."""
        for name, value in (("positions", positions), ("velocities", velocities), ("targets", targets)):
            if np.shape(value) != self._pos.shape:
                raise ValueError(f"{name}: shape {np.shape(value)}, expected {self._pos.shape}")
        self._pos[:] = positions
        self._vel[:] = velocities
        self._targets[:] = targets
        self._touching[:] = metrics.contacts(self._pos, self._config.collision_distance)
        self._ever_reached[:] = False
        self._t = 0
        return self._observations()

    def step(self, actions: np.ndarray) -> StepResult:
        """Advance every world by one policy step; ``actions`` (B, N, 2) are clipped to [-1, 1]."""
        if self._t >= self._config.episode_length:
            raise RuntimeError("ParticleEnv.step() before reset() or after the episode ended")
        if np.shape(actions) != self._pos.shape:
            raise ValueError(f"actions: shape {np.shape(actions)}, expected {self._pos.shape}")
        cfg = self._config
        self._integrate(actions)
        self._t += 1

        to_target = _norm(self._targets - self._pos)
        reached = to_target <= cfg.reach_radius
        rewards = to_target * -cfg.distance_weight
        if cfg.reach_bonus_mode is ReachBonus.EVERY_STEP:
            np.add(rewards, cfg.reach_bonus, out=rewards, where=reached)
        else:
            np.add(rewards, cfg.reach_bonus, out=rewards, where=reached & ~self._ever_reached)
            self._ever_reached |= reached

        num_worlds = self._pos.shape[0]
        distances = metrics.pair_distances(self._pos)
        touching = metrics.contacts_from_distances(distances, cfg.collision_distance)
        if np.logical_or.reduce(touching, axis=None):  # new contacts are a subset of the touching pairs
            collisions = metrics.new_contact_events(self._touching, touching)
            if cfg.collision_penalty_mode is CollisionPenalty.PER_STEP:
                charged = touching
            else:
                charged = touching & ~self._touching
            partners = np.add.reduce(charged, axis=-1) + np.add.reduce(charged, axis=-2)
            rewards -= cfg.collision_penalty * partners
        else:
            collisions = np.zeros(num_worlds, dtype=np.int_)
        self._touching = touching

        return StepResult(
            obs=self._observations(),
            rewards=rewards,
            dones=np.full(num_worlds, self._t >= cfg.episode_length),
            collisions=collisions,
            reached=reached,
            min_separation=np.minimum.reduce(distances.reshape(num_worlds, -1), axis=-1),
            positions=self._pos.copy(),
        )

    def constraint_values(self) -> np.ndarray:
        """``safety_distance - |p_j - p_i|`` (B, N, N - 1), safe when <= 0 (the safety layer's c)."""
        return separation_constraints(self._pos, self._config.safety_distance)

    def _integrate(self, actions: np.ndarray) -> None:
        """One semi-implicit Euler step of the damped point mass, in place; actions are clipped first.

        Branch-free on purpose: every step costs the same few ufunc calls on preallocated arrays.
        """
        cfg = self._config
        pos, vel, scratch = self._pos, self._vel, self._scratch
        np.minimum(actions, 1.0, out=scratch)
        np.maximum(scratch, -1.0, out=scratch)
        scratch *= cfg.acceleration * cfg.dt
        vel *= 1.0 - cfg.damping
        vel += scratch
        speed = _norm(vel)
        np.maximum(speed, cfg.max_speed, out=speed)
        np.divide(cfg.max_speed, speed, out=speed)  # the speed cap's scale factor, <= 1
        vel *= speed[..., None]
        np.multiply(vel, cfg.dt, out=scratch)
        pos += scratch
        if cfg.walls:  # inelastic walls: clamp, and stop the motion across the wall
            limit = cfg.arena_half - cfg.agent_radius
            np.minimum(pos, limit, out=pos)
            np.maximum(pos, -limit, out=pos)
            np.abs(pos, out=scratch)
            np.copyto(vel, 0.0, where=scratch >= limit)

    def _observations(self) -> np.ndarray:
        return particle_observations(self._pos, self._vel, self._targets)


def _norm(vectors: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis (faster than ``np.linalg.norm`` on small arrays)."""
    return np.sqrt(np.einsum("...i,...i->...", vectors, vectors))


@functools.cache
def _lower_pairs(n: int) -> np.ndarray:
    """(N, N) mask, True at [i, j] for j < i."""
    mask = np.tril(np.ones((n, n), dtype=bool), k=-1)
    mask.flags.writeable = False
    return mask


def _spread_points(
    rng: np.random.Generator, shape: tuple[int, int, int], half: float, separation: float, what: str
) -> np.ndarray:
    """Uniform points (B, N, 2) in [-half, half]^2, pairwise at least ``separation`` apart per world.

    All points are drawn at once; then, until no pair is too close, every point that is too close to
    a point of lower index in its world is drawn again (vectorised rejection over worlds and points).
    """
    points = rng.uniform(-half, half, size=shape)
    earlier = _lower_pairs(shape[1])
    for _ in range(_MAX_SPAWN_DRAWS):
        too_close = np.logical_or.reduce((metrics.pair_distances(points) < separation) & earlier, axis=-1)
        if not np.logical_or.reduce(too_close, axis=None):
            return points
        points[too_close] = rng.uniform(-half, half, size=(int(too_close.sum()), 2))
    raise ConfigError(
        f"cannot place {shape[1]} {what} {separation:g} apart in [{-half:g}, {half:g}]^2; "
        "use fewer agents, a larger arena_half or smaller radii"
    )
