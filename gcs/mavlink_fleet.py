"""A ``FleetBackend`` over MAVLink: a ``uavnav sitl --lockstep`` fleet stepped through real sockets.

The same env (``uavnav.envs.fleet.FleetEnv``) that trains on the in-process ``fdm.Fleet`` trains
against this, unchanged (dependency inversion, DESIGN.md). Each vehicle has the ground station's own
link and estimator (:class:`gcs.link.MavlinkLink`, :class:`gcs.estimator.VehicleEstimator`), so a
policy trained here sees what the GCS sees in flight.

Protocol (docs/sitl.md, "Lockstep"): *reset* is COMMAND_LONG ``MAV_CMD_USER_2`` (31011) to every
vehicle with its spawn north/east/down, yaw and the seed split in two 16-bit halves; the fleet resets
when all N asked and acknowledges each. *step* k is ``MAV_CMD_USER_1`` (31010) with param1 = k and
param2 = physics ticks; the fleet runs once all N asked for step k and acknowledges each with
``result_param2 = k`` after that step's telemetry, so once every ACK is in, every estimator has
fused the step. All N requests go out before any ACK is awaited (the barrier would deadlock a
one-at-a-time client); a silent vehicle gets its request again (a repeated step is acknowledged
without running).

States returned are the truth from SIM_STATE (for rewards, metrics and the safety constraints) with
``estimate`` holding the EKF's view (``observations: ekf`` in the env uses it). A vehicle counts as
crashed when its HEARTBEAT reports MAV_STATE_EMERGENCY or CRITICAL, or its true attitude is past
60 degrees of tilt. Only the ArduPilot personality is driven (climb-rate thrust in GUIDED_NOGPS):
PX4's offboard needs a setpoint stream in simulated time, which a stepped fleet does not provide.
"""

import contextlib
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gcs.clock import MissionClock
from gcs.conventions import ArduPilotConventions, conventions_for
from gcs.estimator import VehicleEstimator
from gcs.geo import GeoOrigin
from gcs.link import LinkError, MavlinkLink, mavlink
from gcs.local_sitl import LocalSitl
from uavnav.backend import AttitudeSetpoints

STEP_COMMAND = 31010  # MAV_CMD_USER_1
RESET_COMMAND = 31011  # MAV_CMD_USER_2
CRASH_TILT_RAD = math.radians(60.0)
_CRASH_STATES = (mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY)
LOCKSTEP_TELEMETRY_HZ = {"ATTITUDE": 50.0, "HIGHRES_IMU": 50.0, "GPS_RAW_INT": 10.0, "SCALED_PRESSURE": 10.0,
                         "SIM_STATE": 50.0}  # fmt: skip


@dataclasses.dataclass(frozen=True)
class EstimatedFleetState:
    """What the ground station believes about N vehicles (satisfies ``uavnav.backend.FleetState``)."""

    time_s: float
    pos_ned: np.ndarray
    vel_ned: np.ndarray
    euler_rad: np.ndarray
    rates_body: np.ndarray
    crashed: np.ndarray


@dataclasses.dataclass(frozen=True)
class MavlinkFleetState:
    """Truth from SIM_STATE and, as ``estimate``, the EKF's view of the same instant."""

    time_s: float
    pos_ned: np.ndarray
    vel_ned: np.ndarray
    euler_rad: np.ndarray
    rates_body: np.ndarray
    crashed: np.ndarray
    estimate: EstimatedFleetState


class LockstepError(Exception):
    """The fleet refused or never acknowledged a step or reset."""


