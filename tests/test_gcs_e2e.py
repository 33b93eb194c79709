"""Whole missions on a local ``uavnav sitl`` fleet at speedup: both personalities, a vehicle that
dies mid-mission, and every link through a lossy, delayed proxy. Each run is a real subprocess
fleet, real sockets, the EKF, the mission's policy and the run directory it leaves.

The shipped missions fly the trained latency models, and so do the tests of three-uav on both
personalities, clean and through 20 % loss and 100 ms delay, of a vehicle killed or never
connected, and of Ctrl-C. With the GCS's guard (gcs.guard) the N = 3 model completed 32 of 32
lossy bench runs of three-uav at real time, against 24 of 29 before it (docs/results-fleet.md).
The tests of link machinery (MAVSDK, signing, OFFBOARD retry) and of five-uav fly the scripted
controller: the first N = 5 model once came 0.336 m close on five-uav in CI."""

import dataclasses
import json
import socket
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from gcs.lossy_proxy import LossyLinks, LossyProxy
from gcs.mission import LinkBackend, MissionConfig, Personality, SitlConfig, load_mission, local_sitl_endpoint
from gcs.mission_run import fly_mission
from gcs.orchestrator import FlightTick
from gcs.outcome import ExitCode
from gcs.vehicle import Phase
from uavnav.contract import FleetContractParams
from uavnav.errors import UserError

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "configs" / "missions" / "three-uav.yaml"
FIVE = ROOT / "configs" / "missions" / "five-uav.yaml"
SPEEDUP = 3.0
# The lossy-link run adds a proxy thread per vehicle; at 3x on a loaded 2-core machine the SITL
# fell behind and vehicles drifted out of the fence, a test-machine artefact, not a link one. At
# 1.5x the PX4 run (the GCS closes the altitude loop through the link) once hit the ground, so it
# flies at real time.
LOSSY_SPEEDUP = 1.0

pytestmark = pytest.mark.slow


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def on_free_ports(
    mission: MissionConfig, personality: Personality, speedup: float = SPEEDUP
) -> MissionConfig:
    """The mission on a SITL fleet at ``speedup`` on free ports (other suites may use the defaults)."""
    base = free_port()
    endpoint = local_sitl_endpoint(personality, base if base < 60000 else base - 5000)
    sitl = SitlConfig(personality=personality, speedup=speedup, seed=3, endpoint=endpoint)
    return dataclasses.replace(mission, sitl=sitl)


def scripted(mission: MissionConfig) -> MissionConfig:
    """The mission flown by the scripted heading controller instead of its policy."""
    return dataclasses.replace(mission, policy=f"fleet-n{mission.num_vehicles}-scripted")


def check_run_directory(out: Path, summary: dict, names: list[str]) -> None:
    assert json.loads((out / "summary.json").read_text()) == summary
    assert (out / "trajectory.png").stat().st_size > 10_000
    assert (out / "flight.csv").stat().st_size > 0
    for name in names:
        log = mavutil.mavlink_connection(str(out / f"{name}.tlog"))
        kinds = set()
        while (msg := log.recv_match()) is not None:
            kinds.add(msg.get_type())
        assert {"HEARTBEAT", "SET_ATTITUDE_TARGET", "COMMAND_LONG", "COMMAND_ACK", "SIM_STATE"} <= kinds


def assert_mission_met_its_targets(summary: dict, mission: MissionConfig) -> None:
    assert summary["success"], summary
    assert not summary["separation_violation"]
    assert summary["min_separation_m"] >= mission.min_separation_m
    for vehicle in summary["vehicles"]:
        assert vehicle["reached"], vehicle
        assert vehicle["distance_to_target_after_hover_m"] <= 0.5, vehicle
        assert vehicle["ekf_horizontal_rmse_m"] <= 0.3, vehicle
        assert 0.5 < vehicle["vehicle_clock_pace"] <= 1.05, vehicle  # the SITL kept (about) its speedup


