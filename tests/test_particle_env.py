"""The 2D particle world: shapes, seeding, physics, collisions, reach and rewards on constructed states."""

import numpy as np
import pytest

from uavnav.config import from_mapping, to_mapping
from uavnav.contract import particle_obs_dim
from uavnav.envs.particle import CollisionPenalty, ParticleEnv, ParticleWorldConfig, ReachBonus
from uavnav.errors import ConfigError


def _still(env: ParticleEnv) -> np.ndarray:
    return np.zeros((env.num_worlds, env.num_agents, 2))


def _rollout(env: ParticleEnv, seed: int, action_seed: int) -> tuple[np.ndarray, ...]:
    obs = [env.reset(seed)]
    rng = np.random.default_rng(action_seed)
    rewards, positions = [], []
    for _ in range(env.episode_length):
        result = env.step(rng.uniform(-1, 1, size=(env.num_worlds, env.num_agents, 2)))
        obs.append(result.obs)
        rewards.append(result.rewards)
        positions.append(result.positions)
    return np.stack(obs), np.stack(rewards), np.stack(positions)


@pytest.mark.parametrize("num_agents", [1, 3, 7])
@pytest.mark.parametrize("num_worlds", [1, 4])
def test_shapes_and_types(num_agents: int, num_worlds: int) -> None:
    env = ParticleEnv(ParticleWorldConfig(num_agents=num_agents), num_worlds=num_worlds)
    obs = env.reset(seed=0)
    assert obs.shape == (num_worlds, num_agents, particle_obs_dim(num_agents))
    assert obs.dtype == np.float32
    assert env.spec.obs_dim == obs.shape[-1]
    assert env.targets.shape == (num_worlds, num_agents, 2)
    assert env.constraint_values().shape == (num_worlds, num_agents, num_agents - 1)
    result = env.step(_still(env))
    assert result.obs.shape == obs.shape
    assert result.rewards.shape == (num_worlds, num_agents)
    assert result.dones.shape == (num_worlds,) and result.dones.dtype == bool
    assert result.collisions.shape == (num_worlds,)
    assert result.reached.shape == (num_worlds, num_agents) and result.reached.dtype == bool
    assert result.min_separation.shape == (num_worlds,)
    assert result.positions.shape == (num_worlds, num_agents, 2)
    assert env.step_seconds == env.config.dt


def test_observation_layout_follows_the_contract() -> None:
    env = ParticleEnv(ParticleWorldConfig(num_agents=3))
    pos = np.array([[[0.1, 0.2], [-0.5, 0.4], [0.7, -0.3]]])
    vel = np.array([[[0.3, 0.0], [0.0, -0.2], [0.1, 0.1]]])
    targets = np.array([[[0.6, 0.6], [-0.6, -0.6], [0.0, 0.9]]])
    obs = env.set_state(pos, vel, targets)
    np.testing.assert_allclose(obs[0, 0, 0:2], [0.1, 0.2], rtol=1e-6)
    np.testing.assert_allclose(obs[0, 0, 2:4], [0.3, 0.0], rtol=1e-6)
    np.testing.assert_allclose(obs[0, 0, 4:6], [0.5, 0.4], rtol=1e-6)
    np.testing.assert_allclose(obs[0, 0, 6:10], [-0.6, 0.2, 0.6, -0.5], rtol=1e-6)
    np.testing.assert_allclose(obs[0, 1, 6:10], [0.6, -0.2, 1.2, -0.7], rtol=1e-6)


def test_same_seed_same_episode_and_different_seeds_differ() -> None:
    config = ParticleWorldConfig(num_agents=5, episode_length=20)
    first = _rollout(ParticleEnv(config, num_worlds=3), seed=11, action_seed=1)
    again = _rollout(ParticleEnv(config, num_worlds=3), seed=11, action_seed=1)
    other = _rollout(ParticleEnv(config, num_worlds=3), seed=12, action_seed=1)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.allclose(first[0][0], other[0][0])
    worlds = first[0][0]
    assert not np.allclose(worlds[0], worlds[1]), "the worlds of one env must differ"


def test_spawns_keep_agents_and_targets_apart_inside_the_arena() -> None:
    config = ParticleWorldConfig(num_agents=7, arena_half=1.0)
    env = ParticleEnv(config, num_worlds=200)
    env.reset(seed=3)
    for points, separation in (
        (env.positions, config.spawn_separation),
        (env.targets, config.target_separation),
    ):
        gaps = np.linalg.norm(points[:, :, None] - points[:, None, :], axis=-1)
        gaps[:, np.arange(7), np.arange(7)] = np.inf
        assert gaps.min() >= separation
        assert np.abs(points).max() <= config.arena_half - config.agent_radius
    assert np.all(env.constraint_values() < 0)


