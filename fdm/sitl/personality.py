"""Autopilot conventions: how an ArduPilot Copter or a PX4 multicopter speaks MAVLink.

A personality owns everything that differs between the two stacks: the mode numbers and how they
travel in HEARTBEAT.custom_mode, which modes take attitude setpoints, what SET_ATTITUDE_TARGET's
thrust means, the magic numbers for forced arming, failure results, parameter names and defaults,
and which failsafe action each parameter value selects. The vehicle logic asks, never branches on
the stack's name.

ArduPilot Copter: custom_mode is the mode number (GUIDED=4, LAND=9, GUIDED_NOGPS=20, ...);
SET_ATTITUDE_TARGET thrust is a climb-rate demand (0.5 holds altitude, 1 climbs at PILOT_SPEED_UP,
0 descends at PILOT_SPEED_DN); a stale attitude target (GUID_TIMEOUT seconds) levels the vehicle
and holds altitude.

PX4: custom_mode carries main mode in byte 2 and sub mode in byte 3 (AUTO=4 with sub modes READY=1,
TAKEOFF=2, LOITER=3, MISSION=4, RTL=5, LAND=6; OFFBOARD=6, ...); OFFBOARD is entered only while a
setpoint stream is alive (>2 Hz); thrust is normalised 0..1; losing the stream for COM_OF_LOSS_T
seconds triggers COM_OBL_RC_ACT.
"""

import abc
import enum
import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink


class Guidance(enum.Enum):
    """What a mode makes the vehicle do, independent of the stack."""

    HOLD = "hold"  # level, hold altitude (idle on the ground)
    TAKEOFF = "takeoff"  # climb to the takeoff altitude, then the personality's post-takeoff mode
    LAND = "land"
    EXTERNAL = "external"  # follow SET_ATTITUDE_TARGET (and NAV_TAKEOFF where allowed)


class FailsafeAction(enum.Enum):
    NONE = "none"
    HOLD = "hold"
    LAND = "land"


class ThrustMeaning(enum.Enum):
    CLIMB_RATE = "climb_rate"  # 0.5 = hold altitude
    NORMALISED = "normalised"  # 0..1 collective thrust


class ArduCopterMode(enum.IntEnum):
    STABILIZE = 0
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9
    BRAKE = 17
    GUIDED_NOGPS = 20


