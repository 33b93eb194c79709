"""The GCS's last-resort brake (gcs.guard): the braking paths it predicts, which pairs and fence
approaches it calls threats, and one control tick that holds a vehicle in place of its policy."""

import types
from pathlib import Path

import numpy as np
import pytest
from gcs_fakes import flying_vehicle

from gcs.clock import MissionClock
from gcs.display import fleet_table
from gcs.ekf import GRAVITY_M_S2
from gcs.guard import GuardLimits, braked_distance, braking_paths, threats
from gcs.hold import KD_PER_S, MAX_TILT_ACCEL_M_S2, MAX_TILT_RAD, brake_setpoint
from gcs.mission import load_mission
from gcs.orchestrator import Orchestrator
from gcs.vehicle import Phase
from uavnav.contract import FleetContractParams

LIMITS = GuardLimits(distance_m=0.7, fence_half_width_m=np.array([5.5, 5.5]))
ALL = np.array([True, True])
LEVEL = np.zeros((2, 2))  # no acceleration

MISSION = """\
origin: {lat: 47.0, lon: 8.0, alt: 400.0}
policy: fleet-n2-scripted
latency_compensation: false
vehicles:
  - {name: a, system_id: 1, target: {ned_m: [4.0, 3.0]}}
  - {name: b, system_id: 2, target: {ned_m: [-4.0, 3.0]}}
"""


def test_a_braking_path_coasts_for_the_reaction_time_then_brakes_as_the_brake_setpoint_does() -> None:
    pos = np.array([[0.0, 0.0, -1.0], [1.0, 1.0, -1.5]])
    vel = np.array([[2.0, 0.0, 0.3], [0.0, 0.0, 0.0]])
    paths = braking_paths(pos, vel, np.zeros((2, 2)), np.array([0.3, 0.3]))
    limit = MAX_TILT_ACCEL_M_S2
    knee = limit / KD_PER_S  # below this speed the brake's demand is within the tilt bound
    stop = 2.0 * 0.3 + (2.0**2 - knee**2) / (2 * limit) + knee / KD_PER_S
    np.testing.assert_allclose(paths[-1, 0], [stop, 0.0, -1.0], atol=1e-9)  # the height is held
    np.testing.assert_allclose(paths[6, 0], [0.6, 0.0, -1.0], atol=1e-9)  # t = 0.3 s: coasted
    np.testing.assert_allclose(paths[:, 1], np.repeat(pos[1:], len(paths), axis=0))  # at rest
    assert np.all(np.diff(paths[:, 0, 0]) >= 0.0)  # never backwards


def test_the_predicted_braking_is_what_the_brake_setpoint_flies() -> None:
    """Integrate a point mass under brake_setpoint's tilt (a = g tan(tilt)) and compare."""
    pos, vel, dt = np.zeros(3), np.array([2.5, 0.0, 0.0]), 0.001
    for _ in range(int(4.0 / dt)):
        _, pitch, _, _ = brake_setpoint(pos, vel, 0.0, np.array([0.0, 0.0, -1.0]))
        vel[0] -= GRAVITY_M_S2 * np.tan(pitch) * dt  # nose up (pitch > 0) slows a vehicle flying north
        pos[0] += vel[0] * dt
    predicted = braked_distance(np.array([2.5]), np.array([4.0]))[0]
    assert pos[0] == pytest.approx(predicted, abs=0.01)


def head_on(gap_m: float, speed: float) -> tuple[np.ndarray, np.ndarray]:
    pos = np.array([[0.0, 0.0, -1.0], [gap_m, 0.0, -1.0]])
    vel = np.array([[speed, 0.0, 0.0], [-speed, 0.0, 0.0]])
    return pos, vel


def test_a_pair_closing_too_fast_to_stop_apart_is_a_threat_to_both() -> None:
    pos, vel = head_on(3.0, 2.0)  # each stops 1.77 m on: the paths meet
    separation, fence = threats(pos, vel, LEVEL, np.array([0.3, 0.3]), ALL, ALL, LIMITS)
    assert separation.tolist() == [True, True] and not fence.any()


