"""Latency compensation: the TIMESYNC round-trip estimate, the lead of the policy's positions, its
wiring into one control tick (policy and safety layer led, monitor raw), the mission key, the
previous actions a policy trained for latency observes, and where a vehicle never heard from is
shown to the policy."""

import math
import types
from pathlib import Path

import numpy as np
import pytest
from gcs_fakes import flying_vehicle

from gcs.clock import MissionClock
from gcs.estimator import VehicleEstimate
from gcs.guard import GUARD_CAUSES
from gcs.link import RoundTripTimer
from gcs.mission import load_mission
from gcs.orchestrator import MAX_LATENCY_LEAD_S, Orchestrator, lead_positions
from gcs.pace import VehiclePace
from gcs.vehicle import Phase
from uavnav.contract import FleetContractParams, fleet_obs_dim
from uavnav.errors import ConfigError

MS = 1_000_000  # nanoseconds

MISSION = """\
origin: {lat: 47.0, lon: 8.0, alt: 400.0}
policy: fleet-n2-scripted
vehicles:
  - {name: a, system_id: 1, target: {ned_m: [4.0, 3.0]}}
  - {name: b, system_id: 2, target: {ned_m: [-4.0, 3.0]}}
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(text, encoding="utf-8")
    return path


# -- the round-trip estimate -----------------------------------------------------------------------


def test_a_reply_to_a_pending_request_is_one_round_trip() -> None:
    timer = RoundTripTimer()
    assert math.isnan(timer.seconds)
    ts1 = timer.request(1_000 * MS)
    assert timer.reply(tc1=42, ts1=ts1, now_ns=1_180 * MS)
    assert timer.seconds == pytest.approx(0.18)


def test_requests_unknown_echoes_duplicates_and_absurd_round_trips_give_no_sample() -> None:
    timer = RoundTripTimer()
    ts1 = timer.request(10_000 * MS)
    late = timer.request(11_000 * MS)
    early = timer.request(12_000 * MS)
    assert not timer.reply(tc1=0, ts1=ts1, now_ns=10_100 * MS)  # tc1 == 0 is a request
    assert not timer.reply(tc1=5, ts1=ts1 + 1, now_ns=10_100 * MS)  # not a ts1 we sent
    assert not timer.reply(tc1=5, ts1=late, now_ns=17_000 * MS)  # 6 s: beyond MAX_S
    assert not timer.reply(tc1=5, ts1=early, now_ns=11_500 * MS)  # before it was sent
    assert math.isnan(timer.seconds)
    assert timer.reply(tc1=5, ts1=ts1, now_ns=10_100 * MS)
    assert not timer.reply(tc1=5, ts1=ts1, now_ns=10_300 * MS)  # the same reply again
    assert timer.seconds == pytest.approx(0.1)


def test_the_estimate_is_the_median_of_the_recent_samples() -> None:
    timer = RoundTripTimer(samples=5)
    for k, rtt_ms in enumerate([900, 100, 110, 120, 130, 140, 4000]):
        sent = (k + 1) * 10_000 * MS
        assert timer.reply(tc1=1, ts1=timer.request(sent), now_ns=sent + rtt_ms * MS)
    # the first (900 ms) has aged out; of 110, 120, 130, 140, 4000 the median is 130
    assert timer.seconds == pytest.approx(0.13)


# -- the lead --------------------------------------------------------------------------------------


def test_positions_are_led_by_velocity_times_round_trip_capped_and_zero_when_unknown() -> None:
    pos = np.array([[1.0, 2.0, -1.0], [0.0, 0.0, -1.0], [3.0, 3.0, -1.0], [-1.0, 0.0, -1.0]])
    vel = np.array([[1.0, -2.0, 0.0], [2.0, 0.0, 0.5], [1.0, 1.0, 0.0], [4.0, 0.0, 0.0]])
    rtt = np.array([0.2, 3.0, np.nan, -0.1])
    led = lead_positions(pos, vel, rtt)
    np.testing.assert_allclose(led[0], [1.2, 1.6, -1.0])
    np.testing.assert_allclose(led[1], pos[1] + vel[1] * MAX_LATENCY_LEAD_S)
    np.testing.assert_allclose(led[2:], pos[2:])  # unknown or negative round trip: no lead
    assert MAX_LATENCY_LEAD_S == 0.5
    np.testing.assert_allclose(pos[0], [1.0, 2.0, -1.0])  # the input is not changed


# -- one control tick ------------------------------------------------------------------------------


class RecordingPolicy:
    def __init__(self) -> None:
        self.obs: list[np.ndarray] = []

    def act(self, obs: np.ndarray) -> np.ndarray:
        self.obs.append(obs.copy())
        return np.zeros((obs.shape[0], 2))


class RecordingSafety:
    def __init__(self) -> None:
        self.constraints: list[np.ndarray] = []

    def correct(self, obs: np.ndarray, constraints: np.ndarray, actions: np.ndarray) -> object:
        self.constraints.append(constraints.copy())
        return types.SimpleNamespace(actions=actions, intervened=np.zeros(len(actions), dtype=bool))


@pytest.mark.parametrize("compensate", [True, False])
def test_a_tick_leads_the_policy_and_safety_inputs_but_not_the_monitor(
    tmp_path: Path, compensate: bool
) -> None:
    text = MISSION + ("" if compensate else "latency_compensation: false\n")
    mission = load_mission(write(tmp_path, text))
    # head-on along north, 2 m apart, closing at 2 m/s; round trips 0.2 and 0.3 s
    vehicles = [
        flying_vehicle(0, [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], 0.2),
        flying_vehicle(1, [2.0, 0.0, -1.0], [-1.0, 0.0, 0.0], 0.3),
    ]
    policy, safety = RecordingPolicy(), RecordingSafety()
    params = FleetContractParams()
    orchestrator = Orchestrator(mission, vehicles, policy, safety, params, MissionClock(1.0))
    orchestrator.policy_started_s = 0.0
    orchestrator._tick(0.1)

    expected = (
        np.array([[0.2, 0.0, -1.0], [1.7, 0.0, -1.0]])
        if compensate
        else np.array([[0.0, 0.0, -1.0], [2.0, 0.0, -1.0]])
    )
    (obs,) = policy.obs
    np.testing.assert_allclose(obs[:, :3] * params.arena_half_m, expected, atol=1e-5)
    (constraints,) = safety.constraints
    gap = float(np.linalg.norm(expected[1] - expected[0]))
    np.testing.assert_allclose(constraints, orchestrator.safety_distance_m - gap, atol=1e-9)
    np.testing.assert_allclose(orchestrator.min_separation, [2.0, 2.0])  # the raw estimates


class SequencePolicy(RecordingPolicy):
    """Gives 0.1 k, -0.1 k at its k-th step (k = 1, 2, ...) for every vehicle."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        super().act(obs)
        k = len(self.obs)
        return np.tile([0.1 * k, -0.1 * k], (obs.shape[0], 1))