def test_impossible_spawn_is_a_config_error() -> None:
    env = ParticleEnv(ParticleWorldConfig(num_agents=7, arena_half=0.2, agent_radius=0.05, reach_radius=0.2))
    with pytest.raises(ConfigError, match=r"cannot place 7 agents 0.15 apart in \[-0.15, 0.15\]\^2"):
        env.reset(seed=0)


def test_an_agent_crosses_the_arena_well_within_an_episode() -> None:
    config = ParticleWorldConfig(num_agents=1)
    env = ParticleEnv(config)
    corner = config.arena_half - config.agent_radius
    env.set_state(np.full((1, 1, 2), -corner), np.zeros((1, 1, 2)), np.full((1, 1, 2), corner))
    full_ahead = np.ones((1, 1, 2))
    steps = 1 + next(k for k in range(config.episode_length) if env.step(full_ahead).reached[0, 0])
    assert steps <= config.episode_length // 2
    assert np.linalg.norm(env.velocities) == pytest.approx(config.max_speed)


def test_damped_point_mass_step_and_clipped_actions() -> None:
    config = ParticleWorldConfig(num_agents=1, dt=0.1, damping=0.25, acceleration=5.0, max_speed=10.0)
    env = ParticleEnv(config)
    env.set_state(np.zeros((1, 1, 2)), np.array([[[0.4, 0.0]]]), np.full((1, 1, 2), 0.5))
    env.step(np.array([[[3.0, -1.0]]]))  # clipped to [1, -1]
    expected_vel = np.array([0.75 * 0.4 + 0.5, -0.5])
    np.testing.assert_allclose(env.velocities[0, 0], expected_vel)
    np.testing.assert_allclose(env.positions[0, 0], 0.1 * expected_vel)


def test_walls_stop_agents_at_the_arena_edge() -> None:
    config = ParticleWorldConfig(num_agents=1)
    env = ParticleEnv(config)
    limit = config.arena_half - config.agent_radius
    env.set_state(np.array([[[limit - 0.01, 0.0]]]), np.array([[[1.0, 0.5]]]), np.zeros((1, 1, 2)))
    env.step(np.array([[[1.0, 0.0]]]))
    assert env.positions[0, 0, 0] == pytest.approx(limit)
    assert env.velocities[0, 0, 0] == 0.0
    assert env.velocities[0, 0, 1] > 0.0


def _fly_through(mode: CollisionPenalty) -> tuple[list[int], np.ndarray]:
    """Agent 0 flies at constant speed through agent 1 and then into agent 2 (no damping, no action).

    Agents have no collision response, so agent 0 touches agent 1 for steps 5-8 and agent 2 from step 15.
    """
    config = ParticleWorldConfig(
        num_agents=3, agent_radius=0.05, damping=0.0, collision_penalty_mode=mode, reach_bonus=0.0
    )
    env = ParticleEnv(config)
    pos = np.array([[[-0.52, 0.0], [-0.2, 0.0], [0.3, 0.0]]])
    vel = np.array([[[0.5, 0.0], [0.0, 0.0], [0.0, 0.0]]])
    env.set_state(pos, vel, np.array([[[0.0, 0.9], [-0.9, -0.9], [0.9, -0.9]]]))
    counts, penalties = [], []
    for _ in range(18):
        result = env.step(_still(env))
        counts.append(int(result.collisions[0]))
        to_target = np.linalg.norm(env.targets - env.positions, axis=-1)[0]
        penalties.append(result.rewards[0] + config.distance_weight * to_target)
    return counts, np.array(penalties)


def test_collisions_are_counted_once_per_contact_never_self() -> None:
    counts, _ = _fly_through(CollisionPenalty.PER_STEP)
    expected = [0] * 18
    expected[4] = expected[14] = 1  # steps 5 and 15 (1-based) begin a contact
    assert counts == expected


