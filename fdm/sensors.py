"""Sensor models of the fleet: IMU, GPS, barometer and magnetic heading, vectorised over vehicles.

Each is computed from the JSBSim truth by :class:`SensorSuite` and corrupted with seeded noise:
white noise on every channel, a random-walk bias on the gyro, accelerometer and barometer, and a
GPS sampled at a fixed rate and delivered with a fixed latency. Parameters are in
``fdm/data/fleet.yaml`` under ``sensors``.
"""

import collections
import dataclasses
from typing import NamedTuple

import numpy as np

EARTH_RADIUS_M = 6378137.0
SEA_LEVEL_PRESSURE_PA = 101325.0


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    gps_hz: float = 10.0
    gps_latency_s: float = 0.1
    gps_pos_noise_m: float = 0.3
    gps_alt_noise_m: float = 0.5
    gps_vel_noise_m_s: float = 0.05
    gyro_noise_rad_s: float = 0.003
    gyro_bias_walk_rad_s_sqrt_s: float = 0.0005
    accel_noise_m_s2: float = 0.05
    accel_bias_walk_m_s2_sqrt_s: float = 0.002
    baro_noise_m: float = 0.1
    baro_bias_walk_m_sqrt_s: float = 0.01
    mag_heading_noise_rad: float = 0.01


class Home(NamedTuple):
    lat_deg: float
    lon_deg: float
    alt_m: float


class ImuReading(NamedTuple):
    time_s: float
    gyro_rad_s: np.ndarray  # (3,) body p q r
    accel_m_s2: np.ndarray  # (3,) body specific force (about -9.81 on z at rest)


class GpsReading(NamedTuple):
    time_s: float  # when the fix was taken (it arrives gps_latency_s later)
    lat_deg: float
    lon_deg: float
    alt_m: float  # above mean sea level
    vel_ned_m_s: np.ndarray  # (3,)
    fix: bool


class BaroReading(NamedTuple):
    time_s: float
    alt_m: float  # pressure altitude above home
    pressure_pa: float


class MagReading(NamedTuple):
    time_s: float
    heading_rad: float  # magnetic = true heading here (no declination modelled)


class SensorReadings(NamedTuple):
    imu: ImuReading
    gps: GpsReading
    baro: BaroReading
    mag: MagReading


