"""A ``FleetBackend`` over MAVLink: train the fleet world against a running ``uavnav sitl --lockstep``.

It satisfies :class:`uavnav.backend.FleetBackend` structurally, like ``fdm.Fleet``, so
``uavnav.envs.fleet.FleetEnv`` trains unchanged through real sockets (DESIGN.md, dependency
inversion). Each vehicle has its own :class:`gcs.link.MavlinkLink`; the lockstep extension of the
SITL endpoint (docs/sitl.md) makes every exchange a barrier across the fleet:

- :meth:`reset`: COMMAND_LONG ``MAV_CMD_USER_2`` to every vehicle with its spawn pose (north, east,
  down in metres, yaw in radians) and the seed split into two 16-bit halves; the fleet is placed on
  the ground, armed and idle, and each vehicle's home moves to its spawn point, so
  LOCAL_POSITION_NED plus that point is the fleet frame.
- :meth:`step`: SET_ATTITUDE_TARGET (level roll, the pitch, the yaw rate, and the climb rate as the
  vehicle's thrust convention) to every vehicle, then ``MAV_CMD_USER_1`` (step k, physics ticks of
  one control period). Telemetry of a step precedes its ACK on each link, so once every vehicle
  has acknowledged step k the latest LOCAL_POSITION_NED and ATTITUDE are the state at its end.

The state is what the vehicles report: position and velocity from LOCAL_POSITION_NED, attitude and
body rates from ATTITUDE (SITL has no estimator, so these are the simulated truth, except that the
rates are the gyro's reading). Only ArduPilot conventions are accepted: their thrust is a
climb-rate demand, as in the in-process fleet; PX4's normalised thrust would need a GCS-side
altitude loop and could not give the same transitions.
"""

import dataclasses
import math
import queue
from collections.abc import Sequence

import numpy as np

from gcs.clock import MissionClock
from gcs.conventions import ArduPilotConventions, conventions_for
from gcs.link import CommandError, LinkError, MavlinkLink, Message, mavlink

LOCKSTEP_STEP_COMMAND = mavlink.MAV_CMD_USER_1
LOCKSTEP_RESET_COMMAND = mavlink.MAV_CMD_USER_2
STREAMED = ("ATTITUDE", "LOCAL_POSITION_NED")
_CRASHED_STATES = (mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY)


class LockstepError(Exception):
    """A lockstep exchange that failed: refused, never acknowledged, or out of step."""


@dataclasses.dataclass(frozen=True)
class MavlinkFleetState:
    """The fleet as its telemetry reports it (satisfies ``uavnav.backend.FleetState``)."""

    time_s: float
    pos_ned: np.ndarray
    vel_ned: np.ndarray
    euler_rad: np.ndarray
    rates_body: np.ndarray
    crashed: np.ndarray