def test_collision_penalty_per_step_in_contact() -> None:
    _, penalties = _fly_through(CollisionPenalty.PER_STEP)
    in_contact_with_1 = np.zeros(18, dtype=bool)
    in_contact_with_1[4:8] = True
    np.testing.assert_allclose(penalties[:14, 0], np.where(in_contact_with_1[:14], -10.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(penalties[:14, 1], penalties[:14, 0], atol=1e-9)
    np.testing.assert_allclose(penalties[14:, 0], -10.0, atol=1e-9)
    np.testing.assert_allclose(penalties[:14, 2], 0.0, atol=1e-9)


def test_collision_penalty_per_contact_event() -> None:
    counts, penalties = _fly_through(CollisionPenalty.PER_CONTACT)
    np.testing.assert_allclose(penalties[:, 0], -10.0 * np.array(counts), atol=1e-9)
    assert penalties[:, 1].sum() == pytest.approx(-10.0)
    assert penalties[:, 2].sum() == pytest.approx(-10.0)


def _constructed_world(mode: ReachBonus) -> ParticleEnv:
    """Agent 0 far from its target, agent 1 within reach, agents 2 and 3 touching; nobody moves."""
    env = ParticleEnv(ParticleWorldConfig(num_agents=4, reach_radius=0.1, reach_bonus_mode=mode))
    pos = np.array([[[0.0, 0.0], [0.5, 0.5], [-0.5, -0.5], [-0.42, -0.5]]])
    targets = np.array([[[0.3, 0.4], [0.5, 0.45], [-0.5, 0.5], [0.9, -0.5]]])
    env.set_state(pos, np.zeros_like(pos), targets)
    return env


@pytest.mark.parametrize("mode", list(ReachBonus))
def test_reward_values_and_reach_detection(mode: ReachBonus) -> None:
    env = _constructed_world(mode)
    first = env.step(_still(env))
    second = env.step(_still(env))
    np.testing.assert_array_equal(first.reached[0], [False, True, False, False])
    np.testing.assert_allclose(first.rewards[0], [-0.05, -0.005 + 10.0, -0.1 - 10.0, -0.132 - 10.0])
    later_bonus = 10.0 if mode is ReachBonus.EVERY_STEP else 0.0
    np.testing.assert_allclose(second.rewards[0], [-0.05, -0.005 + later_bonus, -10.1, -10.132])
    assert first.collisions[0] == 0, "a contact present at the start is not a new event"
    assert first.min_separation[0] == pytest.approx(0.08)
    assert np.all(second.reached[0] == first.reached[0])


def test_first_reach_bonus_is_paid_again_only_in_a_new_episode() -> None:
    env = _constructed_world(ReachBonus.FIRST_REACH)
    assert env.step(_still(env)).rewards[0, 1] > 9.0
    assert env.step(_still(env)).rewards[0, 1] < 0.0
    env = _constructed_world(ReachBonus.FIRST_REACH)
    assert env.step(_still(env)).rewards[0, 1] > 9.0


def test_episode_ends_after_episode_length_and_needs_reset() -> None:
    env = ParticleEnv(ParticleWorldConfig(num_agents=2, episode_length=3), num_worlds=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(_still(env))
    env.reset(seed=0)
    dones = [bool(env.step(_still(env)).dones.all()) for _ in range(3)]
    assert dones == [False, False, True]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(_still(env))
    env.reset(seed=1)
    assert not env.step(_still(env)).dones.any()


def test_wrong_action_shape_is_refused() -> None:
    env = ParticleEnv(ParticleWorldConfig(num_agents=3), num_worlds=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions: shape \(3, 2\), expected \(2, 3, 2\)"):
        env.step(np.zeros((3, 2)))


def test_constraints_use_the_safety_distance() -> None:
    config = ParticleWorldConfig(num_agents=2, agent_radius=0.05, safety_margin=0.05)
    env = ParticleEnv(config)
    env.set_state(np.array([[[0.0, 0.0], [0.3, 0.4]]]), np.zeros((1, 2, 2)), np.zeros((1, 2, 2)))
    np.testing.assert_allclose(env.constraint_values(), [[[0.15 - 0.5], [0.15 - 0.5]]])


def test_config_loads_from_a_mapping_and_round_trips() -> None:
    config = from_mapping(
        ParticleWorldConfig,
        {
            "num_agents": 5,
            "arena_half": 2,
            "reach_bonus_mode": "first_reach",
            "collision_penalty_mode": "per_contact",
        },
    )
    assert config.num_agents == 5 and config.arena_half == 2.0
    assert config.reach_bonus_mode is ReachBonus.FIRST_REACH
    assert config.collision_penalty_mode is CollisionPenalty.PER_CONTACT
    assert from_mapping(ParticleWorldConfig, to_mapping(config)) == config


@pytest.mark.parametrize(
    ("mapping", "message"),
    [
        ({"num_agents": 0}, "key 'num_agents': got 0, expected a number >= 1"),
        ({"damping": 1.0}, "key 'damping': got 1.0, expected a number >= 0 and < 1"),
        ({"dt": "fast"}, "key 'dt': got 'fast', expected a number"),
        ({"reach_bonus_mode": "sometimes"}, "key 'reach_bonus_mode': got 'sometimes', expected one of"),
        ({"agent_radius": 1.0}, "key 'agent_radius': got 1.0, expected a number < arena_half"),
        ({"radius": 0.1}, "key 'radius': got 0.1, expected no such key"),
    ],
)
def test_bad_config_values_are_config_errors(mapping: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match="^world.yaml: " + message.replace("(", r"\(").replace(")", r"\)")):
        from_mapping(ParticleWorldConfig, mapping, source="world.yaml")


def test_zero_worlds_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="num_worlds"):
        ParticleEnv(ParticleWorldConfig(), num_worlds=0)
