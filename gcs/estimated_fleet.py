"""Sensor realism for training: an in-process fleet whose states also carry the GCS's EKF estimate.

``uavnav.envs.fleet`` with ``observations: ekf`` builds its observations from ``state.estimate``
instead of the truth, so a policy learns on what the ground station will see in flight: the same
:class:`gcs.ekf.PositionEkf` as :class:`gcs.estimator.VehicleEstimator`, fed with the fleet's noisy
sensor models (IMU specific force each telemetry period, GPS fixes with their latency, barometric
pressure), attitude as the vehicles report it and body rates from the gyro. Rewards, metrics and
the safety constraints stay on the truth. Each EKF starts at the spawn point, as the GCS knows
where its vehicles stand when a mission begins.

It wraps any fleet with ``fdm.Fleet``'s finer-grained API structurally (``reset``, ``advance``,
``truth``, ``sensors``, ``vehicles[i].autopilot``, ``home``, ``physics_dt_s``), so ``gcs`` still
never imports ``fdm``; the CLI layer composes the two (``uavnav.commands.fleet_backends``).
"""

import dataclasses
from typing import Any

import numpy as np

from gcs.ekf import EkfNoise, PositionEkf, rotation_body_to_ned
from gcs.estimator import pressure_altitude_m
from gcs.geo import GeoOrigin


@dataclasses.dataclass(frozen=True)
class EstimatedState:
    """The estimate of N vehicles (satisfies ``uavnav.backend.FleetState``)."""

    time_s: float
    pos_ned: np.ndarray
    vel_ned: np.ndarray
    euler_rad: np.ndarray
    rates_body: np.ndarray
    crashed: np.ndarray


@dataclasses.dataclass(frozen=True)
class TruthWithEstimate:
    """The truth (for rewards and metrics) and, as ``estimate``, what the GCS would believe."""

    time_s: float
    pos_ned: np.ndarray
    vel_ned: np.ndarray
    euler_rad: np.ndarray
    rates_body: np.ndarray
    crashed: np.ndarray
    estimate: EstimatedState


class EstimatedFleet:
    """A ``FleetBackend`` over ``fleet`` (an ``fdm.Fleet`` with sensors enabled) adding EKF estimates."""

    def __init__(
        self, fleet: Any, control_hz: float, telemetry_hz: float, noise: EkfNoise | None = None
    ) -> None:
        self._fleet = fleet
        self._noise = noise
        self._period_ticks = max(1, round(1.0 / (telemetry_hz * fleet.physics_dt_s)))
        self._periods_per_step = max(1, round(telemetry_hz / control_hz))
        home = fleet.home
        self._origin = GeoOrigin(float(home.lat_deg), float(home.lon_deg), float(home.alt_m))
        self._ekfs: list[PositionEkf] = []
        self._last_fix_s: list[float | None] = []

    @property
    def num_vehicles(self) -> int:
        return int(self._fleet.num_vehicles)

    @property
    def control_period_s(self) -> float:
        return self._periods_per_step * self._period_ticks * float(self._fleet.physics_dt_s)

    def reset(self, spawn_ned: np.ndarray, spawn_yaw_rad: np.ndarray, seed: int) -> TruthWithEstimate:
        truth = self._fleet.reset(spawn_ned, spawn_yaw_rad, seed)
        self._ekfs = [PositionEkf(self._noise) for _ in range(self.num_vehicles)]
        self._last_fix_s = [None] * self.num_vehicles
        for i, ekf in enumerate(self._ekfs):
            baro = self._fleet.sensors(i).baro
            ekf.initialise(
                np.asarray(truth.pos_ned[i], dtype=float), pressure_altitude_m(baro.pressure_pa / 100)
            )
        return self._with_estimate(truth)

    def step(self, setpoints: Any) -> TruthWithEstimate:
        """Hold the setpoints for one control period, fusing sensors every telemetry period."""
        crashed = self._fleet.truth().crashed
        for i, vehicle in enumerate(self._fleet.vehicles):
            if not crashed[i]:
                vehicle.autopilot.set_attitude_target(
                    float(setpoints.roll_rad[i]),
                    float(setpoints.pitch_rad[i]),
                    float(setpoints.yaw_rate_rad_s[i]),
                    climb_rate_m_s=float(setpoints.climb_rate_m_s[i]),
                )
        dt = self._period_ticks * float(self._fleet.physics_dt_s)
        for _ in range(self._periods_per_step):
            self._fleet.advance(self._period_ticks)
            self._fuse(dt)
        return self._with_estimate(self._fleet.truth())

    def close(self) -> None:
        self._fleet.close()

    def _fuse(self, dt_s: float) -> None:
        euler = self._fleet.truth().euler_rad
        for i, ekf in enumerate(self._ekfs):
            readings = self._fleet.sensors(i)
            ekf.predict(
                dt_s, np.asarray(readings.imu.accel_m_s2, dtype=float), rotation_body_to_ned(*euler[i])
            )
            gps = readings.gps
            if gps.fix and gps.time_s != self._last_fix_s[i]:
                self._last_fix_s[i] = gps.time_s
                position = self._origin.to_ned(gps.lat_deg, gps.lon_deg, gps.alt_m)
                ekf.update_gps(position, np.asarray(gps.vel_ned_m_s, dtype=float)[:2])
            ekf.update_baro(pressure_altitude_m(readings.baro.pressure_pa / 100))

    def _with_estimate(self, truth: Any) -> TruthWithEstimate:
        n = self.num_vehicles
        gyro = np.array([self._fleet.sensors(i).imu.gyro_rad_s for i in range(n)], dtype=float)
        estimate = EstimatedState(
            time_s=float(truth.time_s),
            pos_ned=np.array([ekf.pos_ned for ekf in self._ekfs]),
            vel_ned=np.array([ekf.vel_ned for ekf in self._ekfs]),
            euler_rad=np.asarray(truth.euler_rad, dtype=float),
            rates_body=gyro,
            crashed=np.asarray(truth.crashed, dtype=bool),
        )
        return TruthWithEstimate(
            float(truth.time_s),
            np.asarray(truth.pos_ned, dtype=float),
            np.asarray(truth.vel_ned, dtype=float),
            np.asarray(truth.euler_rad, dtype=float),
            np.asarray(truth.rates_body, dtype=float),
            np.asarray(truth.crashed, dtype=bool),
            estimate,
        )
