"""Pair states (uavnav.contract.pair_states) and the safety layer that reads them."""

import numpy as np
import pytest
import torch

from uavnav.contract import (
    FleetContractParams,
    fleet_observations,
    fleet_spec,
    pair_state_dim,
    pair_states,
    particle_observations,
    particle_spec,
)
from uavnav.envs.particle import ParticleEnv, ParticleWorldConfig
from uavnav.marl.safety import SafetyInputs, SafetyLayer, collect_random_walks, fit_safety_layer

PARAMS = FleetContractParams()


def two_vehicle_obs(yaw: tuple[float, float]) -> np.ndarray:
    pos = np.array([[0.0, 0.0, -1.0], [3.0, 4.0, -1.5]])
    vel = np.array([[1.0, 0.0, 0.0], [0.0, -2.0, 0.5]])
    targets = np.array([[4.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    return fleet_observations(pos, vel, np.zeros((2, 3)), np.array(yaw), targets, PARAMS)


def test_fleet_pair_state_by_hand() -> None:
    obs = two_vehicle_obs(yaw=(0.0, np.pi / 2))  # vehicle 0 faces north, vehicle 1 east
    state = pair_states(obs, fleet_spec(2, PARAMS))
    assert state.shape == (2, 1, pair_state_dim(fleet_spec(2, PARAMS)))
    own = state[0, 0]
    line = np.array([0.6, 0.8])  # from 0 towards 1, north/east
    relative_vel = np.array([-1.0, -2.0])
    np.testing.assert_allclose(own[0], 5.0, atol=1e-5)  # horizontal distance
    np.testing.assert_allclose(own[1], -line @ relative_vel, atol=1e-5)  # closing speed 2.2
    np.testing.assert_allclose(own[2], line[0] * relative_vel[1] - line[1] * relative_vel[0], atol=1e-5)
    np.testing.assert_allclose(own[3:5], [-0.5, 0.5], atol=1e-5)  # partner 0.5 m higher, climbing
    np.testing.assert_allclose(own[5:7], [0.6, 0.8], atol=1e-5)  # line of sight, own frame (facing north)
    np.testing.assert_allclose(own[7:9], [0.8, -0.6], atol=1e-5)  # partner faces east: forward 0.8
    np.testing.assert_allclose(own[9:11], [1.0, 0.0], atol=1e-5)  # own velocity: straight ahead
    np.testing.assert_allclose(own[11:13], [-2.0, 0.0], atol=1e-5)  # partner flies backwards
    # seen from the partner: same distance and closing speed
    np.testing.assert_allclose(state[1, 0, :2], own[:2], atol=1e-5)


def test_a_latency_spec_adds_both_partners_previous_actions_to_the_pair_state() -> None:
    pos = np.array([[0.0, 0.0, -1.0], [3.0, 4.0, -1.0], [0.0, 2.0, -1.0]])
    previous = np.array([[0.1, -0.2], [0.3, 0.4], [-0.5, 0.6]])
    zeros = np.zeros((3, 3))
    obs = fleet_observations(pos, zeros, zeros, np.zeros(3), pos, PARAMS, previous)
    spec, plain_spec = fleet_spec(3, PARAMS, previous_action=True), fleet_spec(3, PARAMS)
    state = pair_states(obs, spec)
    assert state.shape == (3, 2, pair_state_dim(spec)) == (3, 2, pair_state_dim(plain_spec) + 4)
    np.testing.assert_array_equal(state[..., :13], pair_states(obs[:, :-2], plain_spec))
    np.testing.assert_allclose(state[1, :, 13:15], [previous[1]] * 2, atol=1e-7)  # own
    np.testing.assert_allclose(state[1, :, 15:17], previous[[0, 2]], atol=1e-7)  # partners, in order


def test_particle_pair_state_matches_the_constraints_order() -> None:
    rng = np.random.default_rng(0)
    pos, vel, targets = (rng.uniform(-1, 1, (4, 2)) for _ in range(3))
    state = pair_states(particle_observations(pos, vel, targets), particle_spec(4))
    assert state.shape == (4, 3, pair_state_dim(particle_spec(4)))
    for i in range(4):
        partners = [j for j in range(4) if j != i]
        np.testing.assert_allclose(state[i, :, 0], np.linalg.norm(pos[partners] - pos[i], axis=-1), rtol=1e-5)
        np.testing.assert_allclose(state[i, :, 7:9], vel[partners], rtol=1e-5)


def test_pair_state_layer_needs_the_spec() -> None:
    with pytest.raises(ValueError, match="spec"):
        SafetyLayer(3, 10, 2, (8,), SafetyInputs.PAIR_STATE, True, True, 0.0, 1e6, seed=0)


def test_pair_state_layer_learns_the_particle_separation_and_round_trips() -> None:
    env = ParticleEnv(ParticleWorldConfig(num_agents=3), num_worlds=16)
    spec = env.spec
    data = collect_random_walks(env, episodes=32, seed=3, step=0.3)
    layer = SafetyLayer(
        3, spec.obs_dim, 2, (32, 32), SafetyInputs.PAIR_STATE, True, True, 0.0, 1e6, 1, spec=spec
    )
    untrained = SafetyLayer.from_dict(layer.to_dict())
    mse = fit_safety_layer(layer, data, updates=600, batch_size=256, lr=3e-3, seed=4)
    change = float(np.mean((data.next_constraints - data.constraints) ** 2))
    assert mse < 0.05 * change  # most of the separation's change is explained

    tensors = [torch.as_tensor(x) for x in (data.obs[:64], data.constraints[:64], data.actions[:64])]
    restored = SafetyLayer.from_dict(layer.to_dict())
    assert restored.spec == spec
    with torch.no_grad():
        np.testing.assert_allclose(restored.predict_next(*tensors), layer.predict_next(*tensors))
        assert not torch.allclose(untrained.predict_next(*tensors), layer.predict_next(*tensors))
