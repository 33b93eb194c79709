"""Autopilot conventions from the HEARTBEAT, thrust meanings, and the hover position hold."""

import math

import numpy as np
import pytest

from gcs.conventions import ArduPilotConventions, Px4Conventions, UnsupportedAutopilot, conventions_for
from gcs.hold import hold_setpoint
from gcs.link import mavlink


def test_conventions_come_from_the_heartbeat_autopilot_field() -> None:
    assert isinstance(conventions_for(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA), ArduPilotConventions)
    assert isinstance(conventions_for(mavlink.MAV_AUTOPILOT_PX4), Px4Conventions)
    with pytest.raises(UnsupportedAutopilot, match="autopilot type 8"):
        conventions_for(mavlink.MAV_AUTOPILOT_INVALID)


def test_ardupilot_modes_and_climb_rate_thrust() -> None:
    ap = ArduPilotConventions(speed_up_m_s=2.5, speed_down_m_s=1.5)
    assert ap.attitude_mode.custom_mode == 20 and ap.land_mode.custom_mode == 9
    assert ap.thrust(0.0, 0.0, 0.0, 0.1) == 0.5
    assert ap.thrust(2.5, 0.0, 0.0, 0.1) == 1.0
    assert ap.thrust(-0.75, 0.0, 0.0, 0.1) == pytest.approx(0.25)
    assert ap.thrust(-9.0, 0.0, 0.0, 0.1) == 0.0


def test_px4_modes_pack_main_and_sub_mode_bytes() -> None:
    px4 = Px4Conventions()
    assert px4.attitude_mode.custom_mode == 6 << 16
    assert px4.land_mode.custom_mode == (4 << 16) | (6 << 24)
    assert px4.needs_setpoint_prestream and px4.prestream_s > 1.0


def test_px4_thrust_loop_pushes_against_a_missing_climb_and_tilts() -> None:
    px4 = Px4Conventions(hover_thrust=0.5)
    hover = px4.thrust(0.0, 0.0, 0.0, 0.1)
    assert hover == pytest.approx(0.5)
    too_slow = [px4.thrust(1.0, 0.0, 0.0, 0.1) for _ in range(20)]
    assert too_slow[0] > hover and too_slow[-1] > too_slow[0]  # P then I
    level = Px4Conventions(hover_thrust=0.5).thrust(0.0, 0.0, 0.0, 0.1)
    tilted = Px4Conventions(hover_thrust=0.5).thrust(0.0, 0.0, math.radians(20), 0.1)
    assert tilted == pytest.approx(level / math.cos(math.radians(20)))


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
def test_hold_tilts_towards_the_hold_point_whatever_the_heading(yaw: float) -> None:
    roll, pitch, yaw_rate, climb = hold_setpoint(np.zeros(3), np.zeros(3), yaw, np.array([1.0, 0.0, -1.0]))
    # the body-frame demand (forward = tan(-pitch), right = tan(roll)) rotated back to NED
    forward, right = math.tan(-pitch), math.tan(roll)
    north = math.cos(yaw) * forward - math.sin(yaw) * right
    east = math.sin(yaw) * forward + math.cos(yaw) * right
    assert north > 0.05 and abs(east) < 1e-9
    assert yaw_rate == 0.0 and climb > 0.0
