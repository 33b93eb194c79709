"""The 3D fleet world over the real in-process JSBSim fleet: API, ascent, rewards, metrics, PettingZoo."""

import dataclasses

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from uavnav.commands.fleet_backends import make_inprocess_fleet
from uavnav.contract import fleet_obs_dim
from uavnav.envs.fleet import FleetEnv, FleetEnvConfig, table52_rewards
from uavnav.envs.pettingzoo_env import PettingZooParallelEnv
from uavnav.errors import ConfigError

SHORT = FleetEnvConfig(num_agents=3, episode_length=12)


def _env(config: FleetEnvConfig = SHORT) -> FleetEnv:
    return FleetEnv(config, make_inprocess_fleet(config))


def test_reset_flies_the_ascent_outside_the_episode() -> None:
    env = _env()
    obs = env.reset(seed=1)
    assert obs.shape == (1, 3, fleet_obs_dim(3)) and obs.dtype == np.float32
    assert env.steps_taken == 0
    state = env.state
    assert state.time_s > 0.5  # the ascent took simulated time ...
    assert np.all(np.abs(-state.pos_ned[:, 2] - SHORT.cruise_alt_m) < SHORT.ascent_tolerance_m)
    targets = env.targets
    assert targets.shape == (1, 3, 3)
    np.testing.assert_allclose(targets[0, :, 2], -SHORT.cruise_alt_m)
    assert np.all(np.abs(targets[0, :, :2]) <= SHORT.arena_half_m)


def test_step_returns_the_multi_agent_env_contract_and_ends_on_time() -> None:
    env = _env()
    env.reset(seed=2)
    for t in range(SHORT.episode_length):
        result = env.step(np.zeros((1, 3, 2)))
        assert result.obs.shape == (1, 3, fleet_obs_dim(3))
        assert result.rewards.shape == (1, 3) and result.reached.shape == (1, 3)
        assert result.positions.shape == (1, 3, 3) and result.collisions.shape == (1,)
        assert result.dones.tolist() == [t == SHORT.episode_length - 1]
    assert env.constraint_values().shape == (1, 3, 2)
    assert np.isclose(env.step_seconds, 0.1)
    with pytest.raises(RuntimeError):
        env.step(np.zeros((1, 3, 2)))


def test_a_delayed_world_applies_each_action_late_and_shows_the_one_in_flight() -> None:
    config = dataclasses.replace(SHORT, action_delay_steps=1, observe_previous_action=True)
    env = _env(config)
    obs = env.reset(seed=3)
    assert env.action_delay_steps == 1
    assert obs.shape == (1, 3, fleet_obs_dim(3, previous_action=True))
    np.testing.assert_array_equal(obs[0, :, -2:], 0.0)  # nothing given yet
    first = np.tile([[1.0, -0.5]], (1, 3, 1))
    second = np.tile([[-0.5, 0.25]], (1, 3, 1))
    result = env.step(first)
    np.testing.assert_array_equal(env.setpoints.pitch_rad, 0.0)  # still the level start
    np.testing.assert_array_equal(env.setpoints.yaw_rate_rad_s, 0.0)
    np.testing.assert_allclose(result.obs[0, :, -2:], first[0])
    result = env.step(second)
    np.testing.assert_allclose(env.setpoints.pitch_rad, -config.max_pitch_rad)  # the first, one step late
    np.testing.assert_allclose(env.setpoints.yaw_rate_rad_s, -0.5 * config.max_yaw_rate_rad_s)
    np.testing.assert_allclose(result.obs[0, :, -2:], second[0])


def test_the_delay_is_drawn_per_episode_and_no_delay_keeps_the_episodes() -> None:
    jittered = _env(dataclasses.replace(SHORT, action_delay_jitter_steps=2))
    delays = set()
    for seed in range(12):
        jittered.reset(seed)
        delays.add(jittered.action_delay_steps)
    assert delays == {0, 1, 2}

    # the draw comes after the episode's others: spawns, targets and the fleet's seed stay the same
    plain = _env()
    plain.reset(5)
    jittered.reset(5)
    np.testing.assert_array_equal(plain.targets, jittered.targets)
    np.testing.assert_array_equal(plain.state.pos_ned, jittered.state.pos_ned)


