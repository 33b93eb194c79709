"""The PettingZoo ParallelEnv wrapper over a single-world MultiAgentEnv."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from uavnav.contract import FleetContractParams, ObsActionSpec, fleet_spec
from uavnav.envs.base import StepResult
from uavnav.envs.particle import ParticleEnv, ParticleWorldConfig
from uavnav.envs.pettingzoo_env import PettingZooParallelEnv


def _wrapped(num_agents: int = 3, episode_length: int = 60) -> PettingZooParallelEnv:
    config = ParticleWorldConfig(num_agents=num_agents, episode_length=episode_length)
    return PettingZooParallelEnv(ParticleEnv(config))


@pytest.mark.parametrize("num_agents", [1, 3, 5])
def test_passes_the_pettingzoo_parallel_api_test(num_agents: int) -> None:
    parallel_api_test(_wrapped(num_agents), num_cycles=200)


def test_agents_spaces_and_truncation_at_the_time_limit() -> None:
    env = _wrapped(num_agents=3, episode_length=4)
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2"]
    assert env.observation_space("uav_1").shape == (10,)
    assert env.action_space("uav_1").shape == (2,)
    obs, infos = env.reset(seed=5)
    assert set(obs) == set(infos) == set(env.possible_agents)
    assert all(o.shape == (10,) and o.dtype == np.float32 for o in obs.values())
    rng = np.random.default_rng(0)
    for step in range(4):
        actions = {agent: rng.uniform(-1, 1, size=2) for agent in env.agents}
        _, _, terminations, truncations, infos = env.step(actions)
        assert not any(terminations.values())
        assert all(truncations.values()) == (step == 3)
        assert set(infos["uav_0"]) == {"reached", "collisions", "min_separation"}
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_steps_match_the_wrapped_env() -> None:
    wrapped = _wrapped(num_agents=3)
    wrapped.reset(seed=2)
    seed = int(np.random.default_rng(2).integers(2**63))
    direct = ParticleEnv(ParticleWorldConfig(num_agents=3))
    direct.reset(seed)
    actions = np.array([[0.5, -0.2], [1.0, 1.0], [-0.7, 0.1]])
    obs, rewards, *_ = wrapped.step({f"uav_{i}": actions[i] for i in range(3)})
    result = direct.step(actions[None])
    for i in range(3):
        np.testing.assert_array_equal(obs[f"uav_{i}"], result.obs[0, i])
        assert rewards[f"uav_{i}"] == result.rewards[0, i]


def test_reset_with_a_seed_is_reproducible_and_without_one_moves_on() -> None:
    env = _wrapped()
    first, _ = env.reset(seed=9)
    following, _ = env.reset()
    again, _ = env.reset(seed=9)
    np.testing.assert_array_equal(first["uav_0"], again["uav_0"])
    assert not np.array_equal(first["uav_0"], following["uav_0"])


def test_missing_action_and_unknown_agent_are_refused() -> None:
    env = _wrapped()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="no action for uav_2"):
        env.step({"uav_0": np.zeros(2), "uav_1": np.zeros(2)})
    with pytest.raises(KeyError, match="uav_7"):
        env.action_space("uav_7")


def test_refuses_a_batched_env() -> None:
    with pytest.raises(ValueError, match="num_worlds == 1"):
        PettingZooParallelEnv(ParticleEnv(ParticleWorldConfig(), num_worlds=2))


class _CountingWorld:
    """A minimal 3D MultiAgentEnv: observations are the step count; not the particle world."""

    num_worlds = 1
    num_agents = 2
    episode_length = 5
    step_seconds = 0.25

    def __init__(self) -> None:
        self.spec: ObsActionSpec = fleet_spec(2, FleetContractParams())
        self.targets = np.zeros((1, 2, 3))
        self.t = 0

    def _obs(self) -> np.ndarray:
        return np.full((1, 2, self.spec.obs_dim), self.t, dtype=np.float32)

    def reset(self, seed: int) -> np.ndarray:
        self.t = 0
        return self._obs()

    def step(self, actions: np.ndarray) -> StepResult:
        assert actions.shape == (1, 2, 2)
        self.t += 1
        return StepResult(
            obs=self._obs(),
            rewards=np.array([[1.0, -1.0]]),
            dones=np.array([self.t == self.episode_length]),
            collisions=np.zeros(1, dtype=int),
            reached=np.zeros((1, 2), dtype=bool),
            min_separation=np.array([2.0]),
            positions=np.zeros((1, 2, 3)),
        )

    def constraint_values(self) -> np.ndarray:
        return np.full((1, 2, 1), -1.0)


def test_wraps_any_single_world_env() -> None:
    env = PettingZooParallelEnv(_CountingWorld())
    parallel_api_test(env, num_cycles=20)
    obs, _ = env.reset(seed=0)
    assert obs["uav_1"].shape == (fleet_spec(2, FleetContractParams()).obs_dim,)
    obs, rewards, *_ = env.step({"uav_0": np.zeros(2), "uav_1": np.ones(2)})
    assert obs["uav_0"][0] == 1.0 and rewards == {"uav_0": 1.0, "uav_1": -1.0}