class MavlinkFleetBackend:
    """N lockstep SITL vehicles at pymavlink ``urls`` (vehicle i has system id i + 1).

    ``physics_hz`` must be the SITL fleet's physics rate: a step asks for
    ``physics_hz / control_hz`` ticks, and each step checks the reported time against it.
    """

    def __init__(
        self,
        urls: Sequence[str],
        control_hz: float,
        physics_hz: float,
        telemetry_hz: float,
        *,
        timeout_s: float = 10.0,
        ack_timeout_s: float = 2.0,
    ) -> None:
        ticks = physics_hz / control_hz
        if not math.isclose(ticks, round(ticks)) or round(ticks) < 1:
            raise ValueError(f"control_hz {control_hz} must divide physics_hz {physics_hz}")
        self._ticks = round(ticks)
        self._period_s = self._ticks / physics_hz
        self._ack_timeout_s = ack_timeout_s
        self._clock = MissionClock()
        self._links = [
            MavlinkLink(f"vehicle {i + 1}", url, i + 1, self._clock, ack_timeout_s=ack_timeout_s)
            for i, url in enumerate(urls)
        ]
        self._acks: list[queue.Queue[tuple[int, int, int]]] = [queue.Queue() for _ in self._links]
        self._home_ned = np.zeros((len(urls), 3))
        self._step_count = 0
        self._conventions: list[ArduPilotConventions] = []
        try:
            for link, acks in zip(self._links, self._acks, strict=True):
                self._bring_up(link, acks, timeout_s, telemetry_hz)
        except BaseException:
            self.close()
            raise

    def _bring_up(
        self, link: MavlinkLink, acks: "queue.Queue[tuple[int, int, int]]", timeout_s: float, rate_hz: float
    ) -> None:
        link.open(timeout_s)
        heartbeat = link.wait_heartbeat(timeout_s)
        conventions = conventions_for(heartbeat.autopilot)
        if not isinstance(conventions, ArduPilotConventions):
            raise LinkError(
                f"{link.name}: training over MAVLink needs ArduPilot conventions (climb-rate thrust), "
                "start the fleet with 'uavnav sitl --personality ardupilot --lockstep'"
            )
        for name in ("PILOT_SPEED_UP", "PILOT_SPEED_DN"):  # cm/s: what thrust 1 and 0 mean
            value = link.read_param(name, link.ack_timeout_s)
            if value is None or value <= 0:
                raise CommandError(link.name, f"PARAM_REQUEST_READ {name}", "gave no positive value")
            setattr(conventions, "speed_up_m_s" if name.endswith("UP") else "speed_down_m_s", value / 100.0)
        self._conventions.append(conventions)

        def on_ack(msg: Message) -> None:
            if msg.command in (LOCKSTEP_STEP_COMMAND, LOCKSTEP_RESET_COMMAND):
                acks.put((msg.command, msg.result, msg.result_param2))

        link.subscribe("COMMAND_ACK", on_ack)
        # simulated time outruns the GCS's 1 Hz wall-clock heartbeat: no heartbeat-loss failsafe
        self._set_param(link, "FS_GCS_ENABLE", 0.0)
        link.request_streams(dict.fromkeys(STREAMED, rate_hz))
        link.command_long(mavlink.MAV_CMD_DO_SET_MODE, *conventions.attitude_mode.params)

    @staticmethod
    def _set_param(link: MavlinkLink, name: str, value: float) -> None:
        link.send(
            link.mav.param_set_encode(
                link.system_id, 1, name.encode("ascii"), value, mavlink.MAV_PARAM_TYPE_REAL32
            )
        )
        if link.read_param(name, link.ack_timeout_s) != value:
            raise CommandError(link.name, f"PARAM_SET {name}", f"did not take the value {value}")

    # -- FleetBackend ----------------------------------------------------------------------------------

    @property
    def num_vehicles(self) -> int:
        return len(self._links)

    @property
    def control_period_s(self) -> float:
        return self._period_s

    def reset(self, spawn_ned: np.ndarray, spawn_yaw_rad: np.ndarray, seed: int) -> MavlinkFleetState:
        n = self.num_vehicles
        spawn = np.asarray(spawn_ned, dtype=float).reshape(n, 3)
        yaw = np.asarray(spawn_yaw_rad, dtype=float).reshape(n)
        if not 0 <= seed < 2**32:
            raise ValueError(f"seed must be in [0, 2**32), got {seed}")
        self._home_ned = spawn.astype(np.float32).astype(float)  # the vehicles' new homes, as sent
        requests = [(*spawn[i], yaw[i], float(seed >> 16), float(seed & 0xFFFF)) for i in range(n)]
        self._exchange(LOCKSTEP_RESET_COMMAND, requests, expected_param2=0)
        self._step_count = 0
        return self._state(expected_time_s=0.0)

    def step(self, setpoints: object) -> MavlinkFleetState:
        """Send each vehicle its setpoint, then run one control period in lockstep."""
        roll = np.asarray(setpoints.roll_rad, dtype=float)  # type: ignore[attr-defined]
        pitch = np.asarray(setpoints.pitch_rad, dtype=float)  # type: ignore[attr-defined]
        yaw_rate = np.asarray(setpoints.yaw_rate_rad_s, dtype=float)  # type: ignore[attr-defined]
        climb = np.asarray(setpoints.climb_rate_m_s, dtype=float)  # type: ignore[attr-defined]
        for i, link in enumerate(self._links):
            thrust = self._conventions[i].thrust(float(climb[i]), 0.0, 0.0, self._period_s)
            link.send_attitude_target(_quaternion(roll[i], pitch[i]), float(yaw_rate[i]), thrust)
        self._step_count += 1
        k = self._step_count
        self._exchange(LOCKSTEP_STEP_COMMAND, [(k, self._ticks)] * self.num_vehicles, expected_param2=k)
        return self._state(expected_time_s=k * self._period_s)

    def close(self) -> None:
        for link in self._links:
            link.close()

    # -- internals -------------------------------------------------------------------------------------

    def _exchange(self, command: int, params: list[tuple[float, ...]], expected_param2: int) -> None:
        """Send ``command`` to every vehicle, then wait for every ACK (re-sending on silence)."""
        for acks in self._acks:
            while not acks.empty():
                acks.get_nowait()
        pending = set(range(self.num_vehicles))
        for attempt in range(4):
            for i in sorted(pending):
                self._send_command(i, command, params[i], attempt)
            for i in sorted(pending):
                if self._await_ack(i, command, expected_param2):
                    pending.discard(i)
            if not pending:
                return
        names = ", ".join(self._links[i].name for i in sorted(pending))
        raise LockstepError(f"{names}: lockstep command {command} was never acknowledged")

    def _send_command(self, i: int, command: int, params: tuple[float, ...], attempt: int) -> None:
        link = self._links[i]
        args = [float(p) for p in params] + [0.0] * (7 - len(params))
        link.send(link.mav.command_long_encode(link.system_id, 1, command, attempt, *args))

    def _await_ack(self, i: int, command: int, expected_param2: int) -> bool:
        deadline = self._clock.now() + self._ack_timeout_s
        while (left := deadline - self._clock.now()) > 0:
            try:
                got_command, result, param2 = self._acks[i].get(timeout=left)
            except queue.Empty:
                return False
            if got_command != command:
                continue
            if result != mavlink.MAV_RESULT_ACCEPTED:
                raise LockstepError(
                    f"{self._links[i].name}: lockstep command {command} refused "
                    f"(result {result}, last finished step {param2})"
                )
            if command == LOCKSTEP_RESET_COMMAND or param2 == expected_param2:
                return True
        return False

    def _state(self, expected_time_s: float) -> MavlinkFleetState:
        n = self.num_vehicles
        pos, vel, euler, rates = (np.zeros((n, 3)) for _ in range(4))
        crashed = np.zeros(n, dtype=bool)
        for i, link in enumerate(self._links):
            local, attitude = link.latest("LOCAL_POSITION_NED"), link.latest("ATTITUDE")
            if local is None or attitude is None:
                raise LockstepError(f"{link.name}: no LOCAL_POSITION_NED / ATTITUDE telemetry")
            for msg in (local, attitude):
                if abs(msg.time_boot_ms * 1e-3 - expected_time_s) > 1.5e-3:
                    raise LockstepError(
                        f"{link.name}: {msg.get_type()} at {msg.time_boot_ms * 1e-3:.3f} s, expected "
                        f"{expected_time_s:.3f} s (is the fleet's physics or telemetry rate different?)"
                    )
            pos[i] = (local.x, local.y, local.z)
            vel[i] = (local.vx, local.vy, local.vz)
            euler[i] = (attitude.roll, attitude.pitch, attitude.yaw)
            rates[i] = (attitude.rollspeed, attitude.pitchspeed, attitude.yawspeed)
            heartbeat = link.latest("HEARTBEAT")
            crashed[i] = heartbeat is not None and heartbeat.system_status in _CRASHED_STATES
        return MavlinkFleetState(expected_time_s, pos + self._home_ned, vel, euler, rates, crashed)


def _quaternion(roll_rad: float, pitch_rad: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a ZYX attitude with zero yaw (the yaw is commanded as a rate)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    return (cr * cp, sr * cp, cr * sp, -sr * sp)
