"""The safety layer: exact least-norm corrections, the thesis's closed form, the soft fallback, phase 1."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from safety_layers import with_constant_output

from uavnav.envs.particle import ParticleEnv, ParticleWorldConfig
from uavnav.errors import ConfigError
from uavnav.marl.projection import FEASIBILITY_TOLERANCE, least_norm_correction
from uavnav.marl.safety import SafetyInputs, SafetyLayer, collect_random_walks, fit_safety_layer
from uavnav.training_config import train_config_from_mapping

GRID = np.stack(np.meshgrid(np.linspace(-1, 1, 201), np.linspace(-1, 1, 201)), axis=-1).reshape(-1, 2)


def brute_force(action: np.ndarray, normals: np.ndarray, bounds: np.ndarray) -> float | None:
    """The smallest squared change to a feasible point of a fine grid over the box (None: none
    feasible), feasible within the solver's own tolerance: a problem infeasible by 1e-7 (hypothesis
    found one) is feasible to the solver and must be to the oracle too."""
    slack = GRID @ normals.T - bounds
    feasible = np.all(slack <= FEASIBILITY_TOLERANCE, axis=1)
    if not feasible.any():
        return None
    return float(np.min(np.sum((GRID[feasible] - action) ** 2, axis=1)))


problems = st.integers(1, 6).flatmap(
    lambda k: st.tuples(
        st.lists(st.floats(-1, 1), min_size=2, max_size=2),
        st.lists(st.floats(-1, 1), min_size=2 * k, max_size=2 * k),
        st.lists(st.floats(-0.6, 0.6), min_size=k, max_size=k),
    )
)


@settings(max_examples=60, deadline=None)
@given(problems)
def test_correction_is_feasible_and_minimal(problem: tuple[list[float], list[float], list[float]]) -> None:
    action, normals, bounds = (np.array(x) for x in problem)
    normals = normals.reshape(-1, 2)
    if np.any(np.linalg.norm(normals, axis=1) < 0.05):
        normals = normals + 0.1
    result = least_norm_correction(action[None], normals[None], bounds[None], slack_penalty=100.0)
    x = result.actions[0]
    best_on_grid = brute_force(action, normals, bounds)
    if result.infeasible[0]:
        assert best_on_grid is None  # a feasible grid point would prove the QP feasible
        return
    assert np.all(normals @ x <= bounds + FEASIBILITY_TOLERANCE)
    assert np.all(np.abs(x) <= 1 + 1e-9)
    assert best_on_grid is not None
    # the exact optimum is never worse than the best feasible grid point
    assert np.sum((x - action) ** 2) <= best_on_grid + 1e-9
    assert result.changed[0] == (np.linalg.norm(x - action) > 1e-9)


def test_single_active_constraint_is_the_thesis_closed_form() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.uniform(-0.5, 0.5, 2)
        g = rng.normal(size=2)
        b = g @ a - rng.uniform(0.01, 0.2)  # violated by a, projection stays inside the box
        lam = (g @ a - b) / (g @ g)  # Algorithm 1 line 23 with c + g^T a <= C rewritten as g^T a <= b
        expected = a - lam * g
        if np.any(np.abs(expected) > 1):
            continue
        result = least_norm_correction(a[None], g[None, None], np.array([[b]]), slack_penalty=100.0)
        np.testing.assert_allclose(result.actions[0], expected, atol=1e-9)
        assert result.changed[0] and not result.infeasible[0]


def test_satisfied_constraints_leave_the_action_alone() -> None:
    a = np.array([[0.3, -0.2]])
    result = least_norm_correction(a, np.array([[[1.0, 0.0], [0.0, 1.0]]]), np.array([[0.5, 0.5]]), 100.0)
    np.testing.assert_array_equal(result.actions, a)
    assert not result.changed[0] and not result.infeasible[0]


def test_two_active_constraints_meet_at_their_corner() -> None:
    a = np.array([[0.5, 0.5]])
    result = least_norm_correction(a, np.array([[[1.0, 0.0], [0.0, 1.0]]]), np.array([[0.1, -0.2]]), 100.0)
    np.testing.assert_allclose(result.actions[0], [0.1, -0.2], atol=1e-12)


def test_contradicting_constraints_fall_back_to_slack_and_are_counted() -> None:
    # x <= -0.5 and x >= 0.5 cannot both hold: the soft solution sits between, inside the box
    a = np.array([[0.9, 0.3], [0.0, 0.0]])
    normals = np.array([[[1.0, 0.0], [-1.0, 0.0]], [[1.0, 0.0], [0.0, 1.0]]])
    bounds = np.array([[-0.5, -0.5], [1.0, 1.0]])
    result = least_norm_correction(a, normals, bounds, slack_penalty=100.0)
    assert result.infeasible.tolist() == [True, False]
    assert abs(result.actions[0, 0]) < 0.01  # symmetric penalties balance at x = 0
    assert np.isclose(result.actions[0, 1], 0.3, atol=1e-3)  # the unconstrained axis is untouched
    assert result.changed.tolist() == [True, False]


def test_layer_corrects_batches_and_counts() -> None:
    n = 4
    layer = SafetyLayer(
        n,
        12,
        2,
        (16,),
        SafetyInputs.ALL_OBSERVATIONS,
        learn_drift=True,
        partner_actions=True,
        margin=0.0,
        slack_penalty=1e6,
        seed=0,
    )
    obs = np.random.default_rng(0).normal(size=(5, n, 12)).astype(np.float32)
    constraints = np.full((5, n, n - 1), -1.0)
    constraints[0, 0, 0] = 2.0  # strongly violated
    actions = np.zeros((5, n, 2), dtype=np.float32)
    out = layer.correct(obs, constraints, actions)
    assert (
        out.actions.shape == (5, n, 2) and out.intervened.shape == (5, n) and out.infeasible.shape == (5, n)
    )
    assert out.intervened[0, 0] or out.infeasible[0, 0]
    restored = SafetyLayer.from_dict(layer.to_dict())
    np.testing.assert_array_equal(restored.correct(obs, constraints, actions).actions, out.actions)


@pytest.mark.parametrize(
    ("inputs", "learn_drift"),
    [(SafetyInputs.OWN_OBSERVATION, False), (SafetyInputs.ALL_OBSERVATIONS, True)],
)
def test_phase_one_learns_the_separation_model(inputs: SafetyInputs, learn_drift: bool) -> None:
    env = ParticleEnv(ParticleWorldConfig(num_agents=3), num_worlds=16)
    data = collect_random_walks(env, episodes=32, seed=5, step=0.3)
    assert data.obs.shape == (32 * 60, 3, 10) and data.constraints.shape == (32 * 60, 3, 2)
    layer = SafetyLayer(
        3,
        10,
        2,
        (32, 32),
        inputs,
        learn_drift,
        partner_actions=learn_drift,
        margin=0.0,
        slack_penalty=1e6,
        seed=1,
    )
    baseline = float(np.mean((data.next_constraints - data.constraints) ** 2))
    mse = fit_safety_layer(layer, data, updates=300, batch_size=256, lr=3e-3, seed=2)
    assert mse < baseline  # explains part of how a step changes the separations


def test_partner_term_uses_the_partners_own_view_of_the_pair() -> None:
    n = 4
    layer = SafetyLayer(n, 6, 2, (8,), SafetyInputs.OWN_OBSERVATION, True, True, 0.0, 1e6, seed=0)
    g = torch.randn(5, n, n - 1, 2)
    actions = torch.randn(5, n, 2)
    effect = layer.partner_effect(g, actions)
    for i in range(n):
        others = [j for j in range(n) if j != i]
        for k, j in enumerate(others):
            column_in_j = [m for m in range(n) if m != j].index(i)
            torch.testing.assert_close(effect[:, i, k], (g[:, j, column_in_j] * actions[:, j]).sum(-1))


def test_partner_actions_make_both_agents_of_a_pair_brake() -> None:
    """Two agents closing head-on: with a perfect pair model each pushes away from the other."""
    layer = _head_on_pair(1.0)  # agent 0 moving +x closes the pair, agent 1 moving -x too
    obs = np.zeros((1, 2, 4), dtype=np.float32)
    constraints = np.array([[[-0.06], [-0.06]]])  # 0.06 of slack left
    actions = np.array([[[1.0, 0.0], [-1.0, 0.0]]], dtype=np.float32)  # together they close 0.1
    out = layer.correct(obs, constraints, actions)
    assert out.intervened.all() and not out.infeasible.any()
    # each agent alone removes the 0.04 excess with the partner's action held: a_x = 1 - 0.04 / 0.05
    np.testing.assert_allclose(out.actions[0, :, 0], [0.2, -0.2], atol=1e-5)


def _head_on_pair(responsibility: float) -> SafetyLayer:
    """Two agents with a perfect pair model: g_01 = (0.05, 0), g_10 = (-0.05, 0), no drift."""
    layer = SafetyLayer(
        2,
        4,
        2,
        (8,),
        SafetyInputs.OWN_OBSERVATION,
        True,
        True,
        0.0,
        1e6,
        seed=0,
        responsibility=responsibility,
    )
    return with_constant_output(layer, torch.tensor([[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]]))


def test_half_responsibility_splits_the_pair_correction_and_meets_it_together() -> None:
    obs = np.zeros((1, 2, 4), dtype=np.float32)
    constraints = np.array([[[-0.06], [-0.06]]])  # 0.06 of slack left
    actions = np.array([[[1.0, 0.0], [-1.0, 0.0]]], dtype=np.float32)  # together they close 0.1
    out = _head_on_pair(0.5).correct(obs, constraints, actions)
    assert out.intervened.all() and not out.infeasible.any()
    # each removes half of the 0.04 excess: a_x = 1 - 0.02 / 0.05 (full responsibility gives 0.2)
    np.testing.assert_allclose(out.actions[0, :, 0], [0.6, -0.6], atol=1e-5)
    predicted = -0.06 + 0.05 * out.actions[0, 0, 0] - 0.05 * out.actions[0, 1, 0]
    assert predicted == pytest.approx(0.0, abs=1e-5)  # the pair's constraint holds, with no overshoot


def test_responsibility_leaves_safe_pairs_alone_and_survives_the_checkpoint_dict() -> None:
    layer = _head_on_pair(0.5)
    obs = np.zeros((1, 2, 4), dtype=np.float32)
    safe = layer.correct(obs, np.array([[[-0.5], [-0.5]]]), np.array([[[1.0, 0.0], [-1.0, 0.0]]], np.float32))
    assert not safe.intervened.any()
    data = layer.to_dict()
    assert SafetyLayer.from_dict(data).responsibility == 0.5
    del data["responsibility"]  # a checkpoint made before the option corrects as before
    assert SafetyLayer.from_dict(data).responsibility == 1.0


def test_responsibility_below_one_needs_the_partner_term() -> None:
    base = {"algorithm": "safe-maddpg", "env": {"num_agents": 3}}
    ok = train_config_from_mapping({**base, "safety": {"partner_actions": True, "responsibility": 0.5}}, "t")
    assert ok.safety.responsibility == 0.5
    with pytest.raises(ConfigError, match="responsibility"):
        train_config_from_mapping({**base, "safety": {"responsibility": 0.5}}, "t")
