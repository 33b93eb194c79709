"""From one vehicle's telemetry to its state estimate in the mission frame (and truth, if offered).

Subscribes to the link: ATTITUDE (the vehicle's own attitude and body rates, which the observation
uses for heading and rates), HIGHRES_IMU or SCALED_IMU (EKF prediction), GPS_RAW_INT (raw GPS fix
and ground velocity, converted from lat/lon/alt to the mission frame), SCALED_PRESSURE (barometric
altitude) and SIM_STATE (simulator truth, used only to score the estimate, never to fly).
"""

import dataclasses
import math
import threading

import numpy as np

from gcs.ekf import EkfNoise, PositionEkf, rotation_body_to_ned
from gcs.geo import GeoOrigin
from gcs.link import Message, TelemetryLink
from gcs.pace import VehiclePace

_STANDARD_PRESSURE_HPA = 1013.25
_MAX_PREDICT_STEP_S = 0.25
_MILLI_G = 9.80665e-3


def pressure_altitude_m(pressure_hpa: float) -> float:
    """Altitude of the ISA standard atmosphere at ``pressure_hpa`` (troposphere)."""
    return 44330.77 * (1.0 - (pressure_hpa / _STANDARD_PRESSURE_HPA) ** 0.190263)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


@dataclasses.dataclass(frozen=True)
class VehicleEstimate:
    valid: bool
    pos_ned: np.ndarray
    vel_ned: np.ndarray
    euler_rad: np.ndarray
    rates_body: np.ndarray
    position_std_m: np.ndarray


@dataclasses.dataclass(frozen=True)
class VehicleTruth:
    pos_ned: np.ndarray
    vel_ned: np.ndarray
    euler_rad: np.ndarray
    rates_body: np.ndarray


