"""One vehicle's flight logic above the attitude autopilot: modes, arming, setpoints, failsafes.

This is the part of ArduPilot or PX4 that a SITL client actually exercises, reduced to what an
attitude-controlled quadcopter needs. It knows nothing about sockets: the MAVLink link calls it
with decoded requests and simulated time, and it drives ``fdm.Fleet``'s per-vehicle autopilot
(``arm``/``disarm``/``takeoff``/``land``/``hold``/``set_attitude_target``). Every outcome that a
person should see is queued as a status text.

Setpoint timing (seconds of simulated time):
- ArduPilot GUIDED/GUIDED_NOGPS: a target older than GUID_TIMEOUT is replaced by level attitude,
  zero yaw rate and zero climb rate (the vehicle holds altitude and stays in the mode).
- PX4 OFFBOARD: entered only when setpoints arrived within the last 0.5 s (a >2 Hz stream);
  none for COM_OF_LOSS_T switches to the COM_OBL_RC_ACT mode (hold by default, or land).
GCS heartbeat loss (only once a GCS heartbeat was heard) and geofence breaches select hold or land
through the personality's parameters. After landing, the vehicle disarms after the personality's
auto-disarm delay.
"""

import math
from collections import deque
from dataclasses import dataclass
from typing import Protocol

from fdm.sitl.personality import FailsafeAction, Guidance, Mode, Personality

STREAM_WINDOW_S = 0.5
YAW_TRACK_GAIN = 2.0  # 1/s: yaw-angle targets become yaw-rate demands
MAX_YAW_RATE = math.radians(90.0)
TAKEOFF_TOLERANCE_M = 0.1
FENCE_BREACH = "Geofence breached"


class Autopilot(Protocol):
    """What this module needs from ``fdm.Fleet.vehicles[i].autopilot``."""

    @property
    def armed(self) -> bool: ...
    @property
    def landed(self) -> bool: ...
    def arm(self, force: bool = False): ...  # -> ArmResult(ok, reason)
    def disarm(self) -> None: ...
    def takeoff(self, alt_m: float) -> None: ...
    def land(self) -> None: ...
    def hold(self) -> None: ...
    def set_attitude_target(
        self,
        roll_rad: float,
        pitch_rad: float,
        yaw_rate_rad_s: float,
        *,
        climb_rate_m_s: float | None = None,
        thrust: float | None = None,
    ) -> None: ...


@dataclass
class AttitudeSetpoint:
    roll_rad: float
    pitch_rad: float
    yaw_rad: float | None  # absolute yaw target, or None when yaw_rate is given
    yaw_rate_rad_s: float
    climb_rate_m_s: float | None
    thrust: float | None
    received_s: float


@dataclass(frozen=True)
class VehicleView:
    """The vehicle as the flight logic sees it at one instant (truth; SITL has no estimator)."""

    time_s: float
    height_m: float  # above this vehicle's home, positive up
    horizontal_from_home_m: float
    yaw_rad: float
    sensors_ok: bool
    crashed: bool


