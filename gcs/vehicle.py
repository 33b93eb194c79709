"""One vehicle as the orchestrator sees it: its link, estimator, conventions and phase.

The blocking sequences (connect, wait healthy, set mode and arm; land and disarm; switch to hold)
run on a worker thread per vehicle, so one slow or broken vehicle never holds up the others or the
control loop. Everything a worker learns ends in ``phase`` and, on failure, ``failure``.
"""

import enum
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gcs.clock import MissionClock
from gcs.conventions import ArduPilotConventions, Conventions, Px4Conventions, conventions_for
from gcs.ekf import EkfNoise
from gcs.estimator import VehicleEstimate, VehicleEstimator
from gcs.geo import GeoOrigin
from gcs.guard import GUARD_CAUSES
from gcs.link import CommandError, LinkError, MavlinkLink, mavlink
from gcs.mavsdk_link import MavsdkLink
from gcs.mission import LinkBackend, TimeoutsConfig

TELEMETRY_RATES_HZ = {
    "ATTITUDE": 50.0,
    "HIGHRES_IMU": 50.0,
    "GPS_RAW_INT": 10.0,
    "SCALED_PRESSURE": 10.0,
    "SIM_STATE": 10.0,
    "SYS_STATUS": 2.0,
    "EXTENDED_SYS_STATE": 2.0,
}


class Phase(enum.Enum):
    CONNECTING = "connecting"
    WAITING_HEALTHY = "waiting healthy"
    PRESTREAM = "pre-stream"
    ARMING = "arming"
    ASCENDING = "ascending"
    AT_CRUISE = "at cruise"
    FLYING = "flying"
    HOVERING = "hovering"
    LANDING = "landing"
    LANDED = "landed"
    HOLDING = "holding"
    LOST = "link lost"
    FAILED = "failed"

    @property
    def streams_setpoints(self) -> bool:
        return self in _STREAMING

    @property
    def airborne(self) -> bool:
        return self in _AIRBORNE

    @property
    def terminal(self) -> bool:
        return self in (Phase.LANDED, Phase.HOLDING, Phase.LOST, Phase.FAILED)


_STREAMING = {Phase.PRESTREAM, Phase.ARMING, Phase.ASCENDING, Phase.AT_CRUISE, Phase.FLYING, Phase.HOVERING}
_AIRBORNE = {Phase.ASCENDING, Phase.AT_CRUISE, Phase.FLYING, Phase.HOVERING, Phase.LANDING}


class Cancelled(Exception):
    """The mission was interrupted while this vehicle was still being brought up."""


