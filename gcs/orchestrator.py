"""The mission, phase by phase, for N vehicles at the control rate.

Phases per vehicle (worker threads do the blocking parts, see :mod:`gcs.vehicle`): connect, wait
healthy, (PX4: setpoint pre-stream), set the attitude mode and arm, ascend to cruise altitude above
the spawn point, wait until the whole fleet is at cruise, fly the policy (EKF observation -> actor
-> safety layer -> pitch/yaw setpoint, via :mod:`uavnav.contract`), hover at the target, then land
and disarm or switch to the autopilot's hold mode.

The control loop never blocks on a vehicle. A vehicle that loses its link or fails is left behind;
the others carry on and see its last estimate as an obstacle, both in their observations and in the
safety layer's separation constraints. The separation monitor and the geofence check run every tick;
a vehicle outside the fence is landed. Below the policy, the guard (:mod:`gcs.guard`) stops and holds
a flying vehicle whose braking path would lose separation or leave the fence.
"""

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from gcs.clock import MissionClock
from gcs.guard import (
    ATTITUDE_RESPONSE_S,
    MIN_HOLD_S,
    RELEASE_SPEED_M_S,
    GuardLimits,
    horizontal_accel,
    threats,
)
from gcs.hold import brake_setpoint, hold_setpoint
from gcs.mission import EndAction, MissionConfig
from gcs.outcome import ExitCode, mission_exit_code
from gcs.vehicle import Phase, Vehicle
from uavnav.contract import (
    FleetContractParams,
    fleet_actions_to_setpoints,
    fleet_observations,
    separation_constraints,
)

CRUISE_TOLERANCE_M = 0.15
MAX_LATENCY_LEAD_S = 0.5  # a stalled link must not throw a vehicle metres ahead on a straight line


def lead_positions(pos_ned: np.ndarray, vel_ned: np.ndarray, rtt_s: np.ndarray) -> np.ndarray:
    """Positions (N, 3) moved ahead along their velocities by each link's round trip ``rtt_s`` (N,).

    An estimate reaches the GCS about half a round trip after the state it describes, and the
    setpoint made from it acts about half a round trip later still: the policy should see where each
    vehicle will be when its command lands. The lead is capped at :data:`MAX_LATENCY_LEAD_S` and is
    zero for a link whose round trip is unknown (NaN) or negative.
    """
    return pos_ned + vel_ned * bounded_round_trips(rtt_s)[:, None]


def bounded_round_trips(rtt_s: np.ndarray) -> np.ndarray:
    """Each link's round trip (N,) capped at :data:`MAX_LATENCY_LEAD_S`; 0 where unknown (NaN)."""
    rtt = np.asarray(rtt_s, dtype=np.float64)
    return np.where(np.isfinite(rtt), np.clip(rtt, 0.0, MAX_LATENCY_LEAD_S), 0.0)


@dataclasses.dataclass(frozen=True)
class FlightTick:
    """What one control tick saw and commanded, for the flight log."""

    time_s: float
    phases: tuple[Phase, ...]
    est_pos_ned: np.ndarray  # (N, 3), NaN before the EKF has a fix
    est_vel_ned: np.ndarray  # (N, 3)
    euler_rad: np.ndarray  # (N, 3) the vehicle's own attitude estimate
    rates_body: np.ndarray  # (N, 3)
    true_pos_ned: np.ndarray  # (N, 3), NaN without SIM_STATE
    true_vel_ned: np.ndarray  # (N, 3)
    true_euler_rad: np.ndarray  # (N, 3)
    setpoints: np.ndarray  # (N, 4) roll, pitch, yaw rate, climb rate; NaN when none was sent
    thrust: np.ndarray  # (N,)
    intervened: np.ndarray  # (N,) bool
    reached: np.ndarray  # (N,) bool


@dataclasses.dataclass
class MissionResult:
    exit_code: ExitCode
    separation_violation: bool
    geofence_violation: bool
    min_separation_m: np.ndarray  # (N,) smallest distance to any other vehicle, truth if available
    late_ticks: int
    ticks: int
    interventions: int
    non_finite_actions: int
    duration_s: float
    interrupted: bool


