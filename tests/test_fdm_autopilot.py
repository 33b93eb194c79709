"""Autopilot tuning targets of issue 4, shown on the real JSBSim Mavic model (short simulated runs)."""

import numpy as np
import pytest

from fdm import Fleet, FleetConfig
from fdm.autopilot import Mode

PITCH_STEP_RAD = np.radians(10.0)


def _hovering_fleet(alt_m: float = 1.0, roll_pitch=None) -> Fleet:
    fleet = Fleet(1)
    fleet.reset(np.array([[0.0, 0.0, -alt_m]]), np.zeros(1), seed=3, spawn_roll_pitch_rad=roll_pitch)
    return fleet


def _record(fleet: Fleet, prop: str, ticks: int) -> np.ndarray:
    fdm = fleet.vehicles[0].fdm
    values = []
    for _ in range(ticks):
        fleet.advance(1)
        values.append(fdm[prop])
    return np.array(values)


def test_hover_at_one_metre_holds_within_5_cm_rms() -> None:
    fleet = Fleet(1)
    fleet.reset(np.zeros((1, 3)), np.zeros(1), seed=1)
    assert fleet.vehicles[0].autopilot.takeoff(1.0).ok
    fleet.advance(int(4.0 / fleet.physics_dt_s))
    altitudes = []
    for _ in range(50):  # 5 s sampled at 10 Hz
        fleet.advance(40)
        altitudes.append(fleet.truth().altitude_m[0])
    rms = np.sqrt(np.mean((np.array(altitudes) - 1.0) ** 2))
    assert rms < 0.05, rms
    assert fleet.truth().modes[0] is Mode.HOLD


def test_pitch_step_of_10_degrees_rises_fast_without_much_overshoot() -> None:
    fleet = _hovering_fleet()
    fleet.advance(400)
    fleet.vehicles[0].autopilot.set_attitude_target(0.0, PITCH_STEP_RAD, 0.0, climb_rate_m_s=0.0)
    theta = _record(fleet, "attitude/theta-rad", 200)
    t = np.arange(1, theta.size + 1) * fleet.physics_dt_s
    rise = t[np.argmax(theta >= 0.9 * PITCH_STEP_RAD)] - t[np.argmax(theta >= 0.1 * PITCH_STEP_RAD)]
    overshoot = (theta.max() - PITCH_STEP_RAD) / PITCH_STEP_RAD
    assert 0 < rise < 0.3, rise
    assert overshoot < 0.15, overshoot
    assert abs(theta[-1] - PITCH_STEP_RAD) < np.radians(1.0)


@pytest.mark.parametrize("yaw_rate", [1.0, -0.5])
def test_yaw_rate_steps_are_tracked(yaw_rate: float) -> None:
    fleet = _hovering_fleet()
    fleet.advance(200)
    fleet.vehicles[0].autopilot.set_attitude_target(0.0, 0.0, yaw_rate, climb_rate_m_s=0.0)
    r = _record(fleet, "velocities/r-rad_sec", 400)
    assert abs(np.mean(r[200:]) - yaw_rate) < 0.05 * abs(yaw_rate)


def test_recovers_from_a_30_degree_upset_at_2_m_without_touching_the_ground() -> None:
    fleet = _hovering_fleet(2.0, roll_pitch=np.array([[np.radians(30.0), 0.0]]))
    altitudes, tilts = [], []
    for _ in range(60):
        fleet.advance(4)
        truth = fleet.truth()
        altitudes.append(truth.altitude_m[0])
        tilts.append(np.max(np.abs(truth.euler_rad[0, :2])))
    assert min(altitudes) > 1.0
    assert tilts[-1] < np.radians(2.0)
    assert not fleet.truth().crashed[0]


def test_arm_takeoff_land_disarms_and_stops_the_motors() -> None:
    fleet = Fleet(1)
    fleet.reset(np.zeros((1, 3)), np.zeros(1), seed=2, armed=False)
    ap = fleet.vehicles[0].autopilot
    assert not ap.armed and not ap.takeoff(1.0).ok
    assert ap.arm().ok and ap.mode is Mode.IDLE
    assert ap.takeoff(0.8).ok
    fleet.advance(int(3.0 / fleet.physics_dt_s))
    assert ap.mode is Mode.HOLD and not ap.landed
    assert ap.land().ok
    fleet.advance(int(4.0 / fleet.physics_dt_s))
    assert ap.landed and ap.mode is Mode.DISARMED and not ap.armed
    fleet.advance(400)
    rpm = [fleet.vehicles[0].fdm[f"propulsion/engine[{i}]/propeller-rpm"] for i in range(4)]
    assert max(rpm) < 1.0, rpm
    assert not fleet.truth().crashed[0]


