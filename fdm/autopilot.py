"""The per-vehicle face of the autopilot: modes, arming, and the setpoints it writes into JSBSim.

The control loops themselves (attitude -> body rate -> mixer, altitude and climb rate) run inside
JSBSim's FCS at the physics rate (``fdm/data/systems/uavnav_autopilot.xml``); this object only
chooses what they track. Mode changes that depend on the flight (take-off reached, touch-down)
are made by :meth:`Autopilot.update`, which the fleet calls at the telemetry rate.
"""

import enum
import math
from collections.abc import Iterator, MutableMapping
from importlib import resources
from typing import NamedTuple

import jsbsim
import yaml

from fdm.airframes import Airframe
from fdm.errors import FdmConfigError

_FCS_PARAMS = {
    "max_tilt_rad": "ap/gains/max-tilt-rad",
    "attitude_kp": "ap/gains/attitude-kp",
    "max_rate_rad_s": "ap/gains/max-rate-rps",
    "max_yaw_rate_rad_s": "ap/gains/max-yaw-rate-rps",
    "roll_rate_kp": "ap/gains/roll-rate-kp",
    "roll_rate_ki": "ap/gains/roll-rate-ki",
    "roll_rate_kd": "ap/gains/roll-rate-kd",
    "pitch_rate_kp": "ap/gains/pitch-rate-kp",
    "pitch_rate_ki": "ap/gains/pitch-rate-ki",
    "pitch_rate_kd": "ap/gains/pitch-rate-kd",
    "yaw_rate_kp": "ap/gains/yaw-rate-kp",
    "yaw_rate_ki": "ap/gains/yaw-rate-ki",
    "altitude_kp": "ap/gains/altitude-kp",
    "max_climb_rate_m_s": "ap/gains/max-climb-rate-mps",
    "climb_kp": "ap/gains/climb-kp",
    "climb_ki": "ap/gains/climb-ki",
    "hover_thrust_norm": "ap/airframe/hover-thrust-norm",
}
_PYTHON_PARAMS = ("land_speed_m_s", "takeoff_tolerance_m", "brake_gain_per_s", "brake_max_tilt_rad")
GRAVITY_M_S2 = 9.80665

LANDED_MARGIN_M = 0.03
LANDED_MAX_SPEED_M_S = 0.3
MAX_ARMING_TILT_RAD = 0.5


class Mode(enum.Enum):
    DISARMED = "disarmed"
    IDLE = "idle"  # armed on the ground, motors at idle
    TAKEOFF = "takeoff"
    HOLD = "hold"  # level, holding an altitude
    ATTITUDE = "attitude"  # external attitude + climb-rate or thrust setpoints
    LAND = "land"
    CRASHED = "crashed"


class VerticalMode(enum.IntEnum):
    """Values of the FCS property ``ap/vertical-mode``."""

    THRUST = 0
    CLIMB_RATE = 1
    ALTITUDE = 2


class CommandResult(NamedTuple):
    ok: bool
    reason: str


ArmResult = CommandResult


def default_params() -> dict[str, float]:
    """The shipped gains and limits (``fdm/data/autopilot.yaml``)."""
    text = resources.files("fdm.data").joinpath("autopilot.yaml").read_text(encoding="utf-8")
    values = yaml.safe_load(text)
    known = set(_FCS_PARAMS) | set(_PYTHON_PARAMS)
    unknown = sorted(set(values) - known)
    if unknown:
        raise FdmConfigError(f"fdm/data/autopilot.yaml: unknown key {unknown[0]!r}")
    return {key: float(value) for key, value in values.items()}


class AutopilotParams(MutableMapping[str, float]):
    """Named gains and limits; the values live here and are written through to JSBSim."""

    def __init__(self, fdm: jsbsim.FGFDMExec, values: dict[str, float]) -> None:
        self._fdm = fdm
        self._values: dict[str, float] = {}
        for key, value in values.items():
            self[key] = value

    def attach(self, fdm: jsbsim.FGFDMExec) -> None:
        """Write every value into a new JSBSim instance (after the fleet rebuilt it)."""
        self._fdm = fdm
        for key, value in self._values.items():
            if key in _FCS_PARAMS:
                fdm[_FCS_PARAMS[key]] = value

    def __getitem__(self, key: str) -> float:
        return self._values[key]

    def __setitem__(self, key: str, value: float) -> None:
        if key not in _FCS_PARAMS and key not in _PYTHON_PARAMS:
            raise KeyError(f"unknown autopilot parameter {key!r}")
        self._values[key] = float(value)
        if key in _FCS_PARAMS:
            self._fdm[_FCS_PARAMS[key]] = float(value)

    def __delitem__(self, key: str) -> None:
        raise TypeError("autopilot parameters cannot be deleted")

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)