class Actor(Protocol):
    """What the orchestrator needs from a policy (uavnav.policy.Policy): (N, obs_dim) -> (N, 2)."""

    def act(self, obs: np.ndarray) -> np.ndarray: ...


class SafetyLayer(Protocol):
    """What the orchestrator needs from the safety layer (uavnav.policy): a SafetyCorrection with
    ``actions`` (N, 2) and ``intervened`` (N,)."""

    def correct(self, obs: np.ndarray, constraints: np.ndarray, actions: np.ndarray) -> Any: ...


class Orchestrator:
    def __init__(
        self,
        mission: MissionConfig,
        vehicles: Sequence[Vehicle],
        policy: Actor,
        safety: SafetyLayer | None,
        params: FleetContractParams,
        clock: MissionClock,
        on_tick: Callable[[FlightTick], None] | None = None,
        on_display: Callable[["Orchestrator"], None] | None = None,
        ticks_per_action: int = 1,
        safety_distance_m: float = 0.0,
        observe_previous_action: bool = False,
    ) -> None:
        """The policy acts every ``ticks_per_action`` ticks (its trained rate), holding its actions
        in between; the safety layer keeps ``max(safety_distance_m, mission.min_separation_m)``.
        A policy trained with ``observe_previous_action`` sees the actions it gave last (zero
        before its first step, as after the training world's ascent)."""
        self.mission = mission
        self.vehicles = list(vehicles)
        self.policy = policy
        self.safety = safety if mission.use_safety_layer else None
        self.params = params
        self.clock = clock
        self.on_tick = on_tick
        self.on_display = on_display
        self.period_s = 1.0 / mission.control_hz
        self.ticks_per_action = ticks_per_action
        self.safety_distance_m = max(safety_distance_m, mission.min_separation_m)
        self.observe_previous_action = observe_previous_action
        self._held_actions: np.ndarray | None = None
        self._ticks_since_action = 0
        self.targets = mission.targets_ned()
        n = len(self.vehicles)
        self.min_separation = np.full(n, np.inf)
        self.separation_violation = False
        self.geofence_violation = False
        self.policy_started_s: float | None = None
        self.interventions = 0
        self.non_finite_actions = 0
        self.late_ticks = 0
        self.ticks = 0
        # a vehicle never seen (it did not connect) is shown to the others as parked on its target:
        # the trained policies only ever met partners inside the arena, and one hovering at its
        # target is the commonest of them (it was placed 50 m away, far outside what they know,
        # and a trained fleet flew out of the fence around it)
        self._last_pos = self.targets.copy()
        self._end_started: set[int] = set()
        self._guard_held = np.zeros(n, dtype=bool)  # the guard, not the policy, flew it last tick
        guard = mission.guard
        reach = np.abs(self.targets[:, :2]) + mission.reach_radius_m  # targets near the fence stay reachable
        self.guard_limits = (
            GuardLimits(
                distance_m=mission.min_separation_m + guard.buffer_m,
                fence_half_width_m=np.maximum(mission.geofence.half_width_m - guard.fence_margin_m, reach),
            )
            if guard.enabled
            else None
        )

    # -- the mission ------------------------------------------------------------------------------

    def run(self) -> MissionResult:
        started = self.clock.now()
        for vehicle in self.vehicles:
            vehicle.start(vehicle.bring_up)
        interrupted = False
        next_tick = self.clock.now()
        last_display = 0.0
        try:
            while not all(v.phase.terminal for v in self.vehicles):
                now = self.clock.now()
                if now - next_tick > 0.5 * self.period_s:
                    self.late_ticks += 1
                    next_tick = now
                self._tick(now)
                self.ticks += 1
                if self.on_display is not None and time.monotonic() - last_display > 1.0:
                    last_display = time.monotonic()
                    self.on_display(self)
                if self._overall_deadline_passed(now, started):
                    for vehicle in self.vehicles:
                        if not vehicle.phase.terminal and not vehicle.busy:
                            vehicle.fail(f"{vehicle.name}: mission timed out in phase {vehicle.phase.value}")
                    if not any(v.busy for v in self.vehicles):
                        break
                next_tick += self.period_s
                self.clock.sleep_until(next_tick)
        except KeyboardInterrupt:
            interrupted = True
            self._land_everyone()
        if self.on_display is not None:
            self.on_display(self)
        for vehicle in self.vehicles:
            vehicle.link.close()
        return self._result(started, interrupted)

    def _overall_deadline_passed(self, now: float, started: float) -> bool:
        t = self.mission.timeouts
        budget = t.connect_s + t.healthy_s + t.ascent_s + t.reach_s + t.hover_s + t.land_s + 30.0
        return now - started > budget

    def _land_everyone(self) -> None:
        """Ctrl-C: stop every bring-up, then tell every vehicle that is armed or flying to land, in
        parallel, and wait for them (up to ``land_s``)."""
        wall_limit = self.clock.wall_seconds(self.mission.timeouts.land_s) + 2.0
        for vehicle in self.vehicles:
            vehicle.cancel_bring_up()
        for vehicle in self.vehicles:
            if vehicle.phase not in (Phase.LANDING, Phase.LANDED):
                vehicle.wait_idle(wall_limit)
        for vehicle in self.vehicles:
            flying = vehicle.phase.airborne or vehicle.phase is Phase.LOST or vehicle.is_armed()
            if vehicle.conventions is not None and flying and vehicle.phase is not Phase.LANDING:
                vehicle.phase = Phase.LANDING
                vehicle.start(vehicle.land_and_disarm)
        deadline = time.monotonic() + wall_limit
        while any(v.busy for v in self.vehicles) and time.monotonic() < deadline:
            time.sleep(0.05)

    # -- one control tick ---------------------------------------------------------------------------

    def _tick(self, now: float) -> None:
        n = len(self.vehicles)
        self._detect_lost_links()
        estimates = [v.estimator.estimate() for v in self.vehicles]
        for i, (vehicle, estimate) in enumerate(zip(self.vehicles, estimates, strict=True)):
            vehicle.estimator.scoring = vehicle.phase.airborne
            if estimate.valid:
                vehicle.last_estimate = estimate
                self._last_pos[i] = estimate.pos_ned
        pos = self._last_pos.copy()
        valid = np.array([e.valid for e in estimates])
        vel = np.array([e.vel_ned if e.valid else np.zeros(3) for e in estimates])
        euler = np.array([e.euler_rad for e in estimates])
        rates = np.array([e.rates_body for e in estimates])
        setpoints = np.full((n, 4), np.nan)
        thrust = np.full(n, np.nan)
        intervened = np.zeros(n, dtype=bool)

        self._advance_phases(now, pos)
        flying = [i for i, v in enumerate(self.vehicles) if v.phase is Phase.FLYING]
        if flying:
            policy_pos = pos
            if self.mission.latency_compensation:
                policy_pos = lead_positions(pos, vel, np.array([v.link.rtt_s for v in self.vehicles]))
            actions, intervened = self._actions(policy_pos, vel, rates, euler, flying)
            policy_sp = fleet_actions_to_setpoints(actions, -pos[:, 2], self.params)
            for i in flying:
                setpoints[i] = (
                    policy_sp.roll_rad[i],
                    policy_sp.pitch_rad[i],
                    policy_sp.yaw_rate_rad_s[i],
                    policy_sp.climb_rate_m_s[i],
                )
            self.interventions += int(intervened[flying].sum())
        self._guard(now, pos, vel, euler, setpoints)
        for i, vehicle in enumerate(self.vehicles):
            if vehicle.phase in (Phase.ASCENDING, Phase.AT_CRUISE, Phase.HOVERING) and estimates[i].valid:
                hold = self._hold_point(vehicle)
                setpoints[i] = hold_setpoint(pos[i], vel[i], float(euler[i, 2]), hold)
        for i, vehicle in enumerate(self.vehicles):
            if vehicle.phase.streams_setpoints:
                thrust[i] = self._send_setpoint(vehicle, setpoints[i], euler[i], vel[i])
        self._monitor(pos)
        if self.on_tick is not None:
            truth = np.full((3, n, 3), np.nan)
            for i, vehicle in enumerate(self.vehicles):
                t = vehicle.estimator.truth()
                if t is not None:
                    truth[:, i] = (t.pos_ned, t.vel_ned, t.euler_rad)
            self.on_tick(
                FlightTick(
                    now,
                    tuple(v.phase for v in self.vehicles),
                    np.where(valid[:, None], pos, np.nan),
                    np.where(valid[:, None], vel, np.nan),
                    euler,
                    rates,
                    *truth,
                    setpoints,
                    thrust,
                    intervened,
                    np.array([v.reached for v in self.vehicles]),
                )
            )

    def _guard(
        self, now: float, pos: np.ndarray, vel: np.ndarray, euler: np.ndarray, setpoints: np.ndarray
    ) -> None:
        """The last-resort brake (:mod:`gcs.guard`): a flying vehicle about to lose separation or
        leave the fence is stopped and held, in place of its policy's setpoints, until it is clear."""
        flying = np.array([v.phase is Phase.FLYING for v in self.vehicles])
        self._guard_held[:] = False
        for vehicle in self.vehicles:
            if vehicle.phase is not Phase.FLYING:
                vehicle.guard_hold_ned = None
        if self.guard_limits is None or not flying.any():
            return
        airborne = np.array([v.phase.airborne or v.phase is Phase.LOST for v in self.vehicles])
        lost = np.array([v.phase is Phase.LOST for v in self.vehicles])
        moving = np.where(lost[:, None], 0.0, vel)  # a lost vehicle's last estimate is an obstacle
        rtt = np.array([v.link.rtt_s for v in self.vehicles])
        reaction = bounded_round_trips(rtt) + self.period_s + ATTITUDE_RESPONSE_S
        held = np.array([v.guard_hold_ned is not None for v in self.vehicles])
        asked = np.column_stack([setpoints[:, :2], euler[:, 2]])  # the policy's roll, pitch; the yaw
        attitude = np.where(held[:, None] & np.isfinite(asked), asked, euler)  # a held one: if let go
        accel = horizontal_accel(attitude)
        separation, fence = threats(pos, moving, accel, reaction, flying, airborne, self.guard_limits)
        for i, vehicle in enumerate(self.vehicles):
            if not flying[i]:
                continue
            threatened = bool(separation[i] or fence[i])
            slow = float(np.linalg.norm(vel[i, :2])) < RELEASE_SPEED_M_S
            if vehicle.guard_hold_ned is None and threatened:
                vehicle.guard_hold_ned = np.array([pos[i, 0], pos[i, 1], -self.mission.cruise_alt_m])
                vehicle.guard_started_s = now
                vehicle.guard_holds["separation" if separation[i] else "fence"] += 1
            elif vehicle.guard_hold_ned is not None and not threatened and slow:
                assert vehicle.guard_started_s is not None
                if now - vehicle.guard_started_s >= MIN_HOLD_S:
                    vehicle.guard_hold_ned = None
            if vehicle.guard_hold_ned is None:
                continue
            if slow:
                setpoints[i] = hold_setpoint(pos[i], vel[i], float(euler[i, 2]), vehicle.guard_hold_ned)
            else:  # stop first, then hold where it came to rest
                vehicle.guard_hold_ned[:2] = pos[i, :2]
                setpoints[i] = brake_setpoint(pos[i], vel[i], float(euler[i, 2]), vehicle.guard_hold_ned)
            self._guard_held[i] = True

    def _hold_point(self, vehicle: Vehicle) -> np.ndarray:
        if vehicle.phase is Phase.HOVERING:
            return self.targets[vehicle.index] if vehicle.reached else vehicle.hold_ned
        assert vehicle.hold_ned is not None
        return np.array([vehicle.hold_ned[0], vehicle.hold_ned[1], -self.mission.cruise_alt_m])

    def _send_setpoint(self, vehicle: Vehicle, sp: np.ndarray, euler: np.ndarray, vel: np.ndarray) -> float:
        conventions = vehicle.conventions
        if conventions is None:
            return math.nan
        if vehicle.phase in (Phase.PRESTREAM, Phase.ARMING) or np.isnan(sp).any():
            roll, pitch, yaw_rate, climb = 0.0, 0.0, 0.0, 0.0
            thrust = conventions.idle_thrust()
        else:
            roll, pitch, yaw_rate, climb = (float(x) for x in sp)
            tilt = math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))
            thrust = conventions.thrust(climb, -float(vel[2]), tilt, self.period_s)
        vehicle.link.send_attitude(roll, pitch, float(euler[2]), yaw_rate, thrust)
        return thrust

    # -- phase logic ----------------------------------------------------------------------------------

    def _actions(
        self, pos: np.ndarray, vel: np.ndarray, rates: np.ndarray, euler: np.ndarray, flying: list[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Policy -> safety layer at the policy's rate; the last actions held on the ticks between.

        ``pos`` is what the policy should see (led for latency by :func:`lead_positions`), not
        necessarily the raw estimate the monitor and the log use."""
        n = len(self.vehicles)
        if self._held_actions is not None and self._ticks_since_action < self.ticks_per_action:
            self._ticks_since_action += 1
            return self._held_actions, np.zeros(n, dtype=bool)
        previous = None
        if self.observe_previous_action:
            previous = np.zeros((n, 2)) if self._held_actions is None else self._held_actions.copy()
            previous[self._guard_held] = 0.0  # the guard flew it last: level, as after the ascent
        obs = fleet_observations(pos, vel, rates, euler[:, 2], self.targets, self.params, previous)
        actions = np.array(self.policy.act(obs), dtype=np.float64)
        intervened = np.zeros(n, dtype=bool)
        if self.safety is not None:
            constraints = separation_constraints(pos, self.safety_distance_m)
            correction = self.safety.correct(obs, constraints, actions)
            actions = np.array(correction.actions, dtype=np.float64)
            intervened = np.asarray(correction.intervened, dtype=bool)
        bad = ~np.isfinite(actions).all(axis=-1)
        if bad.any():  # a broken model must not command NaN attitudes: level, no yaw, for that step
            actions[bad] = 0.0
            self.non_finite_actions += int(bad[flying].sum())
        self._held_actions, self._ticks_since_action = actions, 1
        return actions, intervened

    def _advance_phases(self, now: float, pos: np.ndarray) -> None:
        t = self.mission.timeouts
        cruise = self.mission.cruise_alt_m
        for i, vehicle in enumerate(self.vehicles):
            if vehicle.phase is Phase.ASCENDING and abs(-pos[i, 2] - cruise) < CRUISE_TOLERANCE_M:
                vehicle.set_phase(Phase.AT_CRUISE)
        waiting = [v for v in self.vehicles if v.phase is Phase.AT_CRUISE]
        still_coming = [
            v
            for v in self.vehicles
            if v.phase
            in (Phase.CONNECTING, Phase.WAITING_HEALTHY, Phase.PRESTREAM, Phase.ARMING, Phase.ASCENDING)
        ]
        if waiting and not still_coming and self.policy_started_s is None:
            self.policy_started_s = now
        if self.policy_started_s is not None:
            for vehicle in waiting:
                vehicle.set_phase(Phase.FLYING)
        for i, vehicle in enumerate(self.vehicles):
            if vehicle.phase is Phase.ASCENDING and vehicle.ascent_started_s is None:
                vehicle.ascent_started_s = now
            if vehicle.phase is Phase.ASCENDING and now - vehicle.ascent_started_s > t.ascent_s:
                vehicle.failure = f"{vehicle.name}: did not reach cruise altitude within {t.ascent_s:g} s"
                vehicle.phase = Phase.LANDING
                vehicle.start(vehicle.land_and_disarm)
            if vehicle.phase is Phase.FLYING:
                distance = float(np.linalg.norm(pos[i, :2] - self.targets[i, :2]))
                if distance <= self.mission.reach_radius_m:
                    vehicle.reached = True
                    vehicle.time_to_target_s = now - self.policy_started_s
                    vehicle.phase = Phase.HOVERING
                    vehicle.hover_started_s = now
                elif now - self.policy_started_s > t.reach_s:
                    vehicle.hold_ned = pos[i].copy()
                    vehicle.phase = Phase.HOVERING
                    vehicle.hover_started_s = now
        flying_left = any(v.phase is Phase.FLYING for v in self.vehicles)
        for vehicle in self.vehicles:
            if (
                vehicle.phase is Phase.HOVERING
                and not flying_left
                and now - vehicle.hover_started_s >= t.hover_s
                and vehicle.index not in self._end_started
            ):
                self._end_started.add(vehicle.index)
                vehicle.target_error_at_end_m = self._target_error(vehicle)
                if self.mission.end_action is EndAction.LAND:
                    vehicle.phase = Phase.LANDING
                    vehicle.start(vehicle.land_and_disarm)
                else:
                    vehicle.start(vehicle.switch_to_hold)

    def _target_error(self, vehicle: Vehicle) -> float:
        """3D distance to the target when the hover ends: truth if the vehicle reports it."""
        truth = vehicle.estimator.truth()
        pos = truth.pos_ned if truth is not None else self._last_pos[vehicle.index]
        return float(np.linalg.norm(pos - self.targets[vehicle.index]))

    def _detect_lost_links(self) -> None:
        limit = self.mission.timeouts.link_lost_s
        for vehicle in self.vehicles:
            if vehicle.phase.airborne and vehicle.link.silence_s() > limit:
                phase = vehicle.phase.value
                vehicle.failure = (
                    f"{vehicle.name}: link lost (nothing heard for {limit:g} s) in phase {phase}"
                )
                vehicle.phase = Phase.LOST

    def _monitor(self, est_pos: np.ndarray) -> None:
        """Separation (truth where SIM_STATE gives it, else estimates) and the geofence (estimates)."""
        pos = est_pos.copy()
        for i, vehicle in enumerate(self.vehicles):
            truth = vehicle.estimator.truth()
            if truth is not None:
                pos[i] = truth.pos_ned
        airborne = np.array([v.phase.airborne or v.phase is Phase.LOST for v in self.vehicles])
        n = len(self.vehicles)
        if n > 1:
            distances = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
            distances[np.eye(n, dtype=bool)] = np.inf
            both = airborne[:, None] & airborne[None, :]
            distances[~both] = np.inf
            self.min_separation = np.minimum(self.min_separation, distances.min(axis=1))
            if np.isfinite(distances).any() and distances.min() < self.mission.min_separation_m:
                self.separation_violation = True
        for i, vehicle in enumerate(self.vehicles):
            climbed = vehicle.phase not in (Phase.ASCENDING, Phase.LANDING)  # the floor: from cruise on
            outside = not self.mission.geofence.contains(est_pos[i], with_floor=climbed)
            if vehicle.phase.airborne and vehicle.phase is not Phase.LANDING and outside:
                vehicle.fence_violated = True
                self.geofence_violation = True
                vehicle.failure = f"{vehicle.name}: left the geofence at {np.round(est_pos[i], 2).tolist()}"
                vehicle.phase = Phase.LANDING
                vehicle.start(vehicle.land_and_disarm)

    def _result(self, started: float, interrupted: bool) -> MissionResult:
        failed = any(v.failure is not None and not v.fence_violated for v in self.vehicles)
        code = mission_exit_code(
            separation_violation=self.separation_violation,
            geofence_violation=self.geofence_violation,
            vehicle_failed=failed,
            all_reached=all(v.reached for v in self.vehicles),
        )
        if interrupted:
            code = ExitCode.INTERRUPTED
        return MissionResult(
            exit_code=code,
            separation_violation=self.separation_violation,
            geofence_violation=self.geofence_violation,
            min_separation_m=self.min_separation,
            late_ticks=self.late_ticks,
            ticks=self.ticks,
            interventions=self.interventions,
            non_finite_actions=self.non_finite_actions,
            duration_s=self.clock.now() - started,
            interrupted=interrupted,
        )
