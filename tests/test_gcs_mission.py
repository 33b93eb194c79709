"""Mission files: the shipped examples load; every refusal is one line naming key and expectation."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.mission import EndAction, load_mission
from gcs.outcome import ExitCode
from uavnav.commands.gcs_cmd import EPILOG
from uavnav.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = sorted((ROOT / "configs" / "missions").glob("*.yaml"))

BASE = """\
origin: {lat: 47.0, lon: 8.0, alt: 400.0}
vehicles:
  - {name: a, system_id: 1, target: {ned_m: [1.0, 2.0]}}
  - {name: b, system_id: 2, target: {ned_m: [-1.0, 2.0, -1.5]}}
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("path", MISSIONS, ids=[p.name for p in MISSIONS])
def test_shipped_missions_load(path: Path) -> None:
    mission = load_mission(path)
    assert mission.num_vehicles >= 2
    assert {"three-uav.yaml", "five-uav.yaml"} <= {p.name for p in MISSIONS}


def test_targets_in_ned_and_global_land_in_one_frame(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path, BASE))
    assert np.allclose(mission.targets_ned(), [[1.0, 2.0, -1.0], [-1.0, 2.0, -1.5]])
    assert mission.end_action is EndAction.LAND
    lat, lon, alt = mission.geo_origin.to_global(np.array([3.0, -2.0, -1.0]))
    text = BASE.replace("{ned_m: [1.0, 2.0]}", f"{{lat_lon_alt: [{lat:.9f}, {lon:.9f}, {alt}]}}")
    again = load_mission(write(tmp_path, text))
    assert np.allclose(again.target_ned(0), [3.0, -2.0, -1.0], atol=1e-3)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t + "speed: 3\n", "key 'speed': got 3, expected no such key"),
        (
            lambda t: t.replace("system_id: 2", "system_id: 1"),
            "key 'vehicles[1].system_id': got 1, expected a system id not already used by vehicle 'a'",
        ),
        (
            lambda t: t.replace("[1.0, 2.0]", "[9.0, 2.0]"),
            "key 'vehicles[0].target': got [9.0, 2.0, -1.0], expected a target inside the geofence",
        ),
        (
            lambda t: t + "end_action: crash\n",
            "key 'end_action': got 'crash', expected one of 'hover', 'land'",
        ),
        (lambda t: t + "control_hz: 0\n", "key 'control_hz': got 0, expected a number > 0"),
        (
            lambda t: t.replace("{ned_m: [1.0, 2.0]}", "{ned_m: [1.0]}"),
            "key 'vehicles[0].target.ned_m': got [1.0], expected [north, east] or [north, east, down]",
        ),
        (
            lambda t: t.replace("{ned_m: [1.0, 2.0]}", "{}"),
            "key 'vehicles[0].target.ned_m': got None, expected exactly one of 'ned_m' or 'lat_lon_alt'",
        ),
        (
            lambda t: t.replace("system_id: 1,", "system_id: 1, connection: 'udp://:14540',"),
            "key 'vehicles[0].connection': got 'udp://:14540', expected 'sitl' or a pymavlink URL",
        ),
        (
            lambda t: t.replace("system_id: 1,", "system_id: 1, backend: mavsdk, connection: 'tcp:h:1',"),
            "key 'vehicles[0].connection': got 'tcp:h:1', expected a MAVSDK URL",
        ),
        (
            lambda t: t.replace("lat: 47.0", "lat: 97.0"),
            "key 'origin.lat': got 97.0, expected a number >= -90 and <= 90",
        ),
    ],
)
def test_bad_missions_are_refused_with_one_line(tmp_path: Path, edit, message: str) -> None:
    path = write(tmp_path, edit(BASE))
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    assert str(info.value).startswith(f"{path}: ")
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_the_cli_refuses_a_bad_mission_with_exit_2_before_flying(tmp_path: Path) -> None:
    path = write(tmp_path, BASE.replace("system_id: 2", "system_id: 1"))
    result = subprocess.run(
        [sys.executable, "-m", "uavnav", "gcs", "--mission", str(path), "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "system id not already used" in result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "run").exists()


def test_a_run_directory_that_cannot_be_made_is_one_line_and_exit_2(tmp_path: Path) -> None:
    path = write(tmp_path, BASE + "policy: fleet-n2-scripted\n")
    occupied = tmp_path / "a-file"
    occupied.write_text("not a directory", encoding="utf-8")
    result = subprocess.run(
        [sys.executable, "-m", "uavnav", "gcs", "--mission", str(path), "--out", str(occupied)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert "cannot create the run directory" in result.stderr
    assert occupied.read_text(encoding="utf-8") == "not a directory"


def test_help_documents_every_exit_code() -> None:
    listed = [int(line.split()[0]) for line in EPILOG.splitlines()[1:] if line.split()[0].isdigit()]
    assert listed == [int(code) for code in ExitCode]


def test_an_agent_count_with_no_fitting_model_is_refused(tmp_path: Path) -> None:
    from gcs.policy_choice import choose_policy
    from uavnav.errors import UserError

    vehicles = "".join(
        f"  - {{name: v{i}, system_id: {i + 1}, target: {{ned_m: [{i * 0.7 - 4.0}, 1.0]}}}}\n"
        for i in range(11)
    )
    path = write(tmp_path, BASE.split("vehicles:")[0] + "vehicles:\n" + vehicles)
    with pytest.raises(
        UserError, match="key 'policy': no shipped fleet model for 11 agents; set 'policy: fleet-n11"
    ):
        choose_policy(load_mission(path), str(path))


@pytest.mark.parametrize(
    "policy, message",
    [
        ("fleet-n5-scripted", "policy fleet-n5-scripted: trained for 5 agents, the mission has 2"),
        ("particle-n3-safe-maddpg", "particle-n3-safe-maddpg was trained for the particle world, not fleet"),
        ("no-such-model", "no-such-model"),
    ],
)
def test_a_policy_that_does_not_fit_the_mission_is_refused(tmp_path: Path, policy: str, message: str) -> None:
    from gcs.policy_choice import choose_policy
    from uavnav.errors import UserError

    path = write(tmp_path, BASE + f"policy: {policy}\n")
    with pytest.raises(UserError) as info:
        choose_policy(load_mission(path), str(path))
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_the_scripted_policy_fits_its_agent_count(tmp_path: Path) -> None:
    from gcs.policy_choice import choose_policy

    path = write(tmp_path, BASE + "policy: fleet-n2-scripted\ncruise_alt_m: 1.0\n")
    chosen = choose_policy(load_mission(path), str(path))
    assert chosen.name == "fleet-n2-scripted" and chosen.params.cruise_alt_m == 1.0
    assert chosen.ticks_per_action == 1 and chosen.trained_safety_distance_m == 0.0


THREE_VEHICLES = """\
origin: {lat: 47.0, lon: 8.0, alt: 400.0}
policy: fleet-n3-safe-maddpg
vehicles:
  - {name: a, system_id: 1, target: {ned_m: [1.0, 2.0]}}
  - {name: b, system_id: 2, target: {ned_m: [-1.0, 2.0]}}
  - {name: c, system_id: 3, target: {ned_m: [-1.0, -2.0]}}
"""


def test_a_trained_model_acts_at_its_training_rate(tmp_path: Path) -> None:
    from gcs.policy_choice import choose_policy
    from uavnav.errors import UserError
    from uavnav.policy import load_model

    trained = load_model("fleet-n3-safe-maddpg").config["env"]
    path = write(tmp_path, THREE_VEHICLES + f"control_hz: {2 * trained['control_hz']}\n")
    chosen = choose_policy(load_mission(path), str(path))
    assert chosen.ticks_per_action == 2
    expected = trained["collision_distance_m"] + trained["safety_margin_m"]
    assert chosen.trained_safety_distance_m == pytest.approx(expected)

    path = write(tmp_path, THREE_VEHICLES + f"control_hz: {1.5 * trained['control_hz']}\n")
    with pytest.raises(UserError, match=r"key 'control_hz': .* is not a whole multiple of the .* Hz policy"):
        choose_policy(load_mission(path), str(path))


def test_policy_hz_sets_the_rate_a_trained_model_acts_at(tmp_path: Path) -> None:
    from gcs.policy_choice import choose_policy
    from uavnav.errors import UserError

    path = write(tmp_path, THREE_VEHICLES + "control_hz: 10\npolicy_hz: 10\n")
    assert choose_policy(load_mission(path), str(path)).ticks_per_action == 1
    path = write(tmp_path, THREE_VEHICLES + "control_hz: 10\npolicy_hz: 4\n")
    not_a_multiple = r"key 'control_hz': 10 Hz is not a whole multiple of the 4 Hz policy"
    with pytest.raises(UserError, match=not_a_multiple):
        choose_policy(load_mission(path), str(path))
    path = write(tmp_path, THREE_VEHICLES + "policy_hz: 0\n")
    with pytest.raises(ConfigError, match=r"key 'policy_hz'.*> 0"):
        load_mission(path)


def test_auto_flies_the_model_trained_for_link_latency_and_feeds_it_its_last_actions(tmp_path: Path) -> None:
    from gcs.policy_choice import choose_policy
    from uavnav.policy import list_models

    path = write(tmp_path, THREE_VEHICLES.replace("policy: fleet-n3-safe-maddpg", "policy: auto"))
    chosen = choose_policy(load_mission(path), str(path))
    safe_n3 = [
        m for m in list_models() if m.num_agents == 3 and m.algorithm == "safe-maddpg" and m.world == "fleet"
    ]
    assert len(safe_n3) >= 2  # one trained with delay, one without
    assert chosen.name == "fleet-n3-safe-maddpg-latency"
    assert chosen.previous_action is True

    path = write(tmp_path, THREE_VEHICLES)  # the model without: no previous action in its observation
    assert choose_policy(load_mission(path), str(path)).previous_action is False
