"""The observation/action contract: the one place an observation vector is built.

The training environments and the ground station call these functions, so a policy sees the same
numbers in training and in flight. A checkpoint stores the :class:`ObsActionSpec` it was trained
with; :func:`check_spec` refuses a mismatch with a message that says what differs.

Particle world (2D), per agent i, in arena units:
    own position (2), own velocity (2), own target minus own position (2),
    every other agent's position minus own position, in agent order (2 each)
    -> 6 + 2 (N - 1) values; 10 for N = 3 as in thesis Sec. 5.6.1.

Fleet world (3D), per vehicle i, positions scaled by the arena half-width, NED frame:
    own position (3), own velocity (3, by ``velocity_scale_m_s``), body rates p q r (3, rad/s),
    own target minus own position (3), cos and sin of own yaw (2),
    cos and sin of the heading error to the target (2) -- the heading the agent steers by yaw --
    every other vehicle's position minus own position, in vehicle order (3 each)
    -> 16 + 3 (N - 1) values; with ``previous_action`` (a world trained for link latency) the
    action this vehicle was last given follows (2), since under latency it is still in flight.

Fleet action a = [pitch, yaw] in [-1, 1]^2: ``a[0] = +1`` tilts nose down by ``max_pitch_rad`` (flies
forward), ``a[1]`` commands a yaw rate of ``a[1] * max_yaw_rate_rad_s`` (positive turns clockwise seen
from above, i.e. north towards east). Roll is held level and altitude is held at ``cruise_alt_m`` by
a proportional climb-rate loop that is part of this contract.

Pair states (for the safety layer's ``pair_state`` input): for agent i and each other agent j, in
the order of the observation, the state of that one separation, read from the joint observation:
    horizontal distance, closing speed, crossing speed (relative velocity across the line of sight,
    positive to the right), then per world
    particle: line-of-sight unit vector (2), own velocity (2), the partner's velocity (2) -> 9;
    fleet: vertical offset and vertical relative speed, the line-of-sight unit vector in the own and
    in the partner's heading frame (forward, right; 2 + 2), own and partner's horizontal velocity
    in their heading frames (2 + 2) -> 13; with ``previous_action`` in the layout, the own and the
    partner's previous actions follow (2 + 2) -> 17.
Distances are in metres (arena units in the particle world), speeds per second. Pitch acts along
the heading, so the heading frames are what makes a pitch's effect on the separation learnable.
"""

import dataclasses
import functools
from typing import Any, Literal

import numpy as np

from uavnav.backend import AttitudeSetpoints
from uavnav.errors import UserError

SPEC_VERSION = 1

World = Literal["particle", "fleet"]


@dataclasses.dataclass(frozen=True)
class FleetContractParams:
    """The scales and limits that turn fleet states into observations and actions into setpoints."""

    arena_half_m: float = 5.0
    velocity_scale_m_s: float = 2.0
    max_pitch_rad: float = 0.2618  # 15 degrees
    max_yaw_rate_rad_s: float = 1.5
    cruise_alt_m: float = 1.0
    altitude_gain_per_s: float = 1.5
    max_climb_rate_m_s: float = 1.0


@dataclasses.dataclass(frozen=True)
class ObsActionSpec:
    """What a policy was trained on: checked before a checkpoint drives anything."""

    world: World
    num_agents: int
    obs_dim: int
    action_dim: int
    layout: tuple[str, ...]
    params: dict[str, float]
    version: int = SPEC_VERSION

    def to_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "layout": list(self.layout)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ObsActionSpec":
        return cls(**{**data, "layout": tuple(data["layout"])})


def particle_obs_dim(num_agents: int) -> int:
    return 6 + 2 * (num_agents - 1)


PREVIOUS_ACTION_FIELD = "previous_action:2"


def fleet_obs_dim(num_agents: int, previous_action: bool = False) -> int:
    return 16 + 3 * (num_agents - 1) + (2 if previous_action else 0)


def particle_spec(num_agents: int) -> ObsActionSpec:
    return ObsActionSpec(
        world="particle",
        num_agents=num_agents,
        obs_dim=particle_obs_dim(num_agents),
        action_dim=2,
        layout=("pos:2", "vel:2", "target_rel:2", f"others_rel:{2 * (num_agents - 1)}"),
        params={},
    )


