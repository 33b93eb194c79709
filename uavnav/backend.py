"""The ``FleetBackend`` protocol: what the 3D environment needs from a fleet of vehicles.

Two implementations satisfy it structurally, without importing this module:
``fdm.Fleet`` (in-process JSBSim, fast) and the ``gcs`` MAVLink fleet (real sockets, EKF estimates).
So the same environment trains against either (dependency inversion, DESIGN.md).

Frames and units: positions and velocities are local NED in the mission frame (x north, y east,
z down), metres and metres per second; angles in radians; body rates p, q, r in rad/s.
"""

from typing import NamedTuple, Protocol

import numpy as np


class AttitudeSetpoints(NamedTuple):
    """One setpoint per vehicle, each array of shape (N,).

    ``pitch_rad`` follows the aerospace sign: positive is nose up, so a negative pitch flies forward.
    ``climb_rate_m_s`` is positive up; 0 holds the current altitude.
    """

    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    yaw_rate_rad_s: np.ndarray
    climb_rate_m_s: np.ndarray


class FleetState(Protocol):
    """The state of N vehicles at one instant, as the backend sees it (truth or estimate)."""

    @property
    def time_s(self) -> float: ...
    @property
    def pos_ned(self) -> np.ndarray:  # (N, 3) m
        ...
    @property
    def vel_ned(self) -> np.ndarray:  # (N, 3) m/s
        ...
    @property
    def euler_rad(self) -> np.ndarray:  # (N, 3) roll, pitch, yaw
        ...
    @property
    def rates_body(self) -> np.ndarray:  # (N, 3) p, q, r in rad/s
        ...
    @property
    def crashed(self) -> np.ndarray:  # (N,) bool: ground strike, flip, or lost vehicle
        ...


class FleetBackend(Protocol):
    """N vehicles stepped in lockstep, one control period per :meth:`step`."""

    @property
    def num_vehicles(self) -> int: ...

    @property
    def control_period_s(self) -> float:
        """Simulated seconds that one :meth:`step` advances."""
        ...

    def reset(self, spawn_ned: np.ndarray, spawn_yaw_rad: np.ndarray, seed: int) -> FleetState:
        """Place every vehicle on the ground at ``spawn_ned`` (N, 3), facing ``spawn_yaw_rad`` (N,),
        armed and ready to climb; reseed sensors and wind from ``seed``."""
        ...

    def step(self, setpoints: AttitudeSetpoints) -> FleetState:
        """Hold ``setpoints`` for one control period and return the state at its end."""
        ...

    def close(self) -> None: ...