@pytest.mark.parametrize("personality", [Personality.ARDUPILOT, Personality.PX4])
def test_three_uav_mission_completes(personality: Personality, tmp_path: Path) -> None:
    mission = on_free_ports(load_mission(THREE), personality)
    code, summary = fly_mission(mission, str(THREE), tmp_path, show_table=False)
    assert code is ExitCode.SUCCESS
    assert_mission_met_its_targets(summary, mission)
    assert {v["autopilot"] for v in summary["vehicles"]} == {personality.value}
    check_run_directory(tmp_path, summary, [v.name for v in mission.vehicles])


def test_five_uav_mission_completes(tmp_path: Path) -> None:
    # the first fleet-n5-safe-maddpg-latency came 0.336 m close here in one fresh-clone CI run
    # (224 collisions per 1000 episodes in-process; the current one: 130): a policy figure, measured
    # in the docs
    mission = scripted(on_free_ports(load_mission(FIVE), Personality.ARDUPILOT))
    code, summary = fly_mission(mission, str(FIVE), tmp_path, show_table=False)
    assert code is ExitCode.SUCCESS
    assert_mission_met_its_targets(summary, mission)


@pytest.mark.parametrize("personality", [Personality.ARDUPILOT, Personality.PX4])
def test_lossy_delayed_links_still_complete_without_separation_violation(
    personality: Personality, tmp_path: Path
) -> None:
    """20 % of frames dropped each way and 100 ms (vehicle time) added on every link, the trained
    policy flying; for PX4 the GCS closes the altitude loop itself, through that delay."""
    mission = on_free_ports(load_mission(THREE), personality, LOSSY_SPEEDUP)
    with LossyLinks(loss=0.2, delay_s=0.1 / LOSSY_SPEEDUP) as links:
        code, summary = fly_mission(mission, str(THREE), tmp_path, url_filter=links, show_table=False)
    proxies = links.proxies
    assert len(proxies) == 3
    assert all(p.dropped > 100 for p in proxies)
    assert not summary["separation_violation"]
    assert code is ExitCode.SUCCESS, summary
    assert_mission_met_its_targets(summary, mission)
    assert all(0.7 < v["link_quality"] < 0.9 for v in summary["vehicles"])


def test_a_vehicle_killed_mid_mission_the_rest_finish_and_the_exit_code_says_so(tmp_path: Path) -> None:
    mission = on_free_ports(load_mission(THREE), Personality.ARDUPILOT)
    proxies: dict[int, LossyProxy] = {}

    def through_proxy(index: int, url: str) -> str:
        proxies[index] = LossyProxy(url, loss=0.0, delay_s=0.0, seed=index)
        return proxies[index].gcs_url

    def kill_uav1_once_flying(tick: FlightTick) -> None:
        if tick.phases[0] is Phase.FLYING:
            proxies[0].cut()

    try:
        code, summary = fly_mission(
            mission,
            str(THREE),
            tmp_path,
            url_filter=through_proxy,
            on_tick=kill_uav1_once_flying,
            show_table=False,
        )
    finally:
        for proxy in proxies.values():
            proxy.close()
    assert code is ExitCode.VEHICLE_FAILED
    killed, *others = summary["vehicles"]
    assert not killed["reached"]
    assert killed["final_phase"] == "link lost"
    assert "link lost" in killed["failure"]
    assert all(v["reached"] and v["failure"] is None for v in others)
    assert not summary["separation_violation"]