class MavlinkFleet:
    """N lockstep SITL vehicles behind ``urls`` (pymavlink URLs, system ids 1..N in order)."""

    def __init__(
        self,
        urls: Sequence[str],
        origin: GeoOrigin,
        *,
        control_period_s: float = 0.1,
        ack_timeout_s: float = 2.0,
        retries: int = 3,
        tlog_dir: Path | None = None,
        sitl: LocalSitl | None = None,
    ) -> None:
        self._clock = MissionClock(1.0)  # lockstep: wall time only bounds the waits
        self._sitl = sitl
        self._ack_timeout_s = ack_timeout_s
        self._retries = retries
        self._links = [
            MavlinkLink(
                f"uav{i + 1}",
                url,
                i + 1,
                self._clock,
                tlog_path=None if tlog_dir is None else tlog_dir / f"uav{i + 1}.tlog",
                ack_timeout_s=ack_timeout_s,
                retries=retries,
            )
            for i, url in enumerate(urls)
        ]
        self._estimators = [VehicleEstimator(link, origin) for link in self._links]
        self._control_period_s = control_period_s
        self._ticks_per_step = 0
        self._step = 0
        self._time_s = 0.0
        self._conventions = ArduPilotConventions()
        for link in self._links:
            link.open(10.0)
        for link in self._links:
            conventions = conventions_for(link.autopilot_type(10.0))
            if not isinstance(conventions, ArduPilotConventions):
                raise LinkError(
                    f"{link.name}: the lockstep MAVLink fleet drives the ardupilot personality only"
                )
            link.request_streams(LOCKSTEP_TELEMETRY_HZ)
        physics_hz = self._links[0].read_param("SIM_RATE_HZ", ack_timeout_s) or 200.0
        self._ticks_per_step = max(1, round(control_period_s * physics_hz))
        self._control_period_s = self._ticks_per_step / physics_hz

    @classmethod
    def start_local(
        cls, num_vehicles: int, origin: GeoOrigin, *, endpoint: str, seed: int, log_path: Path, **kwargs
    ) -> "MavlinkFleet":
        """Start ``uavnav sitl --lockstep`` (a subprocess) and connect to it; close() stops it."""
        sitl = LocalSitl(
            num_vehicles,
            personality="ardupilot",
            speedup=1.0,
            home=(origin.lat_deg, origin.lon_deg, origin.alt_m),
            seed=seed,
            spawn_ne_m=None,
            log_path=log_path,
            endpoint=endpoint,
            lockstep=True,
        )
        try:
            endpoints = sitl.wait_ready(60.0)
            return cls([e.url for e in endpoints], origin, sitl=sitl, **kwargs)
        except BaseException:
            sitl.stop()
            raise

    # -- FleetBackend -------------------------------------------------------------------------------

    @property
    def num_vehicles(self) -> int:
        return len(self._links)

    @property
    def control_period_s(self) -> float:
        return self._control_period_s

    def reset(self, spawn_ned: np.ndarray, spawn_yaw_rad: np.ndarray, seed: int) -> MavlinkFleetState:
        seed = int(seed) & 0xFFFFFFFF
        requests = [
            (
                *(float(v) for v in spawn_ned[i]),
                float(spawn_yaw_rad[i]),
                float(seed >> 16),
                float(seed & 0xFFFF),
            )
            for i in range(self.num_vehicles)
        ]
        for i, estimator in enumerate(self._estimators):
            estimator.reset(spawn_ned[i])  # nothing streams between steps: what follows is the new spawn
        self._barrier(RESET_COMMAND, requests, expect_param2=None)
        for link in self._links:
            link.set_mode(ArduPilotConventions.attitude_mode)
        self._step = 0
        self._time_s = 0.0
        return self._state()

    def step(self, setpoints: AttitudeSetpoints) -> MavlinkFleetState:
        estimates = [e.estimate() for e in self._estimators]
        for i, link in enumerate(self._links):
            climb = float(setpoints.climb_rate_m_s[i])
            thrust = self._conventions.thrust(
                climb, -float(estimates[i].vel_ned[2]), 0.0, self._control_period_s
            )
            link.send_attitude(
                float(setpoints.roll_rad[i]),
                float(setpoints.pitch_rad[i]),
                float(estimates[i].euler_rad[2]),
                float(setpoints.yaw_rate_rad_s[i]),
                thrust,
            )
            link.send(link.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4))
        self._step += 1
        self._barrier(STEP_COMMAND, [(float(self._step), float(self._ticks_per_step))] * self.num_vehicles,
                      expect_param2=self._step)  # fmt: skip
        self._time_s += self._control_period_s
        return self._state()

    def __enter__(self) -> "MavlinkFleet":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for link in self._links:
            link.close()
        if self._sitl is not None:
            self._sitl.stop()

    # -- internals ----------------------------------------------------------------------------------

    def _barrier(self, command: int, params: list[tuple[float, ...]], expect_param2: int | None) -> None:
        """Send ``command`` to every vehicle, then collect every ACK (re-sending to the silent)."""
        with contextlib.ExitStack() as stack:
            waiters = [stack.enter_context(link.ack_wait(command)) for link in self._links]
            pending = set(range(self.num_vehicles))
            for i in pending:
                self._links[i].send_command(command, *params[i])
            for attempt in range(self._retries + 1):
                for i in sorted(pending):
                    ack = self._links[i].await_ack(waiters[i], self._ack_timeout_s)
                    if ack is None:
                        continue
                    result, param2 = ack
                    if result != mavlink.MAV_RESULT_ACCEPTED or (
                        expect_param2 is not None and param2 != expect_param2
                    ):
                        raise LockstepError(
                            f"{self._links[i].name}: lockstep command {command} refused "
                            f"(result {result}, step {param2})"
                        )
                    pending.discard(i)
                if not pending:
                    return
                for i in pending:
                    self._links[i].send_command(command, *params[i], confirmation=attempt + 1)
            names = ", ".join(self._links[i].name for i in sorted(pending))
            raise LockstepError(f"{names}: no ACK for lockstep command {command}")

    def _state(self) -> MavlinkFleetState:
        truths = [e.truth() for e in self._estimators]
        if any(t is None for t in truths):
            raise LockstepError("no SIM_STATE from every vehicle: the SITL does not report truth")
        estimates = [e.estimate() for e in self._estimators]
        euler = np.array([t.euler_rad for t in truths])
        tilted = np.cos(euler[:, 0]) * np.cos(euler[:, 1]) < math.cos(CRASH_TILT_RAD)
        status = np.array([self._status(link) in _CRASH_STATES for link in self._links])
        crashed = tilted | status
        estimate = EstimatedFleetState(
            self._time_s,
            np.array([e.pos_ned for e in estimates]),
            np.array([e.vel_ned for e in estimates]),
            np.array([e.euler_rad for e in estimates]),
            np.array([e.rates_body for e in estimates]),
            crashed,
        )
        return MavlinkFleetState(
            self._time_s,
            np.array([t.pos_ned for t in truths]),
            np.array([t.vel_ned for t in truths]),
            euler,
            np.array([t.rates_body for t in truths]),
            crashed,
            estimate,
        )

    @staticmethod
    def _status(link: MavlinkLink) -> int | None:
        heartbeat = link.latest("HEARTBEAT")
        return None if heartbeat is None else int(heartbeat.system_status)
