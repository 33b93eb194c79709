"""The per-vehicle EKF on synthetic flights: it converges, beats raw GPS, and rejects outliers."""

from typing import NamedTuple

import numpy as np
import pytest

from gcs.ekf import GRAVITY_M_S2, PositionEkf, rotation_body_to_ned

IMU_HZ, GPS_HZ = 50, 10
GPS_STD_M = 0.3


def synthetic_flight(seconds: float, rng: np.random.Generator):
    """A vehicle flying a 2 m circle at 1 m altitude with slow yaw; yields IMU/GPS/baro samples."""
    dt = 1.0 / IMU_HZ
    omega = 0.4
    bias = np.array([0.08, -0.05, 0.1])
    for k in range(int(seconds * IMU_HZ)):
        t = k * dt
        pos = np.array([2.0 * np.cos(omega * t), 2.0 * np.sin(omega * t), -1.0])
        vel = np.array([-2.0 * omega * np.sin(omega * t), 2.0 * omega * np.cos(omega * t), 0.0])
        acc = np.array([-2.0 * omega**2 * np.cos(omega * t), -2.0 * omega**2 * np.sin(omega * t), 0.0])
        euler = (0.05 * np.sin(t), -0.04 * np.cos(t), 0.3 * t)
        rotation = rotation_body_to_ned(*euler)
        specific_force = rotation.T @ (acc - np.array([0.0, 0.0, GRAVITY_M_S2]))
        imu = specific_force + bias + rng.normal(0.0, 0.1, 3)
        gps = pos + rng.normal(0.0, [GPS_STD_M, GPS_STD_M, 0.5]) if k % (IMU_HZ // GPS_HZ) == 0 else None
        gps_vel = vel[:2] + rng.normal(0.0, 0.1, 2) if gps is not None else None
        baro = 100.0 - pos[2] + rng.normal(0.0, 0.1) if gps is not None else None
        yield t, pos, rotation, imu, gps, gps_vel, baro


class FilterRun(NamedTuple):
    ekf: PositionEkf
    horizontal_rmse_m: float
    jumps: list[tuple[bool, float]]  # (accepted, horizontal jump) for each injected outlier
    height_rmse_m: float


def run_filter(seconds: float, seed: int, outlier_at_s: float | None = None) -> FilterRun:
    """The filter starts from the first GPS fix, before any barometer reading (whose datum is 100 m
    below the mission origin), as a GCS meets a vehicle mid-stream."""
    rng = np.random.default_rng(seed)
    ekf = PositionEkf()
    errors, jumps, height_errors = [], [], []
    for t, pos, rotation, imu, gps, gps_vel, baro in synthetic_flight(seconds, rng):
        ekf.predict(1.0 / IMU_HZ, imu, rotation)
        if gps is not None:
            if outlier_at_s is not None and abs(t - outlier_at_s) < 1e-9:
                before = ekf.pos_ned
                accepted = ekf.update_gps(gps + np.array([8.0, -6.0, 0.0]), gps_vel)
                jumps.append((accepted, np.linalg.norm(ekf.pos_ned[:2] - before[:2])))
            else:
                ekf.update_gps(gps, gps_vel)
            ekf.update_baro(baro)
        if t > 5.0:
            errors.append(np.linalg.norm(ekf.pos_ned[:2] - pos[:2]))
            height_errors.append(ekf.pos_ned[2] - pos[2])
    return FilterRun(ekf, rms(errors), jumps, rms(height_errors))


def rms(values: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


@pytest.mark.parametrize("seed", [0, 1])
def test_converges_to_well_below_the_gps_noise(seed: int) -> None:
    run = run_filter(30.0, seed)
    assert run.horizontal_rmse_m < 0.6 * GPS_STD_M
    assert run.ekf.rejected <= 3  # gate at 99.9 %: honest fixes almost never fail it


@pytest.mark.parametrize("seed", [0, 1])
def test_the_height_follows_the_barometer_whatever_its_datum(seed: int) -> None:
    """The barometer (0.1 m noise) is referenced on its first reading and then carries the height:
    far below the GPS's 0.5 m vertical noise. Unreferenced, its 101 m reading failed every gate."""
    run = run_filter(30.0, seed)
    assert run.ekf.baro_referenced
    assert run.height_rmse_m < 0.1


def test_a_gps_outlier_is_rejected_and_does_not_move_the_estimate() -> None:
    run = run_filter(20.0, seed=3, outlier_at_s=12.0)
    [(accepted, jump)] = run.jumps
    assert not accepted
    assert jump < 0.05
    assert run.horizontal_rmse_m < 0.6 * GPS_STD_M


def test_a_filter_that_lost_track_reinitialises_from_gps() -> None:
    ekf = PositionEkf()
    ekf.initialise(np.zeros(3))
    rotation = np.eye(3)
    level = np.array([0.0, 0.0, -GRAVITY_M_S2])
    for _ in range(200):  # the vehicle was moved 20 m while the filter was not told
        ekf.predict(0.02, level, rotation)
        ekf.update_gps(np.array([20.0, 0.0, 0.0]))
    assert np.linalg.norm(ekf.pos_ned - np.array([20.0, 0.0, 0.0])) < 1.0


def test_the_estimator_drops_non_finite_telemetry_instead_of_poisoning_the_ekf() -> None:
    from types import SimpleNamespace

    from gcs.clock import MissionClock
    from gcs.estimator import VehicleEstimator
    from gcs.geo import GeoOrigin

    class Link:
        def __init__(self) -> None:
            self.handlers = {}
            self.clock = MissionClock(1.0)

        def subscribe(self, kind, handler) -> None:
            self.handlers[kind] = handler

    link = Link()
    origin = GeoOrigin(47.0, 8.0, 400.0)
    estimator = VehicleEstimator(link, origin)
    att = dict(roll=0.0, pitch=0.0, yaw=0.0, rollspeed=0.0, pitchspeed=0.0, yawspeed=0.0)
    link.handlers["ATTITUDE"](SimpleNamespace(**att))
    fix = dict(
        fix_type=3, lat=470000000, lon=80000000, alt=401000, vel=0, cog=0xFFFF, h_acc=0, v_acc=0, vel_acc=0
    )
    link.handlers["GPS_RAW_INT"](SimpleNamespace(**fix))
    for k in range(1, 20):
        imu = SimpleNamespace(time_usec=k * 20_000, xacc=0.0, yacc=0.0, zacc=-GRAVITY_M_S2)
        link.handlers["HIGHRES_IMU"](imu)
    link.handlers["HIGHRES_IMU"](SimpleNamespace(time_usec=400_000, xacc=float("nan"), yacc=0.0, zacc=-9.8))
    link.handlers["ATTITUDE"](SimpleNamespace(**{**att, "yaw": float("inf")}))
    link.handlers["SCALED_PRESSURE"](SimpleNamespace(press_abs=float("nan")))
    link.handlers["GPS_RAW_INT"](SimpleNamespace(**{**fix, "lat": 2_000_000_000}))
    estimate = estimator.estimate()
    assert estimate.valid
    assert np.isfinite(estimate.pos_ned).all() and np.isfinite(estimate.euler_rad).all()
    assert np.allclose(estimate.pos_ned, [0.0, 0.0, -1.0], atol=0.05)
    assert estimator.malformed == 4


def test_modelling_gps_latency_removes_the_lag_of_delayed_fixes() -> None:
    """Fixes 0.2 s old: fused as p(t - L) ~ p(t) - L v(t) they no longer drag the estimate back."""
    from gcs.ekf import EkfNoise

    latency_steps = int(0.2 * IMU_HZ)
    rmse = {}
    for latency in (0.0, 0.2):
        rng = np.random.default_rng(4)
        ekf = PositionEkf(EkfNoise(gps_latency_s=latency))
        history, errors = [], []
        for t, pos, rotation, imu, gps, gps_vel, _ in synthetic_flight(30.0, rng):
            history.append((gps, gps_vel))
            ekf.predict(1.0 / IMU_HZ, imu, rotation)
            old_gps, old_vel = history[-latency_steps] if len(history) > latency_steps else (None, None)
            if old_gps is not None:
                ekf.update_gps(old_gps, old_vel)
            if t > 5.0:
                errors.append(np.linalg.norm(ekf.pos_ned[:2] - pos[:2]))
        rmse[latency] = np.sqrt(np.mean(np.square(errors)))
    assert rmse[0.2] < 0.8 * rmse[0.0]
