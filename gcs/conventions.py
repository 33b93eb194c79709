"""Autopilot conventions, picked from the vehicle's HEARTBEAT (autopilot field).

What differs between ArduPilot Copter and PX4 for an attitude-commanding GCS:
- the mode that takes SET_ATTITUDE_TARGET (ArduPilot GUIDED_NOGPS = 20; PX4 OFFBOARD = main mode 6
  in byte 2 of custom_mode), how DO_SET_MODE encodes it, and the land / hold modes;
- what SET_ATTITUDE_TARGET.thrust means: ArduPilot reads it as a climb-rate demand (0.5 holds
  altitude, 1 climbs at PILOT_SPEED_UP, 0 descends at PILOT_SPEED_DN); PX4 as normalised collective
  thrust, which the GCS must close an altitude loop around;
- PX4 enters OFFBOARD only while a setpoint stream is alive (> 2 Hz for more than a second), so the
  GCS streams setpoints before it asks for the mode.
Both time out stale setpoints (GUID_TIMEOUT, COM_OF_LOSS_T); the control rate is chosen well inside.
"""

import dataclasses
import enum
import math

from gcs.link import mavlink


class Autopilot(enum.Enum):
    ARDUPILOT = "ardupilot"
    PX4 = "px4"


class UnsupportedAutopilot(Exception):
    pass


@dataclasses.dataclass(frozen=True)
class ModeRequest:
    """DO_SET_MODE parameters 1..3 and the custom_mode the HEARTBEAT shows once it took effect."""

    name: str
    params: tuple[float, float, float]
    custom_mode: int


def _ardupilot_mode(name: str, number: int) -> ModeRequest:
    return ModeRequest(name, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number, 0), number)


def _px4_mode(name: str, main: int, sub: int) -> ModeRequest:
    return ModeRequest(
        name, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub), (main << 16) | (sub << 24)
    )


class Conventions:
    """Base of the two stacks' conventions; see the module docstring."""

    autopilot: Autopilot
    attitude_mode: ModeRequest
    land_mode: ModeRequest
    hold_mode: ModeRequest
    needs_setpoint_prestream: bool
    prestream_s: float = 0.0

    def thrust(self, climb_rate_m_s: float, est_climb_rate_m_s: float, tilt_rad: float, dt_s: float) -> float:
        raise NotImplementedError

    def idle_thrust(self) -> float:
        """The thrust of setpoints streamed on the ground before arming: no climb demand."""
        raise NotImplementedError

    def in_mode(self, heartbeat_custom_mode: int, mode: ModeRequest) -> bool:
        return heartbeat_custom_mode == mode.custom_mode


class ArduPilotConventions(Conventions):
    autopilot = Autopilot.ARDUPILOT
    attitude_mode = _ardupilot_mode("GUIDED_NOGPS", 20)
    land_mode = _ardupilot_mode("LAND", 9)
    hold_mode = _ardupilot_mode("BRAKE", 17)
    needs_setpoint_prestream = False

    def __init__(self, speed_up_m_s: float = 2.5, speed_down_m_s: float = 1.5) -> None:
        self.speed_up_m_s = speed_up_m_s
        self.speed_down_m_s = speed_down_m_s

    def thrust(self, climb_rate_m_s: float, est_climb_rate_m_s: float, tilt_rad: float, dt_s: float) -> float:
        """Climb-rate thrust: the vehicle's own altitude controller does the rest."""
        speed = self.speed_up_m_s if climb_rate_m_s >= 0 else self.speed_down_m_s
        return min(max(0.5 + 0.5 * climb_rate_m_s / speed, 0.0), 1.0)

    def idle_thrust(self) -> float:
        return 0.5


class Px4Conventions(Conventions):
    """Normalised thrust from a PI loop on vertical speed around the hover thrust, tilt-compensated."""

    autopilot = Autopilot.PX4
    attitude_mode = _px4_mode("OFFBOARD", 6, 0)
    land_mode = _px4_mode("AUTO.LAND", 4, 6)
    hold_mode = _px4_mode("AUTO.LOITER", 4, 3)
    needs_setpoint_prestream = True
    prestream_s = 1.5

    def __init__(self, hover_thrust: float = 0.5, kp: float = 0.1, ki: float = 0.05) -> None:
        """``kp`` (thrust per m/s of climb-rate error) ~ 2/s of vertical-speed bandwidth at a hover
        thrust of 0.5 (thrust / acceleration = hover / g): with the contract's 1.5/s altitude gain
        that is a damping ratio near 0.6, and it stays stable with 0.3 s of link delay and control
        period, where a stiffer loop oscillated."""
        self.hover_thrust = hover_thrust
        self.kp = kp
        self.ki = ki
        self._integral = 0.0

    def thrust(self, climb_rate_m_s: float, est_climb_rate_m_s: float, tilt_rad: float, dt_s: float) -> float:
        error = climb_rate_m_s - est_climb_rate_m_s
        self._integral = min(max(self._integral + self.ki * error * dt_s, -0.3), 0.3)
        vertical = self.hover_thrust + self.kp * error + self._integral
        return min(max(vertical / max(math.cos(tilt_rad), 0.5), 0.05), 1.0)

    def idle_thrust(self) -> float:
        return 0.0


def conventions_for(heartbeat_autopilot: int) -> Conventions:
    """The conventions for a HEARTBEAT.autopilot value, or UnsupportedAutopilot."""
    if heartbeat_autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ArduPilotConventions()
    if heartbeat_autopilot == mavlink.MAV_AUTOPILOT_PX4:
        return Px4Conventions()
    raise UnsupportedAutopilot(f"autopilot type {heartbeat_autopilot} (expected ArduPilot or PX4)")