class FlightLogic:
    def __init__(
        self, personality: Personality, autopilot: Autopilot, params: dict[str, float], home_height_m: float
    ) -> None:
        """``home_height_m``: the autopilot's altitude reading at home (its CG height at rest)."""
        self.personality = personality
        self._home_height_m = home_height_m
        self.autopilot = autopilot
        self.params = params
        self.mode: Mode = personality.initial_mode
        self.setpoint: AttitudeSetpoint | None = None
        self._setpoint_times: deque[float] = deque(maxlen=8)
        self.takeoff_target_m: float | None = None
        self.last_gcs_heartbeat_s: float | None = None
        self.statustext: deque[tuple[int, str]] = deque(maxlen=32)
        self.failsafe: str | None = None
        self._ground_since_s: float | None = None
        self._was_airborne = False
        self._view: VehicleView | None = None

    def restart(self) -> None:
        """Forget the last flight after a lockstep reset put the vehicle back on the ground (mode kept)."""
        self.setpoint = None
        self._setpoint_times.clear()
        self.takeoff_target_m = None
        self.last_gcs_heartbeat_s = None
        self.failsafe = None
        self._ground_since_s = None
        self._was_airborne = False
        self._view = None

    # ---- requests from the link; each returns (accepted, reason) ------------------------------

    def request_arm(self, force: bool) -> tuple[bool, str]:
        if self.autopilot.armed:
            return True, ""
        reason = self.prearm_failure()
        if reason and not force:
            self._text(2, self.personality.prearm_text(reason))
            return False, reason
        result = self.autopilot.arm(force=force)
        if not result.ok:
            self._text(2, self.personality.prearm_text(result.reason))
            return False, result.reason
        self._ground_since_s = self._now()
        self._was_airborne = False
        self.failsafe = None
        self._text(6, self.personality.arm_text)
        return True, ""

    def request_disarm(self, force: bool) -> tuple[bool, str]:
        if not self.autopilot.armed:
            return True, ""
        if not self.autopilot.landed and not force:
            self._text(4, "Disarm refused: vehicle is flying")
            return False, "flying"
        self.autopilot.disarm()
        self.takeoff_target_m = None
        self._text(6, "Disarming motors")
        return True, ""

    def request_mode(self, mode: Mode) -> tuple[bool, str]:
        if mode == self.mode:
            return True, ""
        guidance = self.personality.guidance(mode)
        if (
            guidance is Guidance.EXTERNAL
            and self.personality.setpoint_needs_stream
            and not self._stream_alive()
        ):
            self._text(4, "Offboard rejected: no setpoint stream")
            return False, "no setpoint stream"
        if guidance is Guidance.TAKEOFF:
            ok, reason = self._start_takeoff(self._default_takeoff_alt(), mode)
            return ok, reason
        self._enter(mode)
        return True, ""

    def request_takeoff(self, param7: float, home_alt_m: float) -> tuple[bool, str]:
        target_mode = self.personality.takeoff_mode(self.mode)
        if target_mode is None:
            self._text(4, f"Takeoff refused in {self.mode.name}")
            return False, "mode"
        alt = self.personality.takeoff_altitude(param7, home_alt_m, self._default_takeoff_alt())
        return self._start_takeoff(alt, target_mode)

    def request_land(self) -> tuple[bool, str]:
        self._enter(self.personality.land_mode())
        return True, ""

    def accept_setpoint(self, setpoint: AttitudeSetpoint) -> None:
        """Store an attitude setpoint; it only acts in a mode that takes external setpoints."""
        self.setpoint = setpoint
        self._setpoint_times.append(setpoint.received_s)
        if self.personality.guidance(self.mode) is Guidance.EXTERNAL:
            self.takeoff_target_m = None  # a new target overrides a guided takeoff (ArduPilot)

    def target_timed_out(self, now_s: float) -> bool:
        """True while an ArduPilot-style guided mode flies level because its target went stale."""
        if self.personality.setpoint_needs_stream or self.setpoint is None or not self.autopilot.armed:
            return False
        if self.personality.guidance(self.mode) is not Guidance.EXTERNAL or self.takeoff_target_m is not None:
            return False
        return now_s - self.setpoint.received_s > self.params[self.personality.setpoint_timeout_param]

    def gcs_heartbeat(self, now_s: float) -> None:
        self.last_gcs_heartbeat_s = now_s

    # ---- periodic update -------------------------------------------------------------------

    def update(self, view: VehicleView) -> None:
        self._view = view
        if not self.autopilot.armed:
            if self.personality.guidance(self.mode) is Guidance.LAND and self.personality.hold_after_landing:
                self.mode = self.personality.hold_mode()
            self.takeoff_target_m = None
            return
        landed = self.autopilot.landed
        if not landed:
            self._was_airborne = True
        self._check_failsafes(view)
        guidance = self.personality.guidance(self.mode)
        if self.takeoff_target_m is not None:
            if view.height_m >= self.takeoff_target_m - TAKEOFF_TOLERANCE_M:
                # the autopilot goes on to hold the target altitude by itself
                self.takeoff_target_m = None
                self.mode = self.personality.after_takeoff_mode(self.mode)
                self._text(6, "Takeoff complete")
        elif guidance is Guidance.EXTERNAL:
            self._fly_setpoint(view)
        self._auto_disarm(view, landed)

    # ---- internals -------------------------------------------------------------------------

    def _fly_setpoint(self, view: VehicleView) -> None:
        sp = self.setpoint
        timeout = self.params[self.personality.setpoint_timeout_param]
        fresh = sp is not None and view.time_s - sp.received_s <= timeout
        if not fresh:
            if self.personality.setpoint_needs_stream:
                return  # PX4: handled as an offboard-loss failsafe
            self.autopilot.set_attitude_target(0.0, 0.0, 0.0, climb_rate_m_s=0.0)
            return
        assert sp is not None
        yaw_rate = sp.yaw_rate_rad_s
        if sp.yaw_rad is not None:
            err = math.remainder(sp.yaw_rad - view.yaw_rad, math.tau)
            yaw_rate = max(-MAX_YAW_RATE, min(MAX_YAW_RATE, YAW_TRACK_GAIN * err))
        if self.autopilot.landed and (sp.climb_rate_m_s or 0.0) <= 0.0 and (sp.thrust or 0.0) < 0.3:
            return  # on the ground with no climb demand: stay idle (spool-up only on demand)
        self.autopilot.set_attitude_target(
            sp.roll_rad, sp.pitch_rad, yaw_rate, climb_rate_m_s=sp.climb_rate_m_s, thrust=sp.thrust
        )

    def _check_failsafes(self, view: VehicleView) -> None:
        if self.autopilot.landed:
            return
        p = self.params
        guidance = self.personality.guidance(self.mode)
        if guidance is Guidance.LAND:
            return
        if (
            guidance is Guidance.EXTERNAL
            and self.personality.setpoint_needs_stream
            and (
                self.setpoint is None
                or view.time_s - self.setpoint.received_s > p[self.personality.setpoint_timeout_param]
            )
        ):
            self._trigger(self.personality.setpoint_loss_action(p), "Offboard setpoints lost")
        hb_param = self.personality.heartbeat_loss_timeout_param
        if self.last_gcs_heartbeat_s is not None and view.time_s - self.last_gcs_heartbeat_s > p[hb_param]:
            action = self.personality.heartbeat_loss_action(p[self.personality.heartbeat_loss_action_param])
            self._trigger(action, "GCS heartbeat lost")
            self.last_gcs_heartbeat_s = None  # once per loss; a new heartbeat re-arms it
        max_hor, max_alt = self.personality.fence_limits(p)
        if view.horizontal_from_home_m > max_hor or view.height_m > max_alt:
            action = self.personality.fence_action(p)
            if self.failsafe != FENCE_BREACH:
                self._trigger(action, FENCE_BREACH)

    def _trigger(self, action: FailsafeAction, why: str) -> None:
        if action is FailsafeAction.NONE:
            return
        self.failsafe = why  # reported as MAV_STATE_CRITICAL until the next arming
        target = (
            self.personality.land_mode() if action is FailsafeAction.LAND else self.personality.hold_mode()
        )
        self._text(2, f"Failsafe: {why}, {action.value}")
        self.takeoff_target_m = None
        self._enter(target)

    def _auto_disarm(self, view: VehicleView, landed: bool) -> None:
        if not landed:
            self._ground_since_s = None
            return
        if self._ground_since_s is None:
            self._ground_since_s = view.time_s
        delay = self.params[self.personality.auto_disarm_delay_param]
        landing = self.personality.guidance(self.mode) is Guidance.LAND
        if delay > 0 and (self._was_airborne or landing) and view.time_s - self._ground_since_s >= delay:
            self.autopilot.disarm()
            self._text(6, "Auto disarmed after landing")
            if landing and self.personality.hold_after_landing:
                self.mode = self.personality.hold_mode()

    def _start_takeoff(self, alt_m: float, mode: Mode) -> tuple[bool, str]:
        if not self.autopilot.armed:
            self._text(4, "Takeoff refused: not armed")
            return False, "not armed"
        self.mode = mode
        self.takeoff_target_m = alt_m
        self.autopilot.takeoff(alt_m + self._home_height_m)
        self._text(6, f"Takeoff to {alt_m:.1f} m")
        return True, ""

    def _enter(self, mode: Mode) -> None:
        self.mode = mode
        guidance = self.personality.guidance(mode)
        if guidance is Guidance.LAND:
            self.autopilot.land()
        elif guidance is Guidance.HOLD or self.takeoff_target_m is None:
            self.autopilot.hold()

    def prearm_failure(self) -> str:
        view = self._view
        if not self.personality.armable(self.mode):
            return "Mode not armable"
        if view is None:
            return "Waiting for sensors"
        if view.crashed:
            return "Vehicle crashed"
        if not view.sensors_ok:
            return "Sensors not healthy"
        max_hor, max_alt = self.personality.fence_limits(self.params)
        if view.horizontal_from_home_m > max_hor or view.height_m > max_alt:
            return "Outside geofence"
        return ""

    def _stream_alive(self) -> bool:
        now = self._now()
        recent = [t for t in self._setpoint_times if now - t <= STREAM_WINDOW_S]
        return len(recent) >= 2

    def _default_takeoff_alt(self) -> float:
        return self.params[self.personality.takeoff_alt_param] * self.personality.takeoff_alt_unit_m

    def _now(self) -> float:
        return self._view.time_s if self._view is not None else 0.0

    def _text(self, severity: int, text: str) -> None:
        self.statustext.append((severity, text))