def test_a_policy_trained_for_latency_sees_the_actions_it_gave_last(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path, MISSION + "latency_compensation: false\n"))
    vehicles = [
        flying_vehicle(0, [0.0, 0.0, -1.0], [0.0, 0.0, 0.0], 0.2),
        flying_vehicle(1, [2.0, 0.0, -1.0], [0.0, 0.0, 0.0], 0.2),
    ]
    policy = SequencePolicy()
    orchestrator = Orchestrator(
        mission,
        vehicles,
        policy,
        None,
        FleetContractParams(),
        MissionClock(1.0),
        ticks_per_action=2,
        observe_previous_action=True,
    )
    orchestrator.policy_started_s = 0.0
    for k in range(5):  # the policy acts on ticks 0, 2 and 4 and holds its actions in between
        orchestrator._tick(0.1 * (k + 1))
    first, second, third = policy.obs
    np.testing.assert_array_equal(first[:, -2:], 0.0)
    np.testing.assert_allclose(second[:, -2:], [[0.1, -0.1]] * 2, rtol=1e-6)
    np.testing.assert_allclose(third[:, -2:], [[0.2, -0.2]] * 2, rtol=1e-6)
    assert first.shape == (2, fleet_obs_dim(2, previous_action=True))


def test_a_vehicle_never_heard_from_is_shown_to_the_others_on_its_target(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path, MISSION + "latency_compensation: false\n"))
    silent = flying_vehicle(1, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], math.nan)
    silent.phase = Phase.FAILED
    silent.estimator.estimate = lambda: VehicleEstimate(
        False, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    )
    vehicles = [flying_vehicle(0, [1.0, 1.0, -1.0], [0.0, 0.0, 0.0], 0.0), silent]
    policy = RecordingPolicy()
    orchestrator = Orchestrator(mission, vehicles, policy, None, FleetContractParams(), MissionClock(1.0))
    orchestrator.policy_started_s = 0.0
    orchestrator._tick(0.1)
    (obs,) = policy.obs
    others = obs[0, 16:19] * FleetContractParams().arena_half_m
    np.testing.assert_allclose(others, mission.target_ned(1) - np.array([1.0, 1.0, -1.0]), atol=1e-5)


