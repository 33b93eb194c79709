"""The MAVLink FleetBackend against a real ``uavnav sitl --lockstep`` fleet on loopback."""

import socket

import numpy as np
import pytest

from gcs.geo import GeoOrigin
from gcs.mavlink_fleet import MavlinkFleet
from uavnav.backend import AttitudeSetpoints

ORIGIN = GeoOrigin(47.397742, 8.545594, 488.0)
SPAWN = np.array([[0.0, 0.0, 0.0], [0.0, 2.5, 0.0]])


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory):
    log = tmp_path_factory.mktemp("lockstep") / "sitl.log"
    with MavlinkFleet.start_local(
        2, ORIGIN, endpoint=f"tcp:127.0.0.1:{free_port()}", seed=0, log_path=log
    ) as f:
        yield f


def fly(fleet: MavlinkFleet, seed: int) -> list[np.ndarray]:
    climb = AttitudeSetpoints(np.zeros(2), np.zeros(2), np.zeros(2), np.full(2, 0.8))
    forward = AttitudeSetpoints(np.zeros(2), np.array([-0.1, -0.05]), np.array([0.0, 0.3]), np.zeros(2))
    state = fleet.reset(SPAWN, np.zeros(2), seed)
    positions = [state.pos_ned]
    for k in range(30):
        state = fleet.step(climb if k < 15 else forward)
        positions.append(state.pos_ned)
    return positions, state


def test_steps_advance_simulated_time_and_the_ekf_tracks_the_truth(fleet: MavlinkFleet) -> None:
    positions, state = fly(fleet, seed=3)
    assert fleet.num_vehicles == 2
    assert state.time_s == pytest.approx(30 * fleet.control_period_s)
    # the SITL projects on a sphere, the GCS on WGS-84 radii: 0.3 % of the distance from home
    assert np.allclose(positions[0][:, :2], SPAWN[:, :2], atol=0.01)
    assert (-state.pos_ned[:, 2] > 0.8).all()  # climbed
    assert state.pos_ned[0, 0] > positions[15][0, 0] + 0.05  # nose down flies north
    assert np.abs(state.estimate.pos_ned - state.pos_ned)[:, :2].max() < 0.3
    assert not state.crashed.any()


def test_the_same_seed_and_setpoints_give_the_same_transitions(fleet: MavlinkFleet) -> None:
    first, _ = fly(fleet, seed=11)
    second, _ = fly(fleet, seed=11)
    assert np.allclose(np.array(first), np.array(second), atol=1e-9)