def fleet_spec(num_agents: int, params: FleetContractParams, previous_action: bool = False) -> ObsActionSpec:
    layout = (
        "pos_ned:3",
        "vel_ned:3",
        "rates_body:3",
        "target_rel_ned:3",
        "yaw_cos_sin:2",
        "heading_error_cos_sin:2",
        f"others_rel_ned:{3 * (num_agents - 1)}",
    )
    return ObsActionSpec(
        world="fleet",
        num_agents=num_agents,
        obs_dim=fleet_obs_dim(num_agents, previous_action),
        action_dim=2,
        layout=(*layout, PREVIOUS_ACTION_FIELD) if previous_action else layout,
        params=dataclasses.asdict(params),
    )


def observes_previous_action(spec: ObsActionSpec) -> bool:
    """Whether a fleet policy's observation ends with the action it was last given."""
    return PREVIOUS_ACTION_FIELD in spec.layout


def check_spec(
    found: ObsActionSpec, expected: ObsActionSpec, source: str, expected_by: str = "the mission"
) -> None:
    """Raise a :class:`UserError` naming the first difference between two specs; ``expected_by``
    names what asks for ``expected`` ("the mission", "the world")."""
    if found.version != expected.version:
        raise UserError(
            f"{source}: observation spec version {found.version}, this uavnav expects {expected.version}"
        )
    if found.world != expected.world:
        raise UserError(f"{source}: trained for the {found.world} world, not the {expected.world} world")
    if found.num_agents != expected.num_agents:
        raise UserError(
            f"{source}: trained for {found.num_agents} agents, {expected_by} has {expected.num_agents}"
        )
    if (found.obs_dim, found.action_dim, found.layout) != (
        expected.obs_dim,
        expected.action_dim,
        expected.layout,
    ):
        raise UserError(
            f"{source}: observation layout {list(found.layout)} differs from {list(expected.layout)}"
        )
    for key, value in expected.params.items():
        if key in found.params and not np.isclose(found.params[key], value):
            raise UserError(f"{source}: contract parameter {key}={found.params[key]}, expected {value}")


def others_relative(pos: np.ndarray) -> np.ndarray:
    """For positions (..., N, D): (..., N, N - 1, D), row i holding p_j - p_i for j != i in order."""
    return pos[..., _other_indices(pos.shape[-2]), :] - pos[..., :, None, :]


@functools.cache
def _other_indices(n: int) -> np.ndarray:
    """(N, N - 1) indices: row i lists every j != i in order."""
    indices = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.intp)
    indices = indices.reshape(n, n - 1)
    indices.flags.writeable = False
    return indices