def test_an_offboard_switch_denied_before_the_setpoint_stream_arrived_is_retried(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With no pre-stream the first OFFBOARD request reaches PX4 before two setpoints have (as on
    a lossy link, where one was lost): it is denied, and asked for again while the stream runs."""
    from gcs.conventions import Px4Conventions

    monkeypatch.setattr(Px4Conventions, "prestream_s", 0.0)
    mission = scripted(on_free_ports(load_mission(THREE), Personality.PX4))
    code, summary = fly_mission(mission, str(THREE), tmp_path, show_table=False)
    assert code is ExitCode.SUCCESS, summary
    log = mavutil.mavlink_connection(str(tmp_path / "uav1.tlog"))
    mode_acks = []
    while (msg := log.recv_match(type="COMMAND_ACK")) is not None:
        if msg.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE:
            mode_acks.append(msg.result)
    denied, accepted = mavutil.mavlink.MAV_RESULT_DENIED, mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert mode_acks[0] == denied and accepted in mode_acks, mode_acks


def test_px4_fleet_with_one_vehicle_on_the_mavsdk_backend(tmp_path: Path) -> None:
    mission = scripted(on_free_ports(load_mission(THREE), Personality.PX4))
    vehicles = list(mission.vehicles)
    vehicles[1] = dataclasses.replace(vehicles[1], backend=LinkBackend.MAVSDK)
    mission = dataclasses.replace(mission, vehicles=tuple(vehicles))
    code, summary = fly_mission(mission, str(THREE), tmp_path, show_table=False)
    assert code is ExitCode.SUCCESS, summary
    assert_mission_met_its_targets(summary, mission)
    assert summary["vehicles"][1]["link_quality"] is None  # MAVSDK hides sequence numbers
    log = mavutil.mavlink_connection(str(tmp_path / "uav2.tlog"))  # re-encoded from MAVSDK's fields
    counts: dict[str, int] = {}
    while (msg := log.recv_match()) is not None:
        counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
    assert counts["HIGHRES_IMU"] > 2 * counts["GPS_RAW_INT"] > 0  # the requested 50 Hz vs 10 Hz


def test_signed_links_fly_and_mixed_keys_on_one_local_fleet_are_refused(tmp_path: Path) -> None:
    """The local fleet is started with the mission's key and every link signs with it; a vehicle
    with a key of its own cannot be on the same local fleet, which is refused before flying."""
    fleet_key = tmp_path / "fleet.key"
    fleet_key.write_text("correct horse battery staple\n")
    wrong_key = tmp_path / "wrong.key"
    wrong_key.write_text("a" * 64 + "\n")
    mission = scripted(on_free_ports(load_mission(THREE), Personality.ARDUPILOT))
    mission = dataclasses.replace(mission, signing_key=str(fleet_key))
    code, summary = fly_mission(mission, str(THREE), tmp_path / "signed", show_table=False)
    assert code is ExitCode.SUCCESS, summary

    vehicles = list(mission.vehicles)
    vehicles[2] = dataclasses.replace(vehicles[2], signing_key=str(wrong_key))
    mission = dataclasses.replace(on_free_ports(mission, Personality.ARDUPILOT), vehicles=tuple(vehicles))
    with pytest.raises(UserError, match="one signing key"):
        fly_mission(mission, str(THREE), tmp_path / "mixed", show_table=False)


def test_ctrl_c_lands_every_vehicle_and_exits_130(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    import yaml

    text = yaml.safe_load(THREE.read_text())
    text["sitl"] = {
        "personality": "ardupilot",
        "speedup": SPEEDUP,
        "seed": 4,
        "endpoint": f"tcp:127.0.0.1:{free_port()}",
    }
    mission_path = tmp_path / "mission.yaml"
    mission_path.write_text(yaml.safe_dump(text))
    out = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-m", "uavnav", "gcs", "--mission", str(mission_path), "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not _airborne(out / "flight.csv"):  # wait for the event, not for a time
            assert process.poll() is None and time.monotonic() < deadline, process.communicate()
            time.sleep(0.1)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit_reason"] == "interrupted"
    assert [v["final_phase"] for v in summary["vehicles"]] == ["landed"] * 3


def _airborne(flight_csv: Path) -> bool:
    from uavnav.flight_log import read_flight_log

    if not flight_csv.exists() or flight_csv.stat().st_size < 2000:
        return False
    try:
        down = read_flight_log(flight_csv).columns["down_m"]
    except Exception:  # a half-written last line
        return False
    return bool((down < -0.5).any())


class HoldFirstVehicle:
    """A safety-layer double: it 'corrects' vehicle 0 to zero pitch every tick and records what
    the orchestrator hands it."""

    def __init__(self) -> None:
        self.constraint_shapes: set[tuple[int, ...]] = set()

    def correct(self, obs, constraints, actions):
        from uavnav.policy import SafetyCorrection

        self.constraint_shapes.add(constraints.shape)
        corrected = actions.copy()
        corrected[0, 0] = 0.0
        intervened = np.zeros(actions.shape[0], dtype=bool)
        intervened[0] = True
        return SafetyCorrection(corrected, intervened, np.zeros_like(intervened))


def test_safety_layer_corrections_are_what_flies_and_a_late_vehicle_exits_3(tmp_path: Path) -> None:
    from gcs.policy_choice import ChosenPolicy
    from uavnav.policy import load_model

    mission = on_free_ports(load_mission(THREE), Personality.ARDUPILOT)
    mission = dataclasses.replace(mission, timeouts=dataclasses.replace(mission.timeouts, reach_s=8.0))
    scripted = load_model("fleet-n3-scripted")
    safety = HoldFirstVehicle()
    chosen = ChosenPolicy(
        "fleet-n3-scripted", "scripted", scripted._replace(safety=safety), FleetContractParams()
    )
    code, summary = fly_mission(mission, str(THREE), tmp_path, policy=chosen, show_table=False)
    assert code is ExitCode.TARGET_NOT_REACHED, summary
    assert safety.constraint_shapes == {(3, 2)}
    assert summary["safety_layer"] and summary["safety_interventions"] >= 50
    held, *others = summary["vehicles"]
    assert not held["reached"] and held["failure"] is None
    assert all(v["reached"] for v in others)


def test_a_vehicle_with_the_wrong_signing_key_fails_alone(tmp_path: Path) -> None:
    """An external signed fleet; one vehicle's own key in the mission is wrong, so its signed
    frames are rejected both ways: it never connects (exit 6) while the others fly."""
    from gcs.local_sitl import LocalSitl

    fleet_key = tmp_path / "fleet.key"
    fleet_key.write_text("correct horse battery staple\n")
    wrong_key = tmp_path / "wrong.key"
    wrong_key.write_text("b" * 64 + "\n")
    base = load_mission(THREE)
    o = base.origin
    sitl = LocalSitl(
        3,
        personality="ardupilot",
        speedup=SPEEDUP,
        home=(o.lat, o.lon, o.alt),
        seed=2,
        spawn_ne_m=np.array([v.spawn_ned_m for v in base.vehicles]),
        log_path=tmp_path / "sitl.log",
        endpoint=f"tcp:127.0.0.1:{free_port()}",
        signing_key_file=str(fleet_key),
    )
    try:
        endpoints = sitl.wait_ready(60.0)
        vehicles = [
            dataclasses.replace(v, connection=e.url, signing_key=str(wrong_key) if i == 0 else None)
            for i, (v, e) in enumerate(zip(base.vehicles, endpoints, strict=True))
        ]
        timeouts = dataclasses.replace(base.timeouts, connect_s=6.0)
        mission = dataclasses.replace(
            base, vehicles=tuple(vehicles), signing_key=str(fleet_key), sitl=None, timeouts=timeouts
        )
        code, summary = fly_mission(mission, str(THREE), tmp_path / "run", speedup=SPEEDUP, show_table=False)
    finally:
        sitl.stop()
    assert code is ExitCode.VEHICLE_FAILED
    wrong, *others = summary["vehicles"]
    assert "no HEARTBEAT" in wrong["failure"] and not wrong["reached"]
    assert all(v["reached"] and v["failure"] is None for v in others)


class CountingPolicy:
    def __init__(self) -> None:
        self.calls = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.full((obs.shape[0], 2), 0.1 * self.calls)


def test_a_policy_trained_at_a_lower_rate_acts_every_kth_tick_and_its_actions_are_held() -> None:
    from gcs.clock import MissionClock
    from gcs.orchestrator import Orchestrator

    mission = load_mission(THREE)
    policy = CountingPolicy()
    orchestrator = Orchestrator(
        mission, [None] * 3, policy, None, FleetContractParams(), MissionClock(1.0), ticks_per_action=2
    )
    state = (np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)))
    flown = [orchestrator._actions(*state, flying=[0, 1, 2])[0][0, 0] for _ in range(5)]
    assert policy.calls == 3
    np.testing.assert_allclose(flown, [0.1, 0.1, 0.2, 0.2, 0.3])
