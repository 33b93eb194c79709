"""The safety layer's braking-distance term (``braking_decel``): c + max(0, closing)^2 / (2 b)."""

import numpy as np
import pytest
import torch
from safety_layers import with_constant_output

from uavnav.contract import FleetContractParams, fleet_observations, fleet_spec, separation_constraints
from uavnav.envs.particle import ParticleEnv, ParticleWorldConfig
from uavnav.marl.safety import SafetyInputs, SafetyLayer, collect_random_walks, fit_safety_layer

PARAMS = FleetContractParams()
SPEC = fleet_spec(2, PARAMS)
MIN_SEPARATION = 0.5


def head_on(distance: float, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Two vehicles on a north-south line facing each other, each at ``speed`` m/s towards the other:
    joint observations (1, 2, obs_dim) and the world's constraints (1, 2, 1)."""
    pos = np.array([[0.0, 0.0, -1.0], [distance, 0.0, -1.0]])
    vel = np.array([[speed, 0.0, 0.0], [-speed, 0.0, 0.0]])
    yaw = np.array([0.0, np.pi])
    targets = np.array([[4.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    obs = fleet_observations(pos, vel, np.zeros((2, 3)), yaw, targets, PARAMS)[None]
    return obs, separation_constraints(pos[None], MIN_SEPARATION)


def pitch_layer(braking_decel: float) -> SafetyLayer:
    """A perfect head-on model: pitching forward by a closes the pair by 0.3 a per agent, no drift."""
    layer = SafetyLayer(
        2,
        SPEC.obs_dim,
        2,
        (8,),
        SafetyInputs.PAIR_STATE,
        True,
        True,
        0.0,
        1e6,
        0,
        spec=SPEC,
        braking_decel=braking_decel,
    )
    return with_constant_output(layer, torch.tensor([0.3, 0.0, 0.0]))


def test_augmentation_is_the_braking_distance_of_a_closing_pair() -> None:
    obs, constraints = head_on(distance=3.0, speed=1.5)  # closing at 3 m/s
    augmented = pitch_layer(2.0).augment(obs, constraints)
    np.testing.assert_allclose(constraints, -2.5)
    np.testing.assert_allclose(augmented, -2.5 + 3.0**2 / (2 * 2.0), rtol=1e-6)  # 2.25 m to stop
    receding, constraints = head_on(distance=3.0, speed=-1.5)
    np.testing.assert_array_equal(pitch_layer(2.0).augment(receding, constraints), constraints)


def test_off_by_default_leaves_constraints_and_corrections_unchanged() -> None:
    obs, constraints = head_on(distance=2.0, speed=1.0)
    off = pitch_layer(0.0)
    assert off.augment(obs, constraints) is constraints
    actions = np.array([[[1.0, 0.0], [1.0, 0.0]]], dtype=np.float32)
    data = off.to_dict()
    del data["braking_decel"]  # a checkpoint made before the option
    old = SafetyLayer.from_dict(data)
    assert old.braking_decel == 0.0
    for tight in (0.0, 1.2):  # no intervention, and one that intervenes
        expected, found = (layer.correct(obs, constraints + tight, actions) for layer in (off, old))
        for a, b in zip(expected, found, strict=True):
            np.testing.assert_array_equal(a, b)
    assert old.correct(obs, constraints + 1.2, actions).intervened.all()


def test_braking_decel_round_trips_through_the_checkpoint_dict() -> None:
    layer = pitch_layer(2.5)
    restored = SafetyLayer.from_dict(layer.to_dict())
    assert restored.braking_decel == 2.5
    obs, constraints = head_on(distance=2.0, speed=1.0)
    actions = np.array([[[1.0, 0.0], [1.0, 0.0]]], dtype=np.float32)
    np.testing.assert_array_equal(
        restored.correct(obs, constraints, actions).actions, layer.correct(obs, constraints, actions).actions
    )


def test_fast_head_on_pair_brakes_earlier_with_the_braking_term() -> None:
    obs, constraints = head_on(distance=2.0, speed=1.0)  # c = -1.5, closing at 2 m/s
    actions = np.array([[[1.0, 0.0], [1.0, 0.0]]], dtype=np.float32)  # both full forward
    without = pitch_layer(0.0).correct(obs, constraints, actions)
    assert not without.intervened.any()  # -1.5 + 0.3 + 0.3 <= 0: the separation 3 steps on is fine
    braking = pitch_layer(2.0).correct(obs, constraints, actions)
    assert braking.intervened.all() and not braking.infeasible.any()
    # c_aug = -1.5 + 2^2 / 4 = -0.5; each agent, the partner's 0.3 held: -0.5 + 0.3 a + 0.3 <= 0
    np.testing.assert_allclose(braking.actions[0, :, 0], [2 / 3, 2 / 3], atol=1e-5)


def test_braking_decel_needs_the_spec() -> None:
    with pytest.raises(ValueError, match="braking_decel"):
        SafetyLayer(3, 10, 2, (8,), SafetyInputs.OWN_OBSERVATION, True, True, 0.0, 1e6, 0, braking_decel=1.0)


def test_phase_one_fits_the_augmented_constraint_at_the_next_observation() -> None:
    config = ParticleWorldConfig(num_agents=3)
    env = ParticleEnv(config, num_worlds=16)
    data = collect_random_walks(env, episodes=32, seed=3, step=0.3, horizon=2)
    measured_at_next_obs = separation_constraints(data.next_obs[..., 0:2], config.safety_distance)
    np.testing.assert_allclose(measured_at_next_obs, data.next_constraints, atol=1e-5)
    layer = SafetyLayer(
        3,
        env.spec.obs_dim,
        2,
        (32, 32),
        SafetyInputs.PAIR_STATE,
        True,
        True,
        0.0,
        1e6,
        1,
        spec=env.spec,
        braking_decel=5.0,
    )
    mse = fit_safety_layer(layer, data, updates=600, batch_size=256, lr=3e-3, seed=4)
    before = layer.augment(data.obs, data.constraints)
    after = layer.augment(data.next_obs, data.next_constraints)
    assert np.mean(after - data.next_constraints) > 0.01  # the term matters in this data
    assert mse < 0.1 * float(np.mean((after - before) ** 2))