class VehicleEstimator:
    """Owns one vehicle's EKF; fed on the link's receive thread, read by the control loop."""

    def __init__(self, link: TelemetryLink, origin: GeoOrigin, noise: EkfNoise | None = None) -> None:
        self._clock = link.clock
        self.pace = VehiclePace()  # the vehicle's IMU clock against mission time
        self._origin = origin
        self._noise = noise
        self._ekf = PositionEkf(noise)
        self._lock = threading.Lock()
        self._euler = np.zeros(3)
        self._rates = np.zeros(3)
        self._have_attitude = False
        self._last_imu_s: float | None = None
        self._truth: VehicleTruth | None = None
        self.scoring = False
        self.malformed = 0  # samples dropped for non-finite or impossible values
        self._squared_errors: list[float] = []
        for kind, handler in (
            ("ATTITUDE", self._on_attitude),
            ("HIGHRES_IMU", self._on_highres_imu),
            ("SCALED_IMU", self._on_scaled_imu),
            ("GPS_RAW_INT", self._on_gps),
            ("SCALED_PRESSURE", self._on_pressure),
            ("SIM_STATE", self._on_sim_state),
        ):
            link.subscribe(kind, handler)

    def reset(self, known_pos_ned: np.ndarray | None = None) -> None:
        """Forget everything (a simulated fleet was reset). With ``known_pos_ned`` (where the vehicle
        was placed) the EKF starts there; otherwise the next GPS fix initialises it."""
        with self._lock:
            self._ekf = PositionEkf(self._noise)
            if known_pos_ned is not None:
                self._ekf.initialise(np.asarray(known_pos_ned, dtype=float))
            self._have_attitude = False
            self._last_imu_s = None
            self._truth = None
            self._squared_errors.clear()

    # -- what the orchestrator reads -----------------------------------------------------------------

    def estimate(self) -> VehicleEstimate:
        with self._lock:
            return VehicleEstimate(
                valid=self._ekf.initialised and self._have_attitude,
                pos_ned=self._ekf.pos_ned,
                vel_ned=self._ekf.vel_ned,
                euler_rad=self._euler.copy(),
                rates_body=self._rates.copy(),
                position_std_m=self._ekf.position_std_m,
            )

    def truth(self) -> VehicleTruth | None:
        with self._lock:
            return self._truth

    def settled(self) -> bool:
        """A valid estimate whose last GPS fixes all passed the innovation gate."""
        with self._lock:
            return self._ekf.initialised and self._have_attitude and self._ekf.accepted_in_a_row >= 5

    @property
    def gps_rejected(self) -> int:
        return self._ekf.rejected

    def horizontal_rmse_m(self) -> float | None:
        """RMSE of the horizontal estimate against SIM_STATE while scoring; None without truth."""
        with self._lock:
            if not self._squared_errors:
                return None
            return math.sqrt(sum(self._squared_errors) / len(self._squared_errors))

    # -- message handlers (receive thread) ----------------------------------------------------------

    def _on_attitude(self, msg: Message) -> None:
        if not _finite(msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed):
            self.malformed += 1
            return
        with self._lock:
            self._euler = np.array([msg.roll, msg.pitch, msg.yaw])
            self._rates = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed])
            self._have_attitude = True

    def _predict(self, time_s: float, specific_force: np.ndarray) -> None:
        if not _finite(time_s, *specific_force):
            self.malformed += 1
            return
        with self._lock:
            self.pace.record(time_s, self._clock.now())
            if self._last_imu_s is not None:
                dt = time_s - self._last_imu_s
                if dt > 0.0:
                    rotation = rotation_body_to_ned(*self._euler)
                    self._ekf.predict(min(dt, _MAX_PREDICT_STEP_S), specific_force, rotation)
            self._last_imu_s = time_s

    def _on_highres_imu(self, msg: Message) -> None:
        self._predict(msg.time_usec * 1e-6, np.array([msg.xacc, msg.yacc, msg.zacc]))

    def _on_scaled_imu(self, msg: Message) -> None:
        accel = np.array([msg.xacc, msg.yacc, msg.zacc]) * _MILLI_G
        self._predict(msg.time_boot_ms * 1e-3, accel)

    def _on_gps(self, msg: Message) -> None:
        if msg.fix_type < 3 or (msg.lat == 0 and msg.lon == 0):  # (0, 0): a receiver with no real fix
            return
        if not (abs(msg.lat) <= 900_000_000 and abs(msg.lon) <= 1_800_000_000):
            self.malformed += 1
            return
        pos = self._origin.to_ned(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
        vel_ne = None
        if msg.vel != 0xFFFF and msg.cog != 0xFFFF:
            speed = msg.vel * 0.01
            course = math.radians(msg.cog * 0.01)
            vel_ne = np.array([speed * math.cos(course), speed * math.sin(course)])
        h_std = getattr(msg, "h_acc", 0) * 1e-3 or None
        v_std = getattr(msg, "v_acc", 0) * 1e-3 or None
        vel_std = getattr(msg, "vel_acc", 0) * 1e-3 or None
        with self._lock:
            self._ekf.update_gps(pos, vel_ne, h_std, v_std, vel_std)

    def _on_pressure(self, msg: Message) -> None:
        if not (_finite(msg.press_abs) and msg.press_abs > 0.0):
            self.malformed += 1
            return
        altitude = pressure_altitude_m(msg.press_abs)
        with self._lock:
            self._ekf.update_baro(altitude)

    def _on_sim_state(self, msg: Message) -> None:
        lat_int, lon_int = getattr(msg, "lat_int", 0), getattr(msg, "lon_int", 0)
        if lat_int or lon_int:
            lat, lon = lat_int * 1e-7, lon_int * 1e-7
        else:
            lat, lon = msg.lat, msg.lon
        if not _finite(lat, lon, msg.alt, msg.vn, msg.ve, msg.vd, msg.roll, msg.pitch, msg.yaw):
            self.malformed += 1
            return
        truth = VehicleTruth(
            pos_ned=self._origin.to_ned(lat, lon, msg.alt),
            vel_ned=np.array([msg.vn, msg.ve, msg.vd]),
            euler_rad=np.array([msg.roll, msg.pitch, msg.yaw]),
            rates_body=np.array([msg.xgyro, msg.ygyro, msg.zgyro]),
        )
        with self._lock:
            self._truth = truth
            if self.scoring and self._ekf.initialised:
                error = self._ekf.pos_ned[:2] - truth.pos_ned[:2]
                self._squared_errors.append(float(error @ error))