class Vehicle:
    """State and worker routines of one vehicle of the mission."""

    def __init__(
        self,
        index: int,
        name: str,
        url: str,
        system_id: int,
        target_ned: np.ndarray,
        clock: MissionClock,
        origin: GeoOrigin,
        timeouts: TimeoutsConfig,
        run_dir: Path,
        signing_key: bytes | None,
        backend: LinkBackend = LinkBackend.PYMAVLINK,
        ekf_noise: EkfNoise | None = None,
    ) -> None:
        self.index = index
        self.name = name
        self.target_ned = target_ned
        self.clock = clock
        self.timeouts = timeouts
        self.link: MavlinkLink | MavsdkLink
        if backend is LinkBackend.MAVSDK:
            self.link = MavsdkLink(name, url, system_id, clock, tlog_path=run_dir / f"{name}.tlog")
        else:
            self.link = MavlinkLink(
                name,
                url,
                system_id,
                clock,
                tlog_path=run_dir / f"{name}.tlog",
                signing_key=signing_key,
                ack_timeout_s=timeouts.command_ack_s,
                retries=timeouts.command_retries,
            )
        self.estimator = VehicleEstimator(self.link, origin, ekf_noise)
        self.conventions: Conventions | None = None
        self.phase = Phase.CONNECTING
        self.failure: str | None = None
        self.hold_ned: np.ndarray | None = None
        self.last_estimate: VehicleEstimate | None = None
        self.reached = False
        self.time_to_target_s: float | None = None
        self.ascent_started_s: float | None = None
        self.hover_started_s: float | None = None
        self.fence_violated = False
        self.guard_hold_ned: np.ndarray | None = None  # set while the guard (gcs.guard) holds it
        self.guard_started_s: float | None = None
        self.guard_holds = dict.fromkeys(GUARD_CAUSES, 0)  # how often the guard took over, and why
        self.target_error_at_end_m: float | None = None
        self.stream_fallbacks: list[str] = []
        self._worker: threading.Thread | None = None
        self._cancelled = threading.Event()

    # -- worker plumbing --------------------------------------------------------------------------

    def start(self, job: Callable[[], None]) -> None:
        """Run ``job`` on this vehicle's worker thread; any failure becomes FAILED, never a crash."""

        def guarded() -> None:
            try:
                job()
            except (LinkError, CommandError, TimeoutError, Cancelled) as exc:
                self.fail(str(exc))
            except Exception as exc:  # a bug or a wild packet must not take the fleet down
                self.fail(f"{self.name}: {type(exc).__name__}: {exc}")

        self._worker = threading.Thread(target=guarded, name=f"{self.name}-worker", daemon=True)
        self._worker.start()

    def cancel_bring_up(self) -> None:
        """Stop a bring-up at its next step (before mode, arming or ascent)."""
        self._cancelled.set()

    def wait_idle(self, wall_timeout_s: float) -> None:
        if self._worker is not None:
            self._worker.join(wall_timeout_s)

    def _check_cancelled(self) -> None:
        if self._cancelled.is_set():
            raise Cancelled(f"{self.name}: interrupted during {self.phase.value}")

    @property
    def busy(self) -> bool:
        return self._worker is not None and self._worker.is_alive()

    def fail(self, reason: str) -> None:
        if not self.phase.terminal:
            self.failure = reason
            self.phase = Phase.FAILED

    def set_phase(self, phase: Phase) -> None:
        if not self.phase.terminal:
            self.phase = phase

    # -- sequences ----------------------------------------------------------------------------------

    def bring_up(self) -> None:
        """Connect, wait until healthy, set the attitude mode and arm (worker thread)."""
        t = self.timeouts
        self.link.open(t.connect_s)
        self.conventions = conventions_for(self.link.autopilot_type(t.connect_s))
        self.set_phase(Phase.WAITING_HEALTHY)
        self.stream_fallbacks = self.link.request_streams(TELEMETRY_RATES_HZ)
        self._read_conventions_params()
        self._wait_until(self.healthy, t.healthy_s, "settled position estimate and passed pre-arm checks")
        self._check_cancelled()
        if self.conventions.needs_setpoint_prestream:
            self.set_phase(Phase.PRESTREAM)
            self.clock.sleep(self.conventions.prestream_s)
        self._check_cancelled()
        self.set_phase(Phase.ARMING)
        deadline = self.clock.now() + t.healthy_s
        attitude_mode = self.conventions.attitude_mode.name
        self._retrying_refusals(lambda: self.set_mode_checked(attitude_mode), deadline)
        self._check_cancelled()
        self._retrying_refusals(self.link.arm, deadline)
        self._wait_until(self.is_armed, t.command_ack_s * (t.command_retries + 1), "the armed flag")
        estimate = self.estimator.estimate()
        self.hold_ned = estimate.pos_ned.copy()
        self._check_cancelled()
        self.set_phase(Phase.ASCENDING)

    def healthy(self) -> bool:
        """The EKF has settled and, where SYS_STATUS reports it, the pre-arm check passes."""
        if not self.estimator.settled():
            return False
        return self.link.prearm_ok() is not False

    def _retrying_refusals(self, command: Callable[[], None], deadline: float) -> None:
        """Run ``command``; a refusal is retried every 0.5 s until ``deadline``: pre-arm checks
        still settling (ArduPilot answers FAILED, PX4 TEMPORARILY_REJECTED), or PX4 denying
        OFFBOARD because a lossy link has not yet delivered two setpoints of the pre-stream."""
        while True:
            try:
                command()
                return
            except CommandError as exc:
                retryable = "refused" in exc.reason or "temporarily rejected" in exc.reason
                if not retryable or self.clock.now() > deadline:
                    raise
            self.clock.sleep(0.5)

    def _read_conventions_params(self) -> None:
        conventions = self.conventions
        if isinstance(conventions, ArduPilotConventions):
            up = self.link.read_param("PILOT_SPEED_UP", self.timeouts.command_ack_s)
            down = self.link.read_param("PILOT_SPEED_DN", self.timeouts.command_ack_s)
            if up and up > 0:
                conventions.speed_up_m_s = up / 100.0
            if down and down > 0:
                conventions.speed_down_m_s = down / 100.0
        elif isinstance(conventions, Px4Conventions):
            hover = self.link.read_param("MPC_THR_HOVER", self.timeouts.command_ack_s)
            if hover and 0.05 < hover < 0.95:
                conventions.hover_thrust = hover

    def set_mode_checked(self, mode_name: str, done: Callable[[], bool] | None = None) -> None:
        """DO_SET_MODE, then wait until the HEARTBEAT shows the mode (or ``done`` holds, for a
        mode the vehicle may already have left, as PX4 leaves AUTO.LAND on touchdown)."""
        assert self.conventions is not None
        c = self.conventions
        mode = {m.name: m for m in (c.attitude_mode, c.land_mode, c.hold_mode)}[mode_name]
        self.link.set_mode(mode)
        self._wait_until(
            lambda: self.link.in_mode(mode) or (done is not None and done()),
            self.timeouts.command_ack_s * (self.timeouts.command_retries + 1),
            f"mode {mode.name} in HEARTBEAT",
        )

    def land_and_disarm(self) -> None:
        """LAND mode, wait on the ground, disarm if the autopilot has not (worker thread)."""
        assert self.conventions is not None
        self.phase = Phase.LANDING
        self.set_mode_checked(self.conventions.land_mode.name, done=self.is_on_ground)
        self._wait_until(self.is_on_ground, self.timeouts.land_s, "touchdown")
        if self.is_armed():
            self.link.disarm()
        self.phase = Phase.LANDED

    def switch_to_hold(self) -> None:
        assert self.conventions is not None
        self.set_mode_checked(self.conventions.hold_mode.name)
        self.phase = Phase.HOLDING

    # -- what the vehicle says ----------------------------------------------------------------------

    def is_armed(self) -> bool:
        return self.link.is_armed()

    def is_on_ground(self) -> bool:
        state = self.link.landed_state()
        if state is not None:
            return state == mavlink.MAV_LANDED_STATE_ON_GROUND
        return not self.is_armed()

    def _wait_until(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = self.clock.now() + timeout_s
        while not condition():
            if self.clock.now() > deadline:
                raise TimeoutError(f"{self.name}: no {what} within {timeout_s:g} s")
            self.clock.sleep(0.05)