@pytest.mark.parametrize(
    ("gap_m", "speed"),
    [
        (5.0, 2.0),  # braking from here they stop 1.46 m apart
        (3.0, -2.0),  # the same pair parting
        (0.6, -0.2),  # already closer than the guard's distance, but parting: left alone
        (0.6, 0.0),  # at rest
    ],
)
def test_a_pair_that_can_stop_apart_or_is_parting_is_no_threat(gap_m: float, speed: float) -> None:
    pos, vel = head_on(gap_m, speed)
    separation, _ = threats(pos, vel, LEVEL, np.array([0.3, 0.3]), ALL, ALL, LIMITS)
    assert not separation.any()


def test_side_by_side_at_speed_is_no_threat_but_drifting_together_is() -> None:
    pos = np.array([[0.0, 0.0, -1.0], [0.0, 1.5, -1.0]])
    parallel = np.array([[2.4, 0.0, 0.0], [2.4, 0.0, 0.0]])
    assert not threats(pos, parallel, LEVEL, np.array([0.3, 0.3]), ALL, ALL, LIMITS)[0].any()
    drifting = parallel + np.array([[0.0, 0.8, 0.0], [0.0, -0.8, 0.0]])
    assert threats(pos, drifting, LEVEL, np.array([0.3, 0.3]), ALL, ALL, LIMITS)[0].all()


def test_only_guarded_vehicles_are_flagged_and_grounded_ones_are_no_obstacle() -> None:
    pos, vel = head_on(2.0, 2.0)
    vel[1] = 0.0  # a hovering vehicle, not the guard's to hold; the other stops 0.23 m short of it
    guarded = np.array([True, False])
    separation, _ = threats(pos, vel, LEVEL, np.array([0.3, 0.3]), guarded, ALL, LIMITS)
    assert separation.tolist() == [True, False]
    landed = np.array([True, False])
    assert not threats(pos, vel, LEVEL, np.array([0.3, 0.3]), ALL, landed, LIMITS)[0].any()


@pytest.mark.parametrize(
    ("north_m", "vel_n", "threat"), [(4.0, 2.0, True), (4.0, -2.0, False), (2.0, 2.0, False)]
)
def test_a_stopping_point_beyond_the_fence_margin_is_a_threat_only_while_heading_out(
    north_m: float, vel_n: float, threat: bool
) -> None:
    pos = np.array([[north_m, 0.0, -1.0], [-4.0, -4.0, -1.0]])
    vel = np.array([[vel_n, 0.0, 0.0], [0.0, 0.0, 0.0]])
    _, fence = threats(pos, vel, LEVEL, np.array([0.3, 0.3]), ALL, ALL, LIMITS)
    assert fence.tolist() == [threat, False]  # 4 + 1.77 m > 5.5 m