# -- the mission key -------------------------------------------------------------------------------


def test_latency_compensation_is_on_by_default_and_can_be_turned_off(tmp_path: Path) -> None:
    assert load_mission(write(tmp_path, MISSION)).latency_compensation is True
    off = load_mission(write(tmp_path, MISSION + "latency_compensation: false\n"))
    assert off.latency_compensation is False


@pytest.mark.parametrize("value", ["maybe", "0.2", "1"])
def test_a_latency_compensation_that_is_not_a_bool_is_refused_in_one_line(tmp_path: Path, value: str) -> None:
    path = write(tmp_path, MISSION + f"latency_compensation: {value}\n")
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert "key 'latency_compensation'" in message and "expected true or false" in message
    assert "\n" not in message


# -- where a person sees it ------------------------------------------------------------------------


def shown_vehicle(index: int, rtt_s: float) -> types.SimpleNamespace:
    estimate = VehicleEstimate(True, np.array([0.0, index, -1.0]), np.zeros(3), *np.zeros((3, 3)))
    estimator = types.SimpleNamespace(
        truth=lambda: None, horizontal_rmse_m=lambda: None, gps_rejected=0, scoring=False, pace=VehiclePace()
    )
    counters = types.SimpleNamespace(quality=0.9, acks_presumed=0)
    return types.SimpleNamespace(
        index=index,
        name=f"v{index}",
        phase=Phase.FLYING,
        estimator=estimator,
        link=types.SimpleNamespace(rtt_s=rtt_s, counters=counters, system_id=index + 1),
        last_estimate=estimate,
        target_ned=np.array([3.0, 0.0, -1.0]),
        target_error_at_end_m=None,
        time_to_target_s=None,
        reached=False,
        failure=None,
        conventions=None,
        stream_fallbacks=[],
        guard_holds=dict.fromkeys(GUARD_CAUSES, 0),
        guard_hold_ned=None,
    )


def test_the_fleet_table_and_the_summary_show_the_round_trip() -> None:
    from gcs.display import fleet_table
    from gcs.orchestrator import MissionResult
    from gcs.outcome import ExitCode
    from gcs.run_record import vehicle_summary

    vehicles = [shown_vehicle(0, 0.2034), shown_vehicle(1, math.nan), shown_vehicle(2, 0.00034)]
    orchestrator = types.SimpleNamespace(vehicles=vehicles, clock=MissionClock(1.0), ticks=3, late_ticks=0)
    header, *rows = fleet_table(orchestrator).splitlines()[1:]
    assert header.split()[-2:] == ["rtt", "ms"]
    assert rows[0].split()[-1] == "203" and rows[1].split()[-1] == "n/a"
    assert rows[2].split()[-1] == "0.3"  # loopback: a tenth of a millisecond, not "0"
    vehicles.pop()

    result = MissionResult(ExitCode(0), False, False, np.array([1.0, 1.0]), 0, 3, 0, 0, 1.0, False)
    known, unknown = (vehicle_summary(v, result) for v in vehicles)
    assert known["link_rtt_ms"] == 203.4 and unknown["link_rtt_ms"] is None
    assert known["link_quality"] == 0.9  # the existing keys stay
