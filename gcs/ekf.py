"""Position/velocity EKF per vehicle, in the mission NED frame (filterpy).

State x = [p_ned (3), v_ned (3), accelerometer bias in body axes (3), barometer offset (1)].
Prediction integrates the IMU's specific force rotated into NED by the vehicle's own attitude
estimate (the ATTITUDE message): a = R_nb (f - b) + g. The transition is linear in x for a given
attitude, with the attitude-dependent Jacobian in F, so filterpy's EKF propagates P exactly.
Updates: GPS position (and horizontal GPS velocity), barometric altitude. The barometer's offset is
referenced on its first reading after the filter starts (offset = baro altitude + down, with the
height's uncertainty), so the order in which the first fix and the first pressure arrive does not
matter. Each update is gated on
its innovation's squared Mahalanobis distance against a chi-square bound, so a GPS outlier is
rejected instead of dragging the estimate; a long run of rejections re-initialises the position
from GPS (the filter, not the sensor, was wrong).
"""

import dataclasses

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

GRAVITY_M_S2 = 9.80665
STATE_DIM = 10
_P, _V, _B, _BARO = slice(0, 3), slice(3, 6), slice(6, 9), 9

# 99.9 % quantiles of the chi-square distribution, by degrees of freedom
CHI2_999 = {1: 10.83, 2: 13.82, 3: 16.27}


@dataclasses.dataclass(frozen=True)
class EkfNoise:
    """Standard deviations (SI units) of the process and of the measurements by default."""

    accel_m_s2: float = 0.35
    accel_bias_walk_m_s2_per_sqrt_s: float = 0.01
    baro_offset_walk_m_per_sqrt_s: float = 0.02
    gps_horizontal_m: float = 0.3
    gps_vertical_m: float = 0.6
    gps_velocity_m_s: float = 0.15
    baro_m: float = 0.15
    reinit_after_rejections: int = 15
    gps_latency_s: float = 0.0  # age of a fix when it arrives; fused as p(t - L) ~ p(t) - L v(t)


