"""Telemetry messages built from one vehicle's simulated state.

SITL has no estimator: attitude, position and velocity messages report the simulated truth (with
the sensor models' readings where a message carries raw sensors). SIM_STATE carries the truth
explicitly, as ArduPilot SITL does. Units follow each message's definition (mm, cm/s, cdeg, ...).
"""

import math
import time
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fdm.autopilot import GRAVITY_M_S2
from fdm.sitl.geo import GeoPoint, ned_to_geo

M = mavlink
SEA_LEVEL_PA = 101325.0
SENSORS_PRESENT = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_GEOFENCE
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_PREARM_CHECK
)


@dataclass(frozen=True)
class GpsFix:
    """The latest fix of the vehicle's simulated GPS receiver (``fdm.sensors``), not the truth."""

    time_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned: np.ndarray


@dataclass
class Snapshot:
    """One vehicle at one simulated instant, in the fleet's NED frame (origin = fleet home)."""

    time_s: float
    pos_ned: np.ndarray
    vel_ned: np.ndarray
    euler_rad: np.ndarray  # roll, pitch, yaw
    rates_body: np.ndarray
    accel_body: np.ndarray  # specific force m/s^2 (what an accelerometer reads)
    mag_body: np.ndarray  # gauss
    pressure_pa: float
    temperature_c: float
    gps_fix: bool
    landed: bool
    armed: bool
    crashed: bool
    sensors_ok: bool
    gps: GpsFix  # what the GPS receiver reports: noisy, sampled at its own rate, late


@dataclass
class Battery:
    """A synthetic 4S pack: constant current while armed, linear voltage with charge."""

    capacity_mah: float = 5000.0
    armed_current_a: float = 15.0
    consumed_mah: float = 0.0

    def update(self, dt_s: float, armed: bool) -> None:
        if armed:
            self.consumed_mah += self.armed_current_a * dt_s / 3.6

    @property
    def remaining(self) -> float:
        return max(0.0, 1.0 - self.consumed_mah / self.capacity_mah)

    @property
    def voltage_v(self) -> float:
        return 14.0 + 2.8 * self.remaining

    def current_a(self, armed: bool) -> float:
        return self.armed_current_a if armed else 0.3


