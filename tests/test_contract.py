"""The observation/action contract: shapes, frames, signs and spec checks."""

import numpy as np
import pytest

from uavnav.contract import (
    FleetContractParams,
    check_spec,
    fleet_actions_to_setpoints,
    fleet_obs_dim,
    fleet_observations,
    fleet_spec,
    heading_error_rad,
    observes_previous_action,
    others_relative,
    particle_observations,
    particle_spec,
    separation_constraints,
)
from uavnav.errors import UserError


def test_others_relative_excludes_self_and_keeps_order() -> None:
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    rel = others_relative(pos)
    assert rel.shape == (3, 2, 2)
    np.testing.assert_allclose(rel[0], [[1, 0], [0, 2]])
    np.testing.assert_allclose(rel[1], [[-1, 0], [-1, 2]])
    np.testing.assert_allclose(rel[2], [[0, -2], [1, -2]])


def test_particle_observation_matches_thesis_size_and_batches() -> None:
    rng = np.random.default_rng(0)
    pos, vel, tgt = (rng.uniform(-1, 1, (4, 3, 2)) for _ in range(3))
    obs = particle_observations(pos, vel, tgt)
    assert obs.shape == (4, 3, 10) == (4, 3, particle_spec(3).obs_dim)
    np.testing.assert_allclose(obs[2, 1, 4:6], tgt[2, 1] - pos[2, 1], rtol=1e-6)


def test_heading_error_sign() -> None:
    # facing north, target to the east: turn clockwise (+yaw) by 90 degrees
    err = heading_error_rad(np.zeros((1, 3)), np.zeros(1), np.array([[0.0, 3.0, 0.0]]))
    np.testing.assert_allclose(err, [np.pi / 2])


def test_fleet_observation_layout() -> None:
    params = FleetContractParams()
    pos = np.array([[0.0, 0.0, -1.0], [1.0, 1.0, -1.0], [-2.0, 0.0, -1.0]])
    obs = fleet_observations(pos, np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3), pos + 1.0, params)
    assert obs.shape == (3, fleet_obs_dim(3)) == (3, fleet_spec(3, params).obs_dim)
    np.testing.assert_allclose(obs[0, 16:19], [0.2, 0.2, 0.0], rtol=1e-6)


def test_the_previous_action_ends_the_fleet_observation_and_the_layout() -> None:
    params = FleetContractParams()
    pos = np.array([[0.0, 0.0, -1.0], [1.0, 1.0, -1.0]])
    previous = np.array([[0.5, -0.25], [3.0, -1.0]])  # out of range: shown as the vehicle got it
    obs = fleet_observations(pos, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), pos, params, previous)
    spec = fleet_spec(2, params, previous_action=True)
    assert obs.shape == (2, spec.obs_dim) == (2, fleet_obs_dim(2, previous_action=True)) == (2, 21)
    np.testing.assert_allclose(obs[:, -2:], [[0.5, -0.25], [1.0, -1.0]])
    plain = fleet_observations(pos, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), pos, params)
    np.testing.assert_array_equal(obs[:, :-2], plain)
    assert observes_previous_action(spec) and not observes_previous_action(fleet_spec(2, params))
    with pytest.raises(UserError, match="observation layout"):
        check_spec(spec, fleet_spec(2, params), "model.pt")


def test_actions_map_to_forward_pitch_and_clockwise_yaw() -> None:
    params = FleetContractParams()
    sp = fleet_actions_to_setpoints(np.array([[1.0, 1.0], [-2.0, 0.0]]), np.array([1.0, 0.2]), params)
    assert sp.pitch_rad[0] == pytest.approx(-params.max_pitch_rad)
    assert sp.pitch_rad[1] == pytest.approx(params.max_pitch_rad)  # clipped to -1
    assert sp.yaw_rate_rad_s[0] == pytest.approx(params.max_yaw_rate_rad_s)
    assert sp.climb_rate_m_s[0] == pytest.approx(0.0)
    assert sp.climb_rate_m_s[1] > 0.0


def test_separation_constraints_are_positive_when_too_close() -> None:
    c = separation_constraints(np.array([[0.0, 0.0], [0.1, 0.0], [1.0, 0.0]]), 0.2)
    assert c.shape == (3, 2)
    assert c[0, 0] == pytest.approx(0.1)
    assert c[0, 1] == pytest.approx(-0.8)


def test_check_spec_names_the_difference() -> None:
    params = FleetContractParams()
    with pytest.raises(UserError, match="trained for 3 agents, the mission has 5"):
        check_spec(fleet_spec(3, params), fleet_spec(5, params), "model.pt")
    with pytest.raises(UserError, match="particle world"):
        check_spec(particle_spec(3), fleet_spec(3, params), "model.pt")
    check_spec(fleet_spec(3, params), fleet_spec(3, params), "model.pt")