def test_params_read_and_write_the_running_gains() -> None:
    fleet = Fleet(1)
    params = fleet.vehicles[0].autopilot.params
    assert params["max_tilt_rad"] == pytest.approx(0.61)
    params["attitude_kp"] = 7.5
    assert fleet.vehicles[0].fdm["ap/gains/attitude-kp"] == pytest.approx(7.5)
    with pytest.raises(KeyError):
        params["no_such_gain"] = 1.0


def test_attitude_wins_over_full_thrust_and_integrators_do_not_wind_up() -> None:
    fleet = _hovering_fleet(2.0)
    fdm = fleet.vehicles[0].fdm
    ap = fleet.vehicles[0].autopilot
    fleet.advance(100)
    ap.set_attitude_target(0.3, 0.0, 0.0, thrust=1.0)  # the collective alone saturates every motor
    roll = _record(fleet, "attitude/phi-rad", 100)
    assert abs(roll[-1] - 0.3) < 0.01  # attitude tracked although the thrust asked for is impossible
    assert fdm["ap/integrator-trigger"] == 1  # integrators held while saturated
    ap.set_attitude_target(0.0, 0.0, 0.0, climb_rate_m_s=0.0)
    roll = _record(fleet, "attitude/phi-rad", 200)
    assert roll.min() > -0.02 and abs(roll[-1]) < 0.01  # back to level without a wound-up overshoot


def test_yaw_has_the_lowest_priority_so_big_yaw_steps_keep_altitude_and_level() -> None:
    fleet = Fleet(1, FleetConfig(airframe="f450"))  # the F450 has little yaw authority to spare
    fleet.reset(np.array([[0.0, 0.0, -1.0]]), np.zeros(1), seed=3)
    ap = fleet.vehicles[0].autopilot
    altitudes, tilts = [], []
    for yaw_rate in (3.0, -3.0, 0.0):
        ap.set_attitude_target(0.0, 0.0, yaw_rate, climb_rate_m_s=0.0)
        for _ in range(30):
            fleet.advance(10)
            truth = fleet.truth()
            altitudes.append(truth.altitude_m[0])
            tilts.append(np.max(np.abs(truth.euler_rad[0, :2])))
    assert max(altitudes) < 1.05 and min(altitudes) > 0.8
    assert max(tilts) < np.radians(3.0)


def _cruising_north(speed_m_s: float) -> Fleet:
    """A vehicle at 1 m, pitched forward until it flies north at ``speed_m_s``."""
    fleet = _hovering_fleet()
    fleet.vehicles[0].autopilot.set_attitude_target(0.0, -0.2, 0.0, climb_rate_m_s=0.0)
    while fleet.truth().vel_ned[0, 0] < speed_m_s:
        fleet.advance(10)
    return fleet


@pytest.mark.parametrize("command", ["land", "hold"])
def test_hold_and_land_brake_the_horizontal_drift(command: str) -> None:
    """Like ArduPilot's BRAKE/LAND and PX4's LOITER/LAND: from 2 m/s the vehicle stops within about
    v / brake_gain (1.3 m); levelled without braking, drag alone left it 2 m/s after the 2 s of a
    1 m descent (9 m of drift in a GCS run)."""
    fleet = _cruising_north(2.0)
    start = fleet.truth().pos_ned[0, :2].copy()
    autopilot = fleet.vehicles[0].autopilot
    assert getattr(autopilot, command)().ok
    fleet.advance(int(4.0 / fleet.physics_dt_s))
    truth = fleet.truth()
    assert np.linalg.norm(truth.pos_ned[0, :2] - start) < 2.0
    assert np.linalg.norm(truth.vel_ned[0, :2]) < 0.15
    if command == "land":
        assert truth.modes[0] is Mode.DISARMED  # touched down and disarmed, upright
    else:
        assert truth.modes[0] is Mode.HOLD and abs(truth.altitude_m[0] - 1.0) < 0.15