def test_the_action_rate_term_charges_each_change_of_the_given_action() -> None:
    """Same episode with and without the term: the rewards differ by exactly w |a_t - a_{t-1}|^2
    per agent, against zeros first and the clipped action given last after that."""
    weight = 0.25
    charged = _env(dataclasses.replace(SHORT, action_rate_weight=weight))
    plain = _env()
    steps = [np.tile([pair], (1, 3, 1)) for pair in ([1.0, -0.5], [3.0, 0.5], [-1.0, 0.5])]
    expected = [1.0 + 0.25, 0.0 + 1.0, 4.0 + 0.0]  # the 3.0 counts as the 1.0 the contract flies
    for env in (charged, plain):
        env.reset(seed=6)
    for actions, change2 in zip(steps, expected, strict=True):
        difference = plain.step(actions).rewards - charged.step(actions).rewards
        np.testing.assert_allclose(difference, weight * change2, rtol=1e-9, atol=1e-9)


def test_same_seed_same_episode() -> None:
    def run(seed: int) -> np.ndarray:
        env = _env()
        env.reset(seed)
        actions = np.tile([[0.5, 0.3]], (1, 3, 1))
        for _ in range(5):
            result = env.step(actions)
        return result.obs

    np.testing.assert_array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))


def test_pitch_action_flies_forward_along_the_heading() -> None:
    env = _env(dataclasses.replace(SHORT, num_agents=1))
    env.reset(seed=0)
    start = env.state.pos_ned[0].copy()
    yaw = env.state.euler_rad[0, 2]
    for _ in range(10):
        env.step(np.array([[[1.0, 0.0]]]))
    moved = env.state.pos_ned[0, :2] - start[:2]
    along = moved @ np.array([np.cos(yaw), np.sin(yaw)])
    assert along > 1.0
    assert abs(env.state.pos_ned[0, 2] + SHORT.cruise_alt_m) < 0.15  # altitude held


def test_table52_rewards_follow_the_thesis_rows() -> None:
    angle = np.array([2.0, 2.0, 1.0, 1.0, 0.05, 0.05])
    closer = np.array([True, False, True, False, True, False])
    np.testing.assert_array_equal(table52_rewards(angle, closer), [-4, -4, 5, -2, 10, -2])


def test_collisions_are_penalised_and_counted_once_per_contact() -> None:
    config = dataclasses.replace(SHORT, num_agents=2, episode_length=60)
    env = _env(config)
    env.reset(seed=3)
    events, touching_rewards = 0, []
    for _ in range(config.episode_length):
        state = env.state  # steer each vehicle at the other and fly forward once facing it
        rel = state.pos_ned[::-1, :2] - state.pos_ned[:, :2]
        error = np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - state.euler_rad[:, 2])))
        pitch = np.where(np.abs(error) < 0.3, 0.6, 0.0)
        result = env.step(np.stack([pitch, np.clip(2 * error, -1, 1)], axis=-1)[None])
        events += int(result.collisions[0])
        if np.linalg.norm(np.diff(result.positions[0], axis=0)) < config.collision_distance_m:
            touching_rewards.append(result.rewards[0])
    assert events >= 1
    # Table 5.2 pays at most +10 a step, so a touching step with the -10 penalty pays <= 0
    assert touching_rewards and np.all(np.array(touching_rewards) <= 0)


def test_mismatched_backend_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="num_agents"):
        FleetEnv(SHORT, make_inprocess_fleet(dataclasses.replace(SHORT, num_agents=2)))
    with pytest.raises(ConfigError, match="airframe"):
        make_inprocess_fleet(dataclasses.replace(SHORT, airframe="blimp"))
    with pytest.raises(ConfigError, match="control_hz"):
        make_inprocess_fleet(dataclasses.replace(SHORT, control_hz=7.0))


def test_pettingzoo_parallel_api() -> None:
    env = PettingZooParallelEnv(_env(dataclasses.replace(SHORT, episode_length=6)), seed=0)
    parallel_api_test(env, num_cycles=20)


def test_record_to_writes_a_flight_log_of_the_episode(tmp_path) -> None:
    from uavnav.flight_log import FlightLogWriter, read_flight_log

    env = _env(dataclasses.replace(SHORT, num_agents=2, episode_length=5))
    with FlightLogWriter(tmp_path) as log:
        env.record_to(log)
        env.reset(seed=0)
        for _ in range(5):
            env.step(np.zeros((1, 2, 2)))
    flight = read_flight_log(tmp_path)
    assert flight.vehicles == [0, 1]
    v0 = flight.for_vehicle(0)
    assert v0["time_s"].size == 6  # the state after the ascent, then five steps
    np.testing.assert_allclose(v0["target_down_m"], -SHORT.cruise_alt_m)
    assert np.isfinite(v0["pitch_sp_rad"]).all() and np.isfinite(v0["r_rad_s"]).all()