def rotation_body_to_ned(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R_nb (3, 3) for ZYX Euler angles in radians."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


class PositionEkf:
    """The filter for one vehicle. Not thread-safe: the owner serialises calls."""

    def __init__(self, noise: EkfNoise | None = None) -> None:
        self.noise = noise or EkfNoise()
        self._ekf = ExtendedKalmanFilter(dim_x=STATE_DIM, dim_z=3)
        self._ekf.x = np.zeros(STATE_DIM)  # a flat state vector throughout (filterpy defaults to a column)
        self.initialised = False
        self.accepted = 0
        self.rejected = 0
        self._rejections_in_a_row = 0
        self.accepted_in_a_row = 0
        self.baro_referenced = False

    @property
    def pos_ned(self) -> np.ndarray:
        return self._ekf.x[_P].copy()

    @property
    def vel_ned(self) -> np.ndarray:
        return self._ekf.x[_V].copy()

    @property
    def position_std_m(self) -> np.ndarray:
        return np.sqrt(np.diag(self._ekf.P)[_P])

    def initialise(self, pos_ned: np.ndarray, baro_alt_m: float | None = None) -> None:
        """Start at ``pos_ned``; with ``baro_alt_m`` the barometer is referenced at once, otherwise on
        its next reading."""
        x = np.zeros(STATE_DIM)
        x[_P] = pos_ned
        n = self.noise
        self._ekf.x = x
        self._ekf.P = np.diag(
            [n.gps_horizontal_m**2] * 2 + [n.gps_vertical_m**2] + [0.5**2] * 3 + [0.2**2] * 3 + [0.0]
        )
        self.initialised = True
        self._rejections_in_a_row = 0
        self.accepted_in_a_row = 0
        self.baro_referenced = False
        if baro_alt_m is not None:
            self._reference_baro(baro_alt_m, n.baro_m)

    def _reference_baro(self, baro_alt_m: float, std_m: float) -> None:
        """offset = baro altitude + down: its error is the height estimate's plus the reading's."""
        x, P = self._ekf.x, self._ekf.P
        x[_BARO] = baro_alt_m + x[2]
        P[_BARO, :] = P[2, :]
        P[:, _BARO] = P[:, 2]
        P[_BARO, _BARO] = P[2, 2] + std_m**2
        self.baro_referenced = True

    def predict(self, dt_s: float, specific_force_body: np.ndarray | None, rotation_nb: np.ndarray) -> None:
        """Advance by ``dt_s`` with the accelerometer's specific force (m/s², body axes), or with
        constant velocity when there is no IMU sample."""
        if not self.initialised or dt_s <= 0.0:
            return
        n = self.noise
        eye = np.eye(3)
        F = np.eye(STATE_DIM)
        F[_P, _V] = dt_s * eye
        B = np.zeros((STATE_DIM, 3))
        B[_P] = 0.5 * dt_s**2 * eye
        B[_V] = dt_s * eye
        if specific_force_body is not None:
            F[_P, _B] = -0.5 * dt_s**2 * rotation_nb
            F[_V, _B] = -dt_s * rotation_nb
            u = rotation_nb @ specific_force_body + np.array([0.0, 0.0, GRAVITY_M_S2])
        else:
            u = np.zeros(3)
        G = np.vstack([0.5 * dt_s**2 * eye, dt_s * eye])
        Q = np.zeros((STATE_DIM, STATE_DIM))
        Q[:6, :6] = G @ G.T * n.accel_m_s2**2
        Q[_B, _B] = eye * n.accel_bias_walk_m_s2_per_sqrt_s**2 * dt_s
        Q[_BARO, _BARO] = n.baro_offset_walk_m_per_sqrt_s**2 * dt_s
        self._ekf.F = F
        self._ekf.B = B
        self._ekf.Q = Q
        self._ekf.predict(u)

    def update_gps(
        self,
        pos_ned: np.ndarray,
        vel_ne: np.ndarray | None = None,
        horizontal_std_m: float | None = None,
        vertical_std_m: float | None = None,
        velocity_std_m_s: float | None = None,
    ) -> bool:
        """Fuse a GPS fix; returns False when the innovation gate rejected it."""
        if not self.initialised:
            self.initialise(pos_ned)
            return True
        n = self.noise
        h_std = horizontal_std_m or n.gps_horizontal_m
        v_std = vertical_std_m or n.gps_vertical_m
        H = np.zeros((3, STATE_DIM))
        H[:, _P] = np.eye(3)
        H[:, _V] = -n.gps_latency_s * np.eye(3)
        accepted = self._gated_update(pos_ned, H, np.diag([h_std**2, h_std**2, v_std**2]))
        if not accepted and self._rejections_in_a_row >= n.reinit_after_rejections:
            self.initialise(pos_ned, baro_alt_m=None)
            return False
        if accepted and vel_ne is not None:
            Hv = np.zeros((2, STATE_DIM))
            Hv[0, 3] = Hv[1, 4] = 1.0
            s = velocity_std_m_s or n.gps_velocity_m_s
            self._gated_update(np.asarray(vel_ne, dtype=float), Hv, np.eye(2) * s**2)
        return accepted

    def update_baro(self, baro_alt_m: float, std_m: float | None = None) -> bool:
        """Fuse a barometric altitude (metres, any datum: the offset is a state). The first reading
        after the filter starts references the offset instead."""
        if not self.initialised:
            return False
        s = std_m or self.noise.baro_m
        if not self.baro_referenced:
            self._reference_baro(baro_alt_m, s)
            return True
        H = np.zeros((1, STATE_DIM))
        H[0, 2] = -1.0
        H[0, _BARO] = 1.0
        return self._gated_update(np.array([baro_alt_m]), H, np.array([[s**2]]), counted=False)

    def _gated_update(self, z: np.ndarray, H: np.ndarray, R: np.ndarray, counted: bool = True) -> bool:
        ekf = self._ekf
        innovation = z - H @ ekf.x
        S = H @ ekf.P @ H.T + R
        distance2 = float(innovation @ np.linalg.solve(S, innovation))
        if distance2 > CHI2_999[len(z)]:
            if counted:
                self.rejected += 1
                self._rejections_in_a_row += 1
                self.accepted_in_a_row = 0
            return False
        ekf.update(z, HJacobian=lambda _x: H, Hx=lambda x: H @ x, R=R)
        if counted:
            self.accepted += 1
            self.accepted_in_a_row += 1
            self._rejections_in_a_row = 0
        return True
