"""The scripted heading controller solves the 3-UAV fleet world from observations alone."""

import numpy as np
import pytest

from uavnav.commands.fleet_backends import make_inprocess_fleet
from uavnav.envs.fleet import FleetEnv, FleetEnvConfig
from uavnav.scripted import ScriptedHeadingPolicy


@pytest.mark.parametrize("seed", [0, 1])
def test_scripted_controller_reaches_every_target_in_a_3_uav_episode(seed: int) -> None:
    config = FleetEnvConfig(num_agents=3, episode_length=120)
    env = FleetEnv(config, make_inprocess_fleet(config))
    policy = ScriptedHeadingPolicy(env.spec)
    obs = env.reset(seed)
    start = np.linalg.norm(env.targets[0] - env.state.pos_ned, axis=1)
    for _ in range(config.episode_length):
        result = env.step(policy.act(obs))
        obs = result.obs
    assert result.reached.all(), np.linalg.norm(env.targets[0] - env.state.pos_ned, axis=1)
    assert np.all(start > config.reach_radius_m)  # it had somewhere to go


def test_actions_are_bounded_and_deterministic() -> None:
    config = FleetEnvConfig(num_agents=3)
    policy = ScriptedHeadingPolicy(FleetEnv(config, make_inprocess_fleet(config)).spec)
    obs = np.random.default_rng(0).normal(size=(4, 3, policy.spec.obs_dim)).astype(np.float32)
    actions = policy.act(obs)
    assert actions.shape == (4, 3, 2)
    assert np.all(np.abs(actions) <= 1.0)
    np.testing.assert_array_equal(actions, policy.act(obs))


def test_load_model_serves_the_scripted_baseline() -> None:
    from uavnav.policy import load_model

    model = load_model("fleet-n3-scripted")
    assert isinstance(model.policy, ScriptedHeadingPolicy)
    assert model.spec.num_agents == 3 and model.spec.world == "fleet"
