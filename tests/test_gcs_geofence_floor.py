"""The geofence floor applies once a vehicle has climbed to cruise (ArduPilot's fence-floor
convention): an unsettled height estimate below the ground on the climb out is not a breach; the
same estimate in flight is, and the vehicle is landed."""

import types
from pathlib import Path

import numpy as np
import pytest

from gcs.clock import MissionClock
from gcs.mission import GeofenceConfig, load_mission
from gcs.orchestrator import Orchestrator
from gcs.vehicle import Phase
from uavnav.contract import FleetContractParams

MISSION = """\
origin: {lat: 47.0, lon: 8.0, alt: 400.0}
policy: fleet-n2-scripted
geofence: {half_width_m: 6.0, max_alt_m: 3.0, min_alt_m: -0.5}
vehicles:
  - {name: a, system_id: 1, target: {ned_m: [4.0, 3.0]}}
  - {name: b, system_id: 2, target: {ned_m: [-4.0, 3.0]}}
"""


def test_the_floor_can_be_left_out_of_the_box() -> None:
    fence = GeofenceConfig(half_width_m=6.0, max_alt_m=3.0, min_alt_m=-0.5)
    below_ground = np.array([1.0, 1.0, 0.6])  # NED: 0.6 m below the origin
    assert not fence.contains(below_ground)
    assert fence.contains(below_ground, with_floor=False)
    assert not fence.contains(np.array([6.5, 0.0, 0.6]), with_floor=False)  # the walls stay
    assert not fence.contains(np.array([0.0, 0.0, -3.5]), with_floor=False)  # and the ceiling


def vehicle(index: int, phase: Phase) -> types.SimpleNamespace:
    landings: list[str] = []
    return types.SimpleNamespace(
        index=index,
        name=f"v{index}",
        phase=phase,
        estimator=types.SimpleNamespace(truth=lambda: None),
        fence_violated=False,
        failure=None,
        land_and_disarm="land",
        start=landings.append,
        landings=landings,
    )


@pytest.mark.parametrize(("phase", "breached"), [(Phase.ASCENDING, False), (Phase.FLYING, True)])
def test_a_height_estimate_below_the_floor_is_a_breach_only_after_the_climb(
    tmp_path: Path, phase: Phase, breached: bool
) -> None:
    path = tmp_path / "mission.yaml"
    path.write_text(MISSION, encoding="utf-8")
    vehicles = [vehicle(0, phase), vehicle(1, Phase.FLYING)]
    orchestrator = Orchestrator(
        load_mission(path), vehicles, None, None, FleetContractParams(), MissionClock(1.0)
    )
    orchestrator._monitor(np.array([[0.0, 0.0, 0.6], [3.0, 0.0, -1.0]]))
    assert orchestrator.geofence_violation is breached
    assert vehicles[0].fence_violated is breached
    assert vehicles[0].landings == (["land"] if breached else [])
    assert (vehicles[0].phase is Phase.LANDING) is breached