def quaternion(euler: np.ndarray) -> tuple[float, float, float, float]:
    """(w, x, y, z) for aerospace roll-pitch-yaw (ZYX) Euler angles."""
    cr, sr = math.cos(euler[0] / 2), math.sin(euler[0] / 2)
    cp, sp = math.cos(euler[1] / 2), math.sin(euler[1] / 2)
    cy, sy = math.cos(euler[2] / 2), math.sin(euler[2] / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_from_quaternion(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    w, x, y, z = q
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if norm < 1e-9:
        return 0.0, 0.0, 0.0
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class TelemetryBuilder:
    """Builds every streamed message for one vehicle; the link picks which ones are due."""

    def __init__(self, codec: mavlink.MAVLink, fleet_home: GeoPoint, vehicle_home_ned: np.ndarray) -> None:
        self.codec = codec
        self.fleet_home = fleet_home
        self.home_ned = np.asarray(vehicle_home_ned, dtype=float)
        self.home = ned_to_geo(fleet_home, *self.home_ned)
        self.battery = Battery()
        self.target_q: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
        self.target_rates = (0.0, 0.0, 0.0)
        self.target_thrust = 0.0
        self.target_mask = 0
        self.builders = {
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            M.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self.attitude_quaternion,
            M.MAVLINK_MSG_ID_ATTITUDE_TARGET: self.attitude_target,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_HIGHRES_IMU: self.highres_imu,
            M.MAVLINK_MSG_ID_SCALED_IMU: self.scaled_imu,
            M.MAVLINK_MSG_ID_SCALED_PRESSURE: self.scaled_pressure,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            M.MAVLINK_MSG_ID_SIM_STATE: self.sim_state,
        }

    def move_home(self, vehicle_home_ned: np.ndarray) -> None:
        """A new home (the origin of LOCAL_POSITION_NED), e.g. the spawn point of a lockstep reset."""
        self.home_ned = np.asarray(vehicle_home_ned, dtype=float)
        self.home = ned_to_geo(self.fleet_home, *self.home_ned)

    @staticmethod
    def _ms(s: Snapshot) -> int:
        return int(s.time_s * 1000) & 0xFFFFFFFF

    def sys_status(self, s: Snapshot, prearm_ok: bool = True) -> mavlink.MAVLink_message:
        health = SENSORS_PRESENT
        if not s.sensors_ok:
            health &= ~(
                M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_AHRS
            )
        if not s.gps_fix:
            health &= ~M.MAV_SYS_STATUS_SENSOR_GPS
        if not prearm_ok:
            health &= ~M.MAV_SYS_STATUS_PREARM_CHECK
        b = self.battery
        return self.codec.sys_status_encode(
            SENSORS_PRESENT, SENSORS_PRESENT, health, 100,
            int(b.voltage_v * 1000), int(b.current_a(s.armed) * 100), int(b.remaining * 100),
            0, 0, 0, 0, 0, 0,
        )  # fmt: skip

    def system_time(self, s: Snapshot) -> mavlink.MAVLink_message:
        return self.codec.system_time_encode(int(time.time() * 1e6), self._ms(s))

    def attitude(self, s: Snapshot) -> mavlink.MAVLink_message:
        e, w = s.euler_rad, s.rates_body
        return self.codec.attitude_encode(self._ms(s), e[0], e[1], e[2], w[0], w[1], w[2])

    def attitude_quaternion(self, s: Snapshot) -> mavlink.MAVLink_message:
        q, w = quaternion(s.euler_rad), s.rates_body
        return self.codec.attitude_quaternion_encode(self._ms(s), *q, w[0], w[1], w[2])

    def attitude_target(self, s: Snapshot) -> mavlink.MAVLink_message:
        return self.codec.attitude_target_encode(
            self._ms(s), self.target_mask, self.target_q, *self.target_rates, self.target_thrust
        )

    def local_position_ned(self, s: Snapshot) -> mavlink.MAVLink_message:
        p = s.pos_ned - self.home_ned  # each vehicle's own origin is its home, like a real EKF
        v = s.vel_ned
        return self.codec.local_position_ned_encode(self._ms(s), p[0], p[1], p[2], v[0], v[1], v[2])

    def _geo(self, s: Snapshot) -> GeoPoint:
        return ned_to_geo(self.fleet_home, *s.pos_ned)

    def global_position_int(self, s: Snapshot) -> mavlink.MAVLink_message:
        g = self._geo(s)
        v = s.vel_ned * 100
        hdg = int(math.degrees(s.euler_rad[2]) % 360.0 * 100)
        return self.codec.global_position_int_encode(
            self._ms(s), _int32(g.lat_deg * 1e7), _int32(g.lon_deg * 1e7), _int32(g.alt_m * 1000),
            _int32((g.alt_m - self.home.alt_m) * 1000), _int16(v[0]), _int16(v[1]), _int16(v[2]), hdg,
        )  # fmt: skip

    def gps_raw_int(self, s: Snapshot) -> mavlink.MAVLink_message:
        g = s.gps
        v = g.vel_ned
        speed = math.hypot(v[0], v[1])
        cog = int(math.degrees(math.atan2(v[1], v[0])) % 360.0 * 100) if speed > 0.2 else 65535
        fix = M.GPS_FIX_TYPE_3D_FIX if s.gps_fix else M.GPS_FIX_TYPE_NO_FIX
        return self.codec.gps_raw_int_encode(
            int(g.time_s * 1e6), fix, _int32(g.lat_deg * 1e7), _int32(g.lon_deg * 1e7),
            _int32(g.alt_m * 1000), 70, 120, _saturate(speed * 100, 0, 65534), cog, 14 if s.gps_fix else 0,
        )  # fmt: skip

    def home_position(self, s: Snapshot) -> mavlink.MAVLink_message:
        h = self.home
        return self.codec.home_position_encode(
            round(h.lat_deg * 1e7), round(h.lon_deg * 1e7), round(h.alt_m * 1000),
            0.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, int(s.time_s * 1e6),
        )  # fmt: skip

    def highres_imu(self, s: Snapshot) -> mavlink.MAVLink_message:
        a, w, m = s.accel_body, s.rates_body, s.mag_body
        alt = self.fleet_home.alt_m - s.pos_ned[2]
        return self.codec.highres_imu_encode(
            int(s.time_s * 1e6), a[0], a[1], a[2], w[0], w[1], w[2], m[0], m[1], m[2],
            s.pressure_pa / 100.0, 0.0, alt, s.temperature_c, 0x1FFF,
        )  # fmt: skip

    def scaled_imu(self, s: Snapshot) -> mavlink.MAVLink_message:
        a = np.clip(s.accel_body / GRAVITY_M_S2 * 1000, -32768, 32767).astype(int)
        w = np.clip(s.rates_body * 1000, -32768, 32767).astype(int)
        m = np.clip(s.mag_body * 1000, -32768, 32767).astype(int)
        return self.codec.scaled_imu_encode(
            self._ms(s), *a.tolist(), *w.tolist(), *m.tolist(), int(s.temperature_c * 100)
        )

    def scaled_pressure(self, s: Snapshot) -> mavlink.MAVLink_message:
        return self.codec.scaled_pressure_encode(
            self._ms(s), s.pressure_pa / 100.0, 0.0, int(s.temperature_c * 100)
        )

    def extended_sys_state(self, s: Snapshot, landed_state: int | None = None) -> mavlink.MAVLink_message:
        if landed_state is None:
            landed_state = M.MAV_LANDED_STATE_ON_GROUND if s.landed else M.MAV_LANDED_STATE_IN_AIR
        return self.codec.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, landed_state)

    def battery_status(self, s: Snapshot) -> mavlink.MAVLink_message:
        b = self.battery
        cell_mv = int(b.voltage_v / 4 * 1000)
        voltages = [cell_mv] * 4 + [65535] * 6
        return self.codec.battery_status_encode(
            0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 2500, voltages,
            int(b.current_a(s.armed) * 100), int(b.consumed_mah), -1, int(b.remaining * 100),
        )  # fmt: skip

    def sim_state(self, s: Snapshot) -> mavlink.MAVLink_message:
        q, e, a, w, v = quaternion(s.euler_rad), s.euler_rad, s.accel_body, s.rates_body, s.vel_ned
        g = self._geo(s)
        return self.codec.sim_state_encode(
            *q, e[0], e[1], e[2], a[0], a[1], a[2], w[0], w[1], w[2], g.lat_deg, g.lon_deg, g.alt_m,
            0.0, 0.0, v[0], v[1], v[2], _int32(g.lat_deg * 1e7), _int32(g.lon_deg * 1e7),
        )  # fmt: skip

    def set_target(
        self,
        q: tuple[float, float, float, float],
        rates: tuple[float, float, float],
        thrust: float,
        mask: int,
    ) -> None:
        self.target_q, self.target_rates, self.target_thrust, self.target_mask = q, rates, thrust, mask


def _saturate(value: float, low: int, high: int) -> int:
    """``value`` rounded into a field's integer range (a vehicle gone out of the field's range
    reports the limit); NaN still raises ValueError, and the link drops that message."""
    return round(min(max(value, low), high))


def _int32(value: float) -> int:
    return _saturate(value, -(2**31), 2**31 - 1)


def _int16(value: float) -> int:
    return _saturate(value, -(2**15), 2**15 - 1)