class Px4Mode(enum.Enum):
    """(main mode, sub mode) as PX4 packs them into custom_mode."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    AUTO_READY = (4, 1)
    AUTO_TAKEOFF = (4, 2)
    AUTO_LOITER = (4, 3)
    AUTO_MISSION = (4, 4)
    AUTO_RTL = (4, 5)
    AUTO_LAND = (4, 6)
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (main << 16) | (sub << 24)


Mode = ArduCopterMode | Px4Mode


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float
    param_type: int  # MAV_PARAM_TYPE
    doc: str


_REAL = mavlink.MAV_PARAM_TYPE_REAL32
_INT = mavlink.MAV_PARAM_TYPE_INT32
_BASE_FLAGS = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
_COMMON_CAPS = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
)


class Personality(abc.ABC):
    """Conventions of one autopilot stack; see the module docstring."""

    name: str
    autopilot: int
    initial_mode: Mode
    thrust: ThrustMeaning
    capabilities: int
    force_magic: frozenset[int]
    params: tuple[ParamSpec, ...]
    arm_failed_result: int
    setpoint_needs_stream: bool
    param_bytewise: bool
    heartbeat_loss_timeout_param: str
    setpoint_timeout_param: str
    auto_disarm_delay_param: str
    takeoff_alt_param: str
    takeoff_alt_unit_m: float  # metres per unit of the takeoff altitude parameter
    heartbeat_loss_action_param: str
    arm_text: str
    hold_after_landing: bool  # switch to the hold mode when auto-disarmed after landing
    set_mode_ack_command: int  # the COMMAND_ACK.command that answers a SET_MODE message
    flight_sw_version: int  # AUTOPILOT_VERSION: major << 24 | minor << 16 | patch << 8 | 255 (official)

    @abc.abstractmethod
    def custom_mode(self, mode: Mode) -> int: ...

    @abc.abstractmethod
    def mode_from_custom(self, custom_mode: int) -> Mode | None: ...

    @abc.abstractmethod
    def mode_from_command(self, param2: float, param3: float) -> Mode | None:
        """DO_SET_MODE (param1 = base mode flags, param2/param3 = custom mode parts)."""

    @abc.abstractmethod
    def guidance(self, mode: Mode) -> Guidance: ...

    @abc.abstractmethod
    def armable(self, mode: Mode) -> bool: ...

    @abc.abstractmethod
    def takeoff_mode(self, current: Mode) -> Mode | None:
        """Mode NAV_TAKEOFF switches to, or None when it is refused in ``current``."""

    @abc.abstractmethod
    def after_takeoff_mode(self, current: Mode) -> Mode: ...

    @abc.abstractmethod
    def land_mode(self) -> Mode: ...

    @abc.abstractmethod
    def hold_mode(self) -> Mode: ...

    @abc.abstractmethod
    def takeoff_altitude(self, param7: float, home_alt_m: float, default_m: float) -> float:
        """NAV_TAKEOFF param7 to metres above home."""

    @abc.abstractmethod
    def heartbeat_loss_action(self, value: float) -> FailsafeAction: ...

    @abc.abstractmethod
    def setpoint_loss_action(self, params: dict[str, float]) -> FailsafeAction: ...

    @abc.abstractmethod
    def fence_action(self, params: dict[str, float]) -> FailsafeAction: ...

    @abc.abstractmethod
    def fence_limits(self, params: dict[str, float]) -> tuple[float, float]:
        """(max horizontal distance from home m, max height above home m); inf = no limit."""

    @abc.abstractmethod
    def prearm_text(self, reason: str) -> str: ...

    def base_mode(self, mode: Mode, armed: bool) -> int:
        flags = _BASE_FLAGS
        if self.guidance(mode) is not Guidance.HOLD or mode in (ArduCopterMode.LOITER, Px4Mode.AUTO_LOITER):
            flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if armed:
            flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    @abc.abstractmethod
    def vertical_demand(self, thrust: float, params: dict[str, float]) -> tuple[float | None, float | None]:
        """SET_ATTITUDE_TARGET thrust -> (climb rate m/s positive up, normalised thrust), one None."""


class ArduPilotPersonality(Personality):
    name = "ardupilot"
    autopilot = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    initial_mode = ArduCopterMode.STABILIZE
    thrust = ThrustMeaning.CLIMB_RATE
    capabilities = _COMMON_CAPS
    force_magic = frozenset({2989, 21196})
    arm_failed_result = mavlink.MAV_RESULT_FAILED
    setpoint_needs_stream = False
    param_bytewise = False
    heartbeat_loss_timeout_param = "FS_GCS_TIMEOUT"
    setpoint_timeout_param = "GUID_TIMEOUT"
    auto_disarm_delay_param = "DISARM_DELAY"
    takeoff_alt_param = "PILOT_TKOFF_ALT"
    takeoff_alt_unit_m = 0.01
    heartbeat_loss_action_param = "FS_GCS_ENABLE"
    arm_text = "Arming motors"
    hold_after_landing = False
    set_mode_ack_command = mavlink.MAVLINK_MSG_ID_SET_MODE
    flight_sw_version = (4 << 24) | (5 << 16) | 255  # Copter 4.5.0
    params = (
        ParamSpec("SYSID_THISMAV", 1, _INT, "this vehicle's MAVLink system id (read only here)"),
        ParamSpec("GUID_TIMEOUT", 3.0, _REAL, "s without SET_ATTITUDE_TARGET before levelling and holding"),
        ParamSpec("PILOT_SPEED_UP", 250.0, _REAL, "cm/s climb rate at thrust 1"),
        ParamSpec("PILOT_SPEED_DN", 150.0, _REAL, "cm/s descent rate at thrust 0"),
        ParamSpec("PILOT_TKOFF_ALT", 250.0, _REAL, "cm takeoff altitude when NAV_TAKEOFF gives none"),
        ParamSpec("FS_GCS_ENABLE", 5, _INT, "GCS heartbeat loss: 0 off, 1-5 land (no RTL here)"),
        ParamSpec("FS_GCS_TIMEOUT", 5.0, _REAL, "s without a GCS heartbeat before the failsafe"),
        ParamSpec("FENCE_ENABLE", 1, _INT, "geofence on/off"),
        ParamSpec("FENCE_ACTION", 2, _INT, "0 report, 1/2 land, 4 brake (hold)"),
        ParamSpec("FENCE_RADIUS", 50.0, _REAL, "m circle around home"),
        ParamSpec("FENCE_ALT_MAX", 30.0, _REAL, "m above home"),
        ParamSpec("DISARM_DELAY", 10.0, _REAL, "s on the ground before auto-disarm (0 never)"),
    )

    def custom_mode(self, mode: Mode) -> int:
        assert isinstance(mode, ArduCopterMode)
        return int(mode)

    def mode_from_custom(self, custom_mode: int) -> Mode | None:
        try:
            mode = ArduCopterMode(custom_mode)
        except ValueError:
            return None
        return None if mode in (ArduCopterMode.AUTO, ArduCopterMode.RTL) else mode

    def mode_from_command(self, param2: float, param3: float) -> Mode | None:
        if param2 != param2 or not float(param2).is_integer():
            return None
        return self.mode_from_custom(int(param2))

    def guidance(self, mode: Mode) -> Guidance:
        if mode in (ArduCopterMode.GUIDED, ArduCopterMode.GUIDED_NOGPS):
            return Guidance.EXTERNAL
        if mode is ArduCopterMode.LAND:
            return Guidance.LAND
        return Guidance.HOLD

    def armable(self, mode: Mode) -> bool:
        return mode not in (ArduCopterMode.LAND, ArduCopterMode.RTL, ArduCopterMode.AUTO)

    def takeoff_mode(self, current: Mode) -> Mode | None:
        return current if current is ArduCopterMode.GUIDED or current is ArduCopterMode.GUIDED_NOGPS else None

    def after_takeoff_mode(self, current: Mode) -> Mode:
        return current

    def land_mode(self) -> Mode:
        return ArduCopterMode.LAND

    def hold_mode(self) -> Mode:
        return ArduCopterMode.BRAKE

    def takeoff_altitude(self, param7: float, home_alt_m: float, default_m: float) -> float:
        return param7 if math.isfinite(param7) and param7 > 0 else default_m  # relative to home

    def heartbeat_loss_action(self, value: float) -> FailsafeAction:
        return FailsafeAction.NONE if value <= 0 else FailsafeAction.LAND

    def setpoint_loss_action(self, params: dict[str, float]) -> FailsafeAction:
        return FailsafeAction.NONE  # stale targets level and hold altitude inside GUIDED

    def fence_action(self, params: dict[str, float]) -> FailsafeAction:
        if params["FENCE_ENABLE"] <= 0:
            return FailsafeAction.NONE
        action = int(params["FENCE_ACTION"])
        if action in (1, 2, 3):
            return FailsafeAction.LAND
        return FailsafeAction.HOLD if action == 4 else FailsafeAction.NONE

    def fence_limits(self, params: dict[str, float]) -> tuple[float, float]:
        radius, alt = params["FENCE_RADIUS"], params["FENCE_ALT_MAX"]
        return (radius if radius > 0 else float("inf"), alt if alt > 0 else float("inf"))

    def prearm_text(self, reason: str) -> str:
        return f"PreArm: {reason}"

    def vertical_demand(self, thrust: float, params: dict[str, float]) -> tuple[float | None, float | None]:
        thrust = min(max(thrust, 0.0), 1.0)
        speed = params["PILOT_SPEED_UP"] if thrust >= 0.5 else params["PILOT_SPEED_DN"]
        return (thrust - 0.5) / 0.5 * speed / 100.0, None


class Px4Personality(Personality):
    name = "px4"
    autopilot = mavlink.MAV_AUTOPILOT_PX4
    initial_mode = Px4Mode.AUTO_LOITER
    thrust = ThrustMeaning.NORMALISED
    capabilities = _COMMON_CAPS | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    force_magic = frozenset({21196})
    arm_failed_result = mavlink.MAV_RESULT_DENIED
    setpoint_needs_stream = True
    param_bytewise = True
    heartbeat_loss_timeout_param = "COM_DL_LOSS_T"
    setpoint_timeout_param = "COM_OF_LOSS_T"
    auto_disarm_delay_param = "COM_DISARM_LAND"
    takeoff_alt_param = "MIS_TAKEOFF_ALT"
    takeoff_alt_unit_m = 1.0
    heartbeat_loss_action_param = "NAV_DLL_ACT"
    arm_text = "Armed by external command"
    hold_after_landing = True
    set_mode_ack_command = mavlink.MAV_CMD_DO_SET_MODE
    flight_sw_version = (1 << 24) | (14 << 16) | 255  # PX4 v1.14.0 (a GCS judges features by it)
    params = (
        ParamSpec("MAV_SYS_ID", 1, _INT, "this vehicle's MAVLink system id (read only here)"),
        ParamSpec("COM_OF_LOSS_T", 1.0, _REAL, "s without offboard setpoints before COM_OBL_RC_ACT"),
        ParamSpec("COM_OBL_RC_ACT", 5, _INT, "offboard loss: 0-2/5 hold, 4 land"),
        ParamSpec("NAV_DLL_ACT", 1, _INT, "GCS link loss: 0 off, 1 hold, 2/3 land"),
        ParamSpec("COM_DL_LOSS_T", 10.0, _REAL, "s without a GCS heartbeat before NAV_DLL_ACT"),
        ParamSpec("MIS_TAKEOFF_ALT", 2.5, _REAL, "m takeoff altitude above home"),
        ParamSpec("GF_ACTION", 2, _INT, "geofence breach: 0/1 report, 2 hold, 3/5 land"),
        ParamSpec("GF_MAX_HOR_DIST", 50.0, _REAL, "m from home (0 no limit)"),
        ParamSpec("GF_MAX_VER_DIST", 30.0, _REAL, "m above home (0 no limit)"),
        ParamSpec("COM_DISARM_LAND", 2.0, _REAL, "s on the ground before auto-disarm (0 never)"),
        ParamSpec(
            "MPC_THR_HOVER", 0.5, _REAL, "normalised hover thrust (set from the airframe; informational)"
        ),
    )

    def custom_mode(self, mode: Mode) -> int:
        assert isinstance(mode, Px4Mode)
        return mode.custom_mode

    def mode_from_custom(self, custom_mode: int) -> Mode | None:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return self._lookup(main, sub)

    def mode_from_command(self, param2: float, param3: float) -> Mode | None:
        if param2 != param2 or param3 != param3:
            return None
        return self._lookup(int(param2), int(param3))

    @staticmethod
    def _lookup(main: int, sub: int) -> Mode | None:
        for mode in Px4Mode:
            m, s = mode.value
            if m == main and (s == sub or (m != 4 and sub == 0)):
                return mode
        return None

    def guidance(self, mode: Mode) -> Guidance:
        if mode is Px4Mode.OFFBOARD:
            return Guidance.EXTERNAL
        if mode is Px4Mode.AUTO_TAKEOFF:
            return Guidance.TAKEOFF
        if mode in (Px4Mode.AUTO_LAND, Px4Mode.AUTO_RTL):
            return Guidance.LAND
        return Guidance.HOLD

    def armable(self, mode: Mode) -> bool:
        return mode not in (Px4Mode.AUTO_LAND, Px4Mode.AUTO_RTL, Px4Mode.AUTO_MISSION)

    def takeoff_mode(self, current: Mode) -> Mode | None:
        return Px4Mode.AUTO_TAKEOFF

    def after_takeoff_mode(self, current: Mode) -> Mode:
        return Px4Mode.AUTO_LOITER

    def land_mode(self) -> Mode:
        return Px4Mode.AUTO_LAND

    def hold_mode(self) -> Mode:
        return Px4Mode.AUTO_LOITER

    def takeoff_altitude(self, param7: float, home_alt_m: float, default_m: float) -> float:
        # PX4 reads param7 as altitude above mean sea level; NaN means MIS_TAKEOFF_ALT
        if not math.isfinite(param7):
            return default_m
        return max(param7 - home_alt_m, 0.5)

    def heartbeat_loss_action(self, value: float) -> FailsafeAction:
        action = int(value)
        if action == 1:
            return FailsafeAction.HOLD
        return FailsafeAction.LAND if action in (2, 3) else FailsafeAction.NONE

    def setpoint_loss_action(self, params: dict[str, float]) -> FailsafeAction:
        return FailsafeAction.LAND if int(params["COM_OBL_RC_ACT"]) == 4 else FailsafeAction.HOLD

    def fence_action(self, params: dict[str, float]) -> FailsafeAction:
        action = int(params["GF_ACTION"])
        if action == 2:
            return FailsafeAction.HOLD
        return FailsafeAction.LAND if action in (3, 5) else FailsafeAction.NONE

    def fence_limits(self, params: dict[str, float]) -> tuple[float, float]:
        hor, ver = params["GF_MAX_HOR_DIST"], params["GF_MAX_VER_DIST"]
        return (hor if hor > 0 else float("inf"), ver if ver > 0 else float("inf"))

    def prearm_text(self, reason: str) -> str:
        return f"Arming denied: {reason}"

    def vertical_demand(self, thrust: float, params: dict[str, float]) -> tuple[float | None, float | None]:
        return None, min(max(thrust, 0.0), 1.0)


PERSONALITIES: dict[str, type[Personality]] = {"ardupilot": ArduPilotPersonality, "px4": Px4Personality}