def particle_observations(pos: np.ndarray, vel: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Observations (..., N, 6 + 2 (N - 1)) from positions, velocities and targets (..., N, 2)."""
    others = others_relative(pos)
    flat_others = others.reshape(*others.shape[:-2], -1)
    return np.concatenate([pos, vel, targets - pos, flat_others], axis=-1, dtype=np.float32)


def heading_error_rad(pos_ned: np.ndarray, yaw_rad: np.ndarray, targets_ned: np.ndarray) -> np.ndarray:
    """Signed angle (..., N) from the vehicle's heading to the horizontal bearing of its target."""
    delta = targets_ned[..., :2] - pos_ned[..., :2]
    bearing = np.arctan2(delta[..., 1], delta[..., 0])
    return np.angle(np.exp(1j * (bearing - yaw_rad)))


def fleet_observations(
    pos_ned: np.ndarray,
    vel_ned: np.ndarray,
    rates_body: np.ndarray,
    yaw_rad: np.ndarray,
    targets_ned: np.ndarray,
    params: FleetContractParams,
    previous_actions: np.ndarray | None = None,
) -> np.ndarray:
    """Observations (N, obs_dim) of N vehicles; arrays (N, 3) except ``yaw_rad`` (N,) and
    ``previous_actions`` (N, 2), given for a spec with ``previous_action``."""
    scale = params.arena_half_m
    error = heading_error_rad(pos_ned, yaw_rad, targets_ned)
    others = others_relative(pos_ned).reshape(pos_ned.shape[0], -1) / scale
    fields = [
        pos_ned / scale,
        vel_ned / params.velocity_scale_m_s,
        rates_body,
        (targets_ned - pos_ned) / scale,
        np.stack([np.cos(yaw_rad), np.sin(yaw_rad)], axis=-1),
        np.stack([np.cos(error), np.sin(error)], axis=-1),
        others,
    ]
    if previous_actions is not None:
        fields.append(np.clip(previous_actions, -1.0, 1.0))
    return np.concatenate(fields, axis=-1).astype(np.float32)


def pair_state_dim(spec: ObsActionSpec) -> int:
    return (9 if spec.world == "particle" else 13) + (4 if observes_previous_action(spec) else 0)


def pair_states(obs: np.ndarray, spec: ObsActionSpec) -> np.ndarray:
    """Pair states (..., N, N - 1, F) from joint observations (..., N, obs_dim); see the docstring."""
    obs = np.asarray(obs, dtype=np.float64)
    others = _other_indices(spec.num_agents)
    if spec.world == "particle":
        pos, vel = obs[..., 0:2], obs[..., 2:4]
    else:
        pos = obs[..., 0:3] * spec.params["arena_half_m"]
        vel = obs[..., 3:6] * spec.params["velocity_scale_m_s"]
    own_vel = np.broadcast_to(vel[..., :, None, :], (*vel.shape[:-1], spec.num_agents - 1, vel.shape[-1]))
    partner_vel = vel[..., others, :]
    offset = pos[..., others, :] - pos[..., :, None, :]
    relative_vel = partner_vel - own_vel
    distance = np.linalg.norm(offset[..., :2], axis=-1, keepdims=True)
    line = offset[..., :2] / np.maximum(distance, 1e-6)
    closing = -np.sum(line * relative_vel[..., :2], axis=-1, keepdims=True)
    crossing = _cross(line, relative_vel[..., :2])
    common = [distance, closing, crossing]
    if spec.world == "particle":
        features = [*common, line, own_vel, partner_vel]
    else:
        heading = obs[..., 12:14]
        own_heading = np.broadcast_to(heading[..., :, None, :], line.shape)
        partner_heading = heading[..., others, :]
        features = [
            *common,
            offset[..., 2:3],
            relative_vel[..., 2:3],
            _in_heading_frame(line, own_heading),
            _in_heading_frame(line, partner_heading),
            _in_heading_frame(own_vel[..., :2], own_heading),
            _in_heading_frame(partner_vel[..., :2], partner_heading),
        ]
        if observes_previous_action(spec):
            previous = obs[..., -2:]
            own_previous = np.broadcast_to(previous[..., :, None, :], line.shape)
            features += [own_previous, previous[..., others, :]]
    return np.concatenate(features, axis=-1).astype(np.float32)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of a x b for horizontal (..., 2) vectors, (..., 1): positive when b points right of a (NED)."""
    return (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])[..., None]


def _in_heading_frame(vector: np.ndarray, heading_cos_sin: np.ndarray) -> np.ndarray:
    """A horizontal NED vector (..., 2) as (forward, right) components for a heading (cos, sin)."""
    c, s = heading_cos_sin[..., 0], heading_cos_sin[..., 1]
    x, y = vector[..., 0], vector[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y], axis=-1)


def altitude_hold_climb_rate(altitude_m: np.ndarray, params: FleetContractParams) -> np.ndarray:
    """Climb rate (N,) that brings each vehicle to the cruise altitude (altitude positive up)."""
    error = params.cruise_alt_m - altitude_m
    limit = params.max_climb_rate_m_s
    return np.clip(params.altitude_gain_per_s * error, -limit, limit)


def fleet_actions_to_setpoints(
    actions: np.ndarray, altitude_m: np.ndarray, params: FleetContractParams
) -> AttitudeSetpoints:
    """Map actions (N, 2) in [-1, 1] to attitude setpoints; see the module docstring for signs."""
    clipped = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
    n = clipped.shape[0]
    return AttitudeSetpoints(
        roll_rad=np.zeros(n),
        pitch_rad=-clipped[:, 0] * params.max_pitch_rad,
        yaw_rate_rad_s=clipped[:, 1] * params.max_yaw_rate_rad_s,
        climb_rate_m_s=altitude_hold_climb_rate(altitude_m, params),
    )


def separation_constraints(pos: np.ndarray, min_separation: float) -> np.ndarray:
    """Safety-layer constraint values (..., N, N - 1): ``c = min_separation - distance``, safe when <= 0.

    Row i lists one constraint per other agent j != i, in agent order, as in the observation.
    """
    distances = np.linalg.norm(others_relative(pos), axis=-1)
    return min_separation - distances
