"""fdm.Fleet: lockstep fleet of real JSBSim vehicles -- backend contract, contacts, crashes, seeds."""

import numpy as np
import pytest

from fdm import Fleet, FleetConfig, WindConfig
from fdm.autopilot import Mode
from uavnav.backend import AttitudeSetpoints


def _setpoints(n: int, pitch: float = 0.0, climb: float = 0.0) -> AttitudeSetpoints:
    return AttitudeSetpoints(np.zeros(n), np.full(n, pitch), np.zeros(n), np.full(n, climb))


def _line(n: int, spacing: float) -> np.ndarray:
    return np.array([[0.0, spacing * i, 0.0] for i in range(n)])


def test_reset_puts_vehicles_on_their_feet_armed_and_idle() -> None:
    fleet = Fleet(3)
    truth = fleet.reset(_line(3, 2.0), np.array([0.0, 1.0, -1.0]), seed=0)
    assert truth.pos_ned.shape == (3, 3)
    np.testing.assert_allclose(truth.pos_ned[:, 1], [0.0, 2.0, 4.0], atol=1e-3)
    assert np.all(np.abs(truth.altitude_m - fleet.airframe.rest_height_m) < 0.01)
    np.testing.assert_allclose(truth.euler_rad[:, 2], [0.0, 1.0, -1.0], atol=1e-6)
    assert truth.modes == (Mode.IDLE,) * 3 and truth.armed.all() and truth.landed.all()
    assert not truth.crashed.any() and not truth.collided.any()
    assert fleet.control_period_s == pytest.approx(0.1)


def test_step_climbs_in_lockstep_and_holds_the_setpoints_one_control_period() -> None:
    fleet = Fleet(2)
    fleet.reset(_line(2, 3.0), np.zeros(2), seed=0)
    for _ in range(10):
        truth = fleet.step(_setpoints(2, climb=1.0))
    assert truth.time_s == pytest.approx(1.0)
    assert np.all(truth.altitude_m > 0.5)
    assert abs(truth.altitude_m[0] - truth.altitude_m[1]) < 1e-6


def test_same_seed_same_flight_with_turbulence_and_sensors() -> None:
    config = FleetConfig(wind=WindConfig(north_m_s=2.0, turbulence="milspec", turbulence_severity=4))

    def fly(seed: int) -> tuple[np.ndarray, np.ndarray]:
        fleet = Fleet(2, config)
        fleet.reset(_line(2, 3.0), np.zeros(2), seed=seed)
        for _ in range(15):
            truth = fleet.step(_setpoints(2, pitch=-0.1, climb=0.8))
        return truth.pos_ned, fleet.sensors(1).imu.gyro_rad_s

    a, b, c = fly(5), fly(5), fly(6)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_reset_twice_repeats_the_flight_exactly() -> None:
    fleet = Fleet(1)
    runs = []
    for _ in range(2):
        fleet.reset(np.zeros((1, 3)), np.zeros(1), seed=9)
        for _ in range(8):
            truth = fleet.step(_setpoints(1, pitch=-0.2, climb=1.0))
        runs.append(truth.pos_ned)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_vehicles_flying_into_each_other_are_counted_as_colliding() -> None:
    fleet = Fleet(2, FleetConfig(collision_radius_m=0.3))
    # two vehicles 2 m apart on the north axis, facing each other, flying forward (nose down)
    fleet.reset(np.array([[0.0, 0.0, -1.0], [2.0, 0.0, -1.0]]), np.array([0.0, np.pi]), seed=0)
    collided = False
    for _ in range(30):
        truth = fleet.step(_setpoints(2, pitch=-0.25))
        collided |= bool(truth.collided.all())
    assert collided
    assert fleet.collision_events >= 1
    assert not truth.crashed.any()


def test_collision_crashes_option_stops_both_vehicles() -> None:
    fleet = Fleet(2, FleetConfig(collision_radius_m=0.3, collision_crashes=True))
    fleet.reset(np.array([[0.0, 0.0, -1.0], [2.0, 0.0, -1.0]]), np.array([0.0, np.pi]), seed=0)
    for _ in range(30):
        truth = fleet.step(_setpoints(2, pitch=-0.25))
    assert truth.crashed.all()
    assert truth.modes == (Mode.CRASHED, Mode.CRASHED)