class Autopilot:
    """Modes and setpoints of one vehicle; see the module docstring for where the loops run."""

    def __init__(self, fdm: jsbsim.FGFDMExec, airframe: Airframe, params: dict[str, float]) -> None:
        self._fdm = fdm
        self._airframe = airframe
        self.params = AutopilotParams(fdm, {**params, "hover_thrust_norm": airframe.hover_thrust_norm})
        self._mode = Mode.DISARMED
        self._landed = True
        self._altitude_m = 0.0
        self._tilt_rad = 0.0
        self._hold_alt_m = 0.0
        self._apply_disarmed()

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def armed(self) -> bool:
        return self._mode not in (Mode.DISARMED, Mode.CRASHED)

    @property
    def landed(self) -> bool:
        return self._landed

    @property
    def crashed(self) -> bool:
        return self._mode is Mode.CRASHED

    # -- commands -------------------------------------------------------------------------------

    def arm(self, force: bool = False) -> CommandResult:
        if self._mode is Mode.CRASHED:
            return CommandResult(False, "vehicle crashed: reset it first")
        if self.armed:
            return CommandResult(True, "already armed")
        if not force and not self._landed:
            return CommandResult(False, "not on the ground (force to arm in the air)")
        if not force and self._tilt_rad > MAX_ARMING_TILT_RAD:
            return CommandResult(False, "not level")
        if self._landed:
            self._enter_idle()
        else:
            self.hold()
        return CommandResult(True, "armed")

    def disarm(self) -> CommandResult:
        if self._mode is Mode.CRASHED:
            return CommandResult(True, "crashed, motors stopped")
        self._mode = Mode.DISARMED
        self._apply_disarmed()
        return CommandResult(True, "disarmed")

    def takeoff(self, alt_m: float) -> CommandResult:
        if not self.armed:
            return CommandResult(False, "not armed")
        if not alt_m > 0:
            return CommandResult(False, f"take-off altitude must be > 0 m, got {alt_m}")
        self._mode = Mode.TAKEOFF
        self._hold_alt_m = float(alt_m)
        self._fly_altitude(self._hold_alt_m)
        return CommandResult(True, "taking off")

    def land(self) -> CommandResult:
        if not self.armed:
            return CommandResult(False, "not armed")
        self._mode = Mode.LAND
        self._write_attitude(0.0, 0.0, 0.0)
        fdm = self._fdm
        fdm["ap/vertical-mode"] = VerticalMode.CLIMB_RATE
        fdm["ap/climb-rate-cmd-mps"] = -self.params["land_speed_m_s"]
        fdm["ap/integrator-reset"] = 0
        return CommandResult(True, "landing")

    def hold(self) -> CommandResult:
        """Level, hold the current altitude (or idle if on the ground)."""
        if not self.armed:
            return CommandResult(False, "not armed")
        if self._landed and self._mode in (Mode.IDLE, Mode.LAND):
            self._enter_idle()
            return CommandResult(True, "on the ground, idle")
        self._mode = Mode.HOLD
        self._hold_alt_m = self._altitude_m
        self._fly_altitude(self._hold_alt_m)
        return CommandResult(True, "holding")

    def set_attitude_target(
        self,
        roll_rad: float,
        pitch_rad: float,
        yaw_rate_rad_s: float,
        *,
        climb_rate_m_s: float | None = None,
        thrust: float | None = None,
    ) -> CommandResult:
        """Track an attitude with a climb rate (m/s, up positive) or a normalised 0..1 collective."""
        if (climb_rate_m_s is None) == (thrust is None):
            raise ValueError("give exactly one of climb_rate_m_s or thrust")
        if not self.armed:
            return CommandResult(False, "not armed")
        self._mode = Mode.ATTITUDE
        fdm = self._fdm
        self._write_attitude(roll_rad, pitch_rad, yaw_rate_rad_s)
        if thrust is None:
            fdm["ap/vertical-mode"] = VerticalMode.CLIMB_RATE
            fdm["ap/climb-rate-cmd-mps"] = float(climb_rate_m_s)  # type: ignore[arg-type]
        else:
            fdm["ap/vertical-mode"] = VerticalMode.THRUST
            fdm["ap/thrust-cmd-norm"] = min(max(float(thrust), 0.0), 1.0)
        fdm["ap/integrator-reset"] = 0
        return CommandResult(True, "attitude target set")

    # -- called by the fleet -------------------------------------------------------------------

    @property
    def brakes(self) -> bool:
        """HOLD and LAND in the air stop the horizontal drift (:meth:`brake`), as ArduPilot's
        BRAKE, LOITER and LAND and PX4's LOITER and LAND hold their position."""
        return self._mode in (Mode.HOLD, Mode.LAND) and not self._landed

    def brake(self, vel_north_m_s: float, vel_east_m_s: float, yaw_rad: float) -> None:
        """Tilt against the ground velocity: a deceleration of ``brake_gain_per_s`` per m/s, within
        ``brake_max_tilt_rad`` (telemetry rate, while :attr:`brakes`)."""
        gain = self.params["brake_gain_per_s"]
        forward = math.cos(yaw_rad) * vel_north_m_s + math.sin(yaw_rad) * vel_east_m_s
        right = -math.sin(yaw_rad) * vel_north_m_s + math.cos(yaw_rad) * vel_east_m_s
        demand = gain * math.hypot(forward, right)
        limit = GRAVITY_M_S2 * math.tan(self.params["brake_max_tilt_rad"])
        scale = gain * (min(demand, limit) / demand if demand > 0.0 else 0.0)
        # decelerating forward takes the nose up (pitch > 0), decelerating to the right a left roll
        self._write_attitude(
            -math.atan2(scale * right, GRAVITY_M_S2), math.atan2(scale * forward, GRAVITY_M_S2), 0.0
        )

    def update(self, altitude_m: float, climb_rate_m_s: float, tilt_rad: float) -> None:
        """Advance the mode machine from the vehicle's state (telemetry rate)."""
        self._altitude_m = altitude_m
        self._tilt_rad = tilt_rad
        self._landed = (
            altitude_m < self._airframe.rest_height_m + LANDED_MARGIN_M
            and abs(climb_rate_m_s) < LANDED_MAX_SPEED_M_S
        )
        if self._mode is Mode.TAKEOFF and altitude_m >= self._hold_alt_m - self.params["takeoff_tolerance_m"]:
            self._mode = Mode.HOLD
        elif self._mode is Mode.LAND and self._landed:
            self.disarm()

    def mark_crashed(self) -> None:
        self._mode = Mode.CRASHED
        self._apply_disarmed()

    def reset(self, fdm: jsbsim.FGFDMExec, armed: bool, airborne_alt_m: float | None) -> None:
        """Fly a freshly built JSBSim instance (the fleet rebuilds them on every reset, which
        costs ~3 ms each and leaves no integrator or filter state from the last episode)."""
        self._fdm = fdm
        self.params.attach(fdm)
        self._write_attitude(0.0, 0.0, 0.0)
        if airborne_alt_m is not None:
            self._landed = False
            self._altitude_m = airborne_alt_m
            self._mode = Mode.HOLD
            self._hold_alt_m = airborne_alt_m
            self._fly_altitude(airborne_alt_m)
            self._fdm["ap/armed"] = 1
        elif armed:
            self._landed = True
            self._enter_idle()
        else:
            self._landed = True
            self._mode = Mode.DISARMED
            self._apply_disarmed()

    # -- property writes ------------------------------------------------------------------------

    def _write_attitude(self, roll_rad: float, pitch_rad: float, yaw_rate_rad_s: float) -> None:
        fdm = self._fdm
        fdm["ap/roll-cmd-rad"] = float(roll_rad)
        fdm["ap/pitch-cmd-rad"] = float(pitch_rad)
        fdm["ap/yaw-rate-cmd-rps"] = float(yaw_rate_rad_s)

    def _fly_altitude(self, alt_m: float) -> None:
        fdm = self._fdm
        self._write_attitude(0.0, 0.0, 0.0)
        fdm["ap/vertical-mode"] = VerticalMode.ALTITUDE
        fdm["ap/alt-target-m"] = alt_m
        fdm["ap/integrator-reset"] = 0

    def _enter_idle(self) -> None:
        self._mode = Mode.IDLE
        fdm = self._fdm
        self._write_attitude(0.0, 0.0, 0.0)
        fdm["ap/vertical-mode"] = VerticalMode.THRUST
        fdm["ap/thrust-cmd-norm"] = 0.0
        fdm["ap/integrator-reset"] = -1
        fdm["ap/armed"] = 1

    def _apply_disarmed(self) -> None:
        fdm = self._fdm
        fdm["ap/armed"] = 0
        fdm["ap/integrator-reset"] = -1
        fdm["ap/vertical-mode"] = VerticalMode.THRUST
        fdm["ap/thrust-cmd-norm"] = 0.0