class ForwardPolicy:
    """Full pitch forward for every vehicle, every step."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.tile([1.0, 0.0], (obs.shape[0], 1))


def two_closing(tmp_path: Path, extra: str = "") -> tuple[Orchestrator, list]:
    path = tmp_path / "mission.yaml"
    path.write_text(MISSION + extra, encoding="utf-8")
    vehicles = [
        flying_vehicle(0, [0.0, 0.0, -1.0], [2.0, 0.0, 0.0], 0.2),
        flying_vehicle(1, [3.0, 0.0, -1.0], [-2.0, 0.0, 0.0], 0.2),
    ]
    orchestrator = Orchestrator(
        load_mission(path),
        vehicles,
        ForwardPolicy(),
        None,
        FleetContractParams(),
        MissionClock(1.0),
        observe_previous_action=True,
    )
    orchestrator.policy_started_s = 0.0
    return orchestrator, vehicles


def test_a_tick_holds_a_closing_pair_in_place_of_the_policy_and_counts_it(tmp_path: Path) -> None:
    orchestrator, vehicles = two_closing(tmp_path)
    sent: list[np.ndarray] = []
    orchestrator._send_setpoint = lambda vehicle, sp, euler, vel: sent.append(sp.copy()) or 0.0
    orchestrator._tick(0.1)
    for i, vehicle in enumerate(vehicles):
        assert vehicle.guard_holds == {"separation": 1, "fence": 0}
        np.testing.assert_allclose(vehicle.guard_hold_ned, [3.0 * i, 0.0, -1.0])
    # both brake at the tilt bound, nose up for the one flying north, nose down for the other
    np.testing.assert_allclose(
        sent, [[0.0, MAX_TILT_RAD, 0.0, 0.0], [0.0, -MAX_TILT_RAD, 0.0, 0.0]], atol=1e-9
    )
    np.testing.assert_array_equal(orchestrator._guard_held, [True, True])  # the policy will see level
    orchestrator._tick(0.2)  # still closing: held, and not counted again
    assert [v.guard_holds["separation"] for v in vehicles] == [1, 1]
    assert all(v.guard_hold_ned is not None for v in vehicles)


def test_the_fleet_table_shows_which_vehicles_the_guard_holds(tmp_path: Path) -> None:
    orchestrator, vehicles = two_closing(tmp_path)
    for vehicle in vehicles:
        vehicle.target_ned = np.array([4.0, 3.0, -1.0])
        vehicle.last_estimate = vehicle.estimator.estimate()
        vehicle.link.counters = types.SimpleNamespace(quality=1.0)
    vehicles[0].guard_hold_ned = np.zeros(3)
    rows = fleet_table(orchestrator).splitlines()[2:]
    assert "flying (guard)" in rows[0] and "(guard)" not in rows[1]


def test_a_held_vehicle_flies_its_policy_again_once_stopped_and_held_long_enough(tmp_path: Path) -> None:
    orchestrator, vehicles = two_closing(tmp_path)
    orchestrator._tick(0.1)
    for vehicle in vehicles:
        vehicle.estimator.estimate().vel_ned[:] = 0.0  # stopped
    orchestrator._tick(0.3)  # 0.2 s into the hold: kept
    assert all(v.guard_hold_ned is not None for v in vehicles)
    orchestrator._tick(0.7)
    assert all(v.guard_hold_ned is None for v in vehicles)
    vehicles[0].phase, vehicles[0].reached = Phase.HOVERING, True
    orchestrator._tick(0.8)
    assert vehicles[0].guard_hold_ned is None


class FirstOneForward:
    """Vehicle 0 full pitch forward, the others level."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        actions = np.zeros((obs.shape[0], 2))
        actions[0, 0] = 1.0
        return actions


@pytest.mark.parametrize(("yaw_rad", "released"), [(0.0, False), (np.pi, True)])
def test_a_pair_at_rest_is_let_go_only_if_the_policy_would_not_fly_it_together(
    tmp_path: Path, yaw_rad: float, released: bool
) -> None:
    """0.6 m apart at rest, both held for 1 s: vehicle 0 faces its partner (yaw 0) or away (pi)."""
    orchestrator, vehicles = two_closing(tmp_path)
    orchestrator.policy = FirstOneForward()
    for vehicle, north in zip(vehicles, (0.0, 0.6), strict=True):
        estimate = vehicle.estimator.estimate()
        estimate.pos_ned[:] = (north, 0.0, -1.0)
        estimate.vel_ned[:] = 0.0
        estimate.euler_rad[2] = yaw_rad
        vehicle.guard_hold_ned, vehicle.guard_started_s = estimate.pos_ned.copy(), 0.0
    orchestrator._tick(1.0)
    assert [v.guard_hold_ned is None for v in vehicles] == [released, released]
    assert [v.guard_holds["separation"] for v in vehicles] == [0, 0]  # held from before, not new


def test_the_guard_can_be_turned_off(tmp_path: Path) -> None:
    orchestrator, vehicles = two_closing(tmp_path, "guard: {enabled: false}\n")
    assert orchestrator.guard_limits is None
    orchestrator._tick(0.1)
    assert all(v.guard_hold_ned is None and v.guard_holds["separation"] == 0 for v in vehicles)