def ned_to_geodetic(home: Home, pos_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat-earth conversion around ``home`` (accurate to millimetres over a few kilometres)."""
    lat0 = np.radians(home.lat_deg)
    lat = home.lat_deg + np.degrees(pos_ned[..., 0] / EARTH_RADIUS_M)
    lon = home.lon_deg + np.degrees(pos_ned[..., 1] / (EARTH_RADIUS_M * np.cos(lat0)))
    return lat, lon, home.alt_m - pos_ned[..., 2]


def geodetic_to_ned(home: Home, lat_deg: np.ndarray, lon_deg: np.ndarray, alt_m: np.ndarray) -> np.ndarray:
    lat0 = np.radians(home.lat_deg)
    north = np.radians(lat_deg - home.lat_deg) * EARTH_RADIUS_M
    east = np.radians(lon_deg - home.lon_deg) * EARTH_RADIUS_M * np.cos(lat0)
    return np.stack([north, east, home.alt_m - alt_m], axis=-1)


def isa_pressure_pa(alt_msl_m: np.ndarray) -> np.ndarray:
    """International Standard Atmosphere pressure in the troposphere."""
    return SEA_LEVEL_PRESSURE_PA * (1.0 - 2.25577e-5 * alt_msl_m) ** 5.25588


class SensorSuite:
    """The sensors of N vehicles, seeded once per reset.

    GPS fixes are taken by the fleet at ``gps_hz`` (fixed physics ticks) and delivered
    ``gps_latency_s`` later. IMU, barometer and heading are sampled when read -- at most once per
    physics tick, repeated reads at the same tick return the same sample -- from a random stream
    of their own per vehicle, so vehicle i's readings depend only on the seed and on when vehicle
    i is read, and a fleet nobody reads pays nothing for them. Bias random walks advance by the
    time elapsed since the vehicle's previous reading.
    """

    def __init__(self, config: SensorConfig, home: Home, num_vehicles: int, seed: int) -> None:
        self.config = config
        self.home = home
        self._n = num_vehicles
        streams = np.random.SeedSequence([seed, 0x5E45]).spawn(num_vehicles + 1)
        self._gps_rng = np.random.default_rng(streams[0])
        self._rngs = [np.random.default_rng(stream) for stream in streams[1:]]
        self._gyro_bias = np.zeros((num_vehicles, 3))
        self._accel_bias = np.zeros((num_vehicles, 3))
        self._baro_bias = np.zeros(num_vehicles)
        self._last: list[tuple[float, ImuReading, BaroReading, MagReading] | None] = [None] * num_vehicles
        self._gps_queue: collections.deque[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = (
            collections.deque()
        )
        self._gps: tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def sample_gps(self, time_s: float, pos_ned: np.ndarray, vel_ned: np.ndarray) -> None:
        """Take a fix of every vehicle now; it becomes the delivered reading ``gps_latency_s`` later."""
        c = self.config
        draw = self._gps_rng.standard_normal((self._n, 6))
        noisy = pos_ned + draw[:, :3] * np.array([c.gps_pos_noise_m, c.gps_pos_noise_m, c.gps_alt_noise_m])
        lat, lon, alt = ned_to_geodetic(self.home, noisy)
        vel = vel_ned + c.gps_vel_noise_m_s * draw[:, 3:]
        self._gps_queue.append((time_s, lat, lon, alt, vel))
        while self._gps_queue and self._gps_queue[0][0] <= time_s - c.gps_latency_s + 1e-9:
            self._gps = self._gps_queue.popleft()

    def readings(
        self,
        i: int,
        time_s: float,
        rates_body: np.ndarray,
        specific_force_body: np.ndarray,
        pos_ned: np.ndarray,
        yaw_rad: float,
    ) -> SensorReadings:
        """Vehicle ``i``'s readings now, from its truth (arrays (3,)); see the class docstring."""
        last = self._last[i]
        if last is None or last[0] != time_s:
            last = (time_s, *self._sample(i, time_s, rates_body, specific_force_body, pos_ned, yaw_rad))
            self._last[i] = last
        _, imu, baro, mag = last
        if self._gps is None:
            gps = GpsReading(0.0, self.home.lat_deg, self.home.lon_deg, self.home.alt_m, np.zeros(3), False)
        else:
            t_gps, lat, lon, alt, vel = self._gps
            gps = GpsReading(t_gps, float(lat[i]), float(lon[i]), float(alt[i]), vel[i].copy(), True)
        return SensorReadings(imu=imu, gps=gps, baro=baro, mag=mag)

    def _sample(
        self,
        i: int,
        time_s: float,
        rates_body: np.ndarray,
        specific_force_body: np.ndarray,
        pos_ned: np.ndarray,
        yaw_rad: float,
    ) -> tuple[ImuReading, BaroReading, MagReading]:
        c = self.config
        previous = self._last[i]
        root_dt = 0.0 if previous is None else np.sqrt(max(time_s - previous[0], 0.0))
        draw = self._rngs[i].standard_normal(15)
        self._gyro_bias[i] += c.gyro_bias_walk_rad_s_sqrt_s * root_dt * draw[0:3]
        self._accel_bias[i] += c.accel_bias_walk_m_s2_sqrt_s * root_dt * draw[3:6]
        self._baro_bias[i] += c.baro_bias_walk_m_sqrt_s * root_dt * draw[6]
        gyro = rates_body + self._gyro_bias[i] + c.gyro_noise_rad_s * draw[7:10]
        accel = specific_force_body + self._accel_bias[i] + c.accel_noise_m_s2 * draw[10:13]
        baro_alt = float(-pos_ned[2] + self._baro_bias[i] + c.baro_noise_m * draw[13])
        heading = float(np.mod(yaw_rad + c.mag_heading_noise_rad * draw[14], 2 * np.pi))
        pressure = float(isa_pressure_pa(np.array(self.home.alt_m + baro_alt)))
        return (
            ImuReading(time_s, gyro, accel),
            BaroReading(time_s, baro_alt, pressure),
            MagReading(time_s, heading),
        )