def test_falling_from_height_is_a_ground_strike_and_crashed_is_sticky() -> None:
    fleet = Fleet(2)
    fleet.reset(np.array([[0.0, 0.0, -3.0], [0.0, 5.0, -3.0]]), np.zeros(2), seed=0)
    fleet.vehicles[0].autopilot.disarm()
    fleet.advance(int(2.0 / fleet.physics_dt_s))
    truth = fleet.truth()
    assert truth.crashed.tolist() == [True, False]
    assert not fleet.vehicles[0].autopilot.arm(force=True).ok
    truth = fleet.step(_setpoints(2))
    assert truth.crashed[0] and truth.modes[0] is Mode.CRASHED
    fleet.reset(np.array([[0.0, 0.0, 0.0], [0.0, 5.0, 0.0]]), np.zeros(2), seed=0)
    assert not fleet.truth().crashed.any()


def test_sensors_are_noisy_timestamped_and_gps_is_global_around_home() -> None:
    fleet = Fleet(1)
    fleet.reset(np.array([[10.0, -5.0, 0.0]]), np.zeros(1), seed=4)
    fleet.advance(int(1.0 / fleet.physics_dt_s))
    readings = fleet.sensors(0)
    assert readings.imu.time_s == pytest.approx(1.0)
    assert readings.imu.accel_m_s2[2] == pytest.approx(-9.81, abs=0.3)
    assert np.all(np.abs(readings.imu.gyro_rad_s) < 0.05)
    gps = readings.gps
    assert gps.fix and gps.time_s == pytest.approx(1.0 - fleet.config.sensors.gps_latency_s)
    lat, lon, alt = fleet.home
    assert (gps.lat_deg - lat) * 111_320 == pytest.approx(10.0, abs=3.0)
    assert (gps.lon_deg - lon) * 111_320 * np.cos(np.radians(lat)) == pytest.approx(-5.0, abs=3.0)
    assert gps.alt_m == pytest.approx(alt, abs=3.0)
    assert readings.baro.alt_m == pytest.approx(fleet.airframe.rest_height_m, abs=0.5)
    assert readings.mag.heading_rad == pytest.approx(0.0, abs=0.05) or readings.mag.heading_rad > 6.2


def test_the_bundled_f450_flies_with_the_same_autopilot() -> None:
    fleet = Fleet(1, FleetConfig(airframe="f450"))
    fleet.reset(np.zeros((1, 3)), np.zeros(1), seed=0)
    assert fleet.vehicles[0].autopilot.takeoff(1.0).ok
    fleet.advance(int(4.0 / fleet.physics_dt_s))
    truth = fleet.truth()
    assert truth.altitude_m[0] == pytest.approx(1.0, abs=0.1)
    assert np.all(np.abs(truth.euler_rad[0, :2]) < 0.02)


def test_wind_and_turbulence_act_through_the_jsbsim_atmosphere() -> None:
    def drift(wind: WindConfig) -> np.ndarray:
        fleet = Fleet(1, FleetConfig(wind=wind))
        fleet.reset(np.array([[0.0, 0.0, -1.0]]), np.zeros(1), seed=2)
        # flown level (HOLD would brake against the drift, as a real autopilot's position hold does)
        fleet.vehicles[0].autopilot.set_attitude_target(0.0, 0.0, 0.0, climb_rate_m_s=0.0)
        fleet.advance(int(3.0 / fleet.physics_dt_s))
        return fleet.truth().pos_ned[0, :2]

    assert np.allclose(drift(WindConfig()), 0.0, atol=1e-3)
    steady = drift(WindConfig(east_m_s=3.0))  # roll is held level, so the vehicle drifts downwind
    assert steady[1] > 0.5 and abs(steady[0]) < 0.05
    gusty = drift(WindConfig(east_m_s=3.0, turbulence="milspec", turbulence_severity=4))
    assert not np.allclose(gusty, steady, atol=1e-3)
