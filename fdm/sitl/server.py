"""``SitlFleet``: an ``fdm.Fleet`` with every vehicle behind its own MAVLink endpoint.

One thread does everything, in a fixed order, so the simulation is reproducible: advance the
physics one telemetry period, update each vehicle's flight logic, stream what is due, then wait on
the sockets until the next period is due and handle what arrived. Time is simulated; in real-time
mode it runs at ``speedup`` times the wall clock, and a physics tick is counted *late* when it
runs more than one telemetry period behind its wall-clock schedule.

Lockstep mode (``lockstep=True``) never advances on its own: every vehicle's client sends
COMMAND_LONG ``MAV_CMD_USER_1`` (31010) with param1 = step number k (1, 2, ...) and param2 =
physics ticks; when all N vehicles have asked for step k with the same tick count, the fleet runs
those ticks, streams the telemetry due in them, and then acknowledges each request with
``MAV_RESULT_ACCEPTED`` and ``result_param2 = k``. A repeat of a finished step is acknowledged
again without running; a step out of order or with a different tick count is refused with
``MAV_RESULT_DENIED`` and ``result_param2`` = the last finished step. HEARTBEATs keep flowing at
1 Hz of wall time so clients can discover the vehicles before the first step. Setpoints that arrive
before a step request act from the start of that step.

A lockstep reset (``MAV_CMD_USER_2``, see :mod:`fdm.sitl.link`) works the same way: when every
vehicle has asked with the same seed, the fleet is reset to the requested spawn poses (on the
ground, armed and idle, as ``Fleet.reset``), each vehicle's home becomes its spawn point, the step
count and simulated time restart from 0, the state is streamed, and every request is acknowledged.
"""

import contextlib
import dataclasses
import selectors
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fdm.config import FleetConfig, default_fleet_config
from fdm.fleet import Fleet, FleetTruth
from fdm.sitl.flight import FlightLogic, VehicleView
from fdm.sitl.geo import GeoPoint
from fdm.sitl.link import VehicleLink
from fdm.sitl.messages import GpsFix, Snapshot, TelemetryBuilder
from fdm.sitl.params import ParamStore
from fdm.sitl.personality import PERSONALITIES, Personality
from fdm.sitl.spawn import grid_spawns, load_spawns
from fdm.sitl.transport import EndpointSpec, LinkKind, Transport, client_urls, open_transport

DEFAULT_ENDPOINTS = {"ardupilot": ("tcp:127.0.0.1:5760", 10), "px4": ("udpout:127.0.0.1:14540", 1)}
SPAWN_SPACING_M = 3.0
MIN_SEPARATION_M = 1.0
MAG_FIELD_GAUSS = (0.22, 0.0, 0.42)
TEMPERATURE_C = 25.0
MAX_CATCH_UP_S = 0.5
SITL_TELEMETRY_HZ = 50.0  # flight logic and telemetry granularity: streams up to 50 Hz per message


class EndpointError(OSError):
    """A vehicle's socket could not be opened (e.g. the port is taken); the message names it."""


def _check_ports(base: EndpointSpec, stride: int, num_vehicles: int) -> None:
    """Every vehicle's port must be a valid, distinct one before any socket is opened."""
    if stride < 0:
        raise ValueError(f"port stride {stride}: expected >= 0")
    if base.port == 0:
        return  # every vehicle gets its own ephemeral port
    last = base.port + stride * (num_vehicles - 1)
    if last > 65535:
        raise ValueError(
            f"{base} with port stride {stride}: vehicle {num_vehicles} would need port {last} (> 65535)"
        )
    if stride == 0 and num_vehicles > 1 and base.kind is not LinkKind.UDP_OUT:
        raise ValueError(f"{base}: port stride 0 gives all {num_vehicles} vehicles the same listening port")


@dataclass(frozen=True)
class SitlConfig:
    num_vehicles: int = 1
    personality: str = "ardupilot"
    speedup: float = 1.0
    home: tuple[float, float, float] | None = None  # lat deg, lon deg, alt m; None: the fleet default
    spawn_file: Path | None = None
    signing_key: bytes | None = None
    seed: int = 0
    lockstep: bool = False
    endpoint: str | None = None  # vehicle 0's connection string; None: the personality's default
    port_stride: int | None = None
    fleet: FleetConfig | None = None  # None: the shipped fleet config with 50 Hz telemetry


@dataclass(frozen=True)
class VehicleEndpoint:
    sysid: int
    url: str  # pymavlink connection string for a GCS
    mavsdk_url: str
    spec: EndpointSpec  # the vehicle's own side

    def line(self) -> str:
        return f"sysid={self.sysid} url={self.url} mavsdk={self.mavsdk_url}"


class SitlFleet:
    """Build with a :class:`SitlConfig`; :meth:`start` runs it in a thread, :meth:`stop` ends it."""

    def __init__(self, config: SitlConfig) -> None:
        if config.personality not in PERSONALITIES:
            raise ValueError(f"personality {config.personality!r}: expected one of {sorted(PERSONALITIES)}")
        if not config.speedup > 0:
            raise ValueError(f"speedup must be > 0, got {config.speedup}")
        self.config = config
        n = config.num_vehicles
        base_text, default_stride = DEFAULT_ENDPOINTS[config.personality]
        base = EndpointSpec.parse(config.endpoint or base_text)
        stride = config.port_stride if config.port_stride is not None else default_stride
        _check_ports(base, stride, n)
        if config.fleet is not None:
            fleet_config = config.fleet
        else:
            fleet_config = dataclasses.replace(default_fleet_config(), telemetry_hz=SITL_TELEMETRY_HZ)
        if config.home is not None:
            lat, lon, alt = config.home
            fleet_config = dataclasses.replace(
                fleet_config, home_lat_deg=lat, home_lon_deg=lon, home_alt_m=alt
            )
        self.fleet = Fleet(n, fleet_config)
        if config.spawn_file is not None:
            spawn, yaw = load_spawns(config.spawn_file, n, MIN_SEPARATION_M)
        else:
            spawn, yaw = grid_spawns(n, SPAWN_SPACING_M)
        truth = self.fleet.reset(spawn, yaw, config.seed, armed=False)
        home = self.fleet.home
        self.home = GeoPoint(home.lat_deg, home.lon_deg, home.alt_m)
        self._period_ticks = max(1, round(1.0 / (fleet_config.telemetry_hz * self.fleet.physics_dt_s)))
        self._selector = selectors.DefaultSelector()
        self.links: list[VehicleLink] = []
        self.transports: list[Transport] = []
        self.endpoints: list[VehicleEndpoint] = []
        self._home_ned = truth.pos_ned.copy()
        try:
            for i in range(n):
                self._add_vehicle(i, PERSONALITIES[config.personality](), base.for_instance(i, stride))
        except OSError:
            self._close_transports()
            raise
        self.ticks_run = 0
        self.late_ticks = 0
        self.lockstep_step = 0
        self._pending: dict[int, int] = {}  # vehicle index -> ticks requested for lockstep_step + 1
        self._pending_resets: dict[int, tuple[tuple[float, float, float, float], int]] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._after_period()

    def _add_vehicle(self, i: int, personality: Personality, spec: EndpointSpec) -> None:
        sysid = i + 1
        autopilot = self.fleet.vehicles[i].autopilot
        physics_hz = round(1.0 / self.fleet.physics_dt_s)
        params = ParamStore(personality, sysid, autopilot.params, {"SIM_RATE_HZ": physics_hz})
        if "MPC_THR_HOVER" in params.values and "hover_thrust_norm" in autopilot.params:
            params.values["MPC_THR_HOVER"] = float(autopilot.params["hover_thrust_norm"])
        flight = FlightLogic(personality, autopilot, params.values, float(-self._home_ned[i, 2]))
        telemetry = TelemetryBuilder(mavlink.MAVLink(None), self.home, self._home_ned[i])
        holder: list[Transport] = []
        link = VehicleLink(
            sysid, personality, flight, params, telemetry, self.config.signing_key,
            send=lambda data: holder[0].send(data),
            step_request=self._on_step_request if self.config.lockstep else None,
            reset_request=self._on_reset_request if self.config.lockstep else None,
        )  # fmt: skip
        try:
            transport = open_transport(spec, self._selector, link.receive)
        except OSError as exc:
            raise EndpointError(f"vehicle {sysid}'s endpoint {spec}: {exc.strerror or exc}") from exc
        holder.append(transport)
        pymavlink_url, mavsdk_url = client_urls(transport.spec)
        self.links.append(link)
        self.transports.append(transport)
        self.endpoints.append(VehicleEndpoint(sysid, pymavlink_url, mavsdk_url, transport.spec))

    # ---- lifecycle ----------------------------------------------------------------------------

    def start(self) -> "SitlFleet":
        self._thread = threading.Thread(target=self.run, name="uavnav-sitl", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._close_transports()

    def request_stop(self) -> None:
        """Ask :meth:`run` to return (safe from a signal handler)."""
        self._stop.set()

    def _close_transports(self) -> None:
        for transport in self.transports:
            with contextlib.suppress(OSError):
                transport.close()
        self.transports.clear()

    def __enter__(self) -> "SitlFleet":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---- the loop -----------------------------------------------------------------------------

    def run(self) -> None:
        """Run until :meth:`request_stop` or :meth:`stop`."""
        if self.config.lockstep:
            self._run_lockstep()
        else:
            self._run_realtime()

    def _run_realtime(self) -> None:
        dt = self.fleet.physics_dt_s
        speedup = self.config.speedup
        period = self._period_ticks
        t0 = time.perf_counter()
        done = 0
        while not self._stop.is_set():
            due = int((time.perf_counter() - t0) * speedup / dt)
            if (due - done) * dt / speedup > MAX_CATCH_UP_S:  # far behind: count, then re-anchor
                skipped = due - done - period
                self.late_ticks += skipped
                t0 += skipped * dt / speedup
                due = done + period
            while due - done >= period:
                if due - done >= 2 * period:
                    self.late_ticks += period
                self._advance_ticks(period)
                done += period
            next_wall = t0 + (done + period) * dt / speedup
            self._poll(max(0.0, next_wall - time.perf_counter()))

    def _run_lockstep(self) -> None:
        last_heartbeat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now - last_heartbeat >= 1.0:
                last_heartbeat = now
                for link in self.links:
                    link.send_heartbeat_now()
            self._poll(0.05)

    def _poll(self, timeout_s: float) -> None:
        for key, _ in self._selector.select(timeout_s):
            try:
                key.data()
            except Exception:  # a socket callback must never end the simulation
                continue

    def _after_period(self) -> None:
        truth = self.fleet.truth()
        dt = self._period_ticks * self.fleet.physics_dt_s
        for i, link in enumerate(self.links):
            try:
                snapshot = self._snapshot(truth, i)
                link.flight.update(self._view(truth, i, snapshot.sensors_ok))
                link.telemetry.battery.update(dt, bool(truth.armed[i]))
                link.stream(snapshot)
            except Exception:  # one vehicle's failure (e.g. a state gone NaN) must not stop the fleet
                link.counters.internal_errors += 1

    def _view(self, truth: FleetTruth, i: int, sensors_ok: bool) -> VehicleView:
        rel = truth.pos_ned[i] - self._home_ned[i]
        return VehicleView(
            time_s=truth.time_s,
            height_m=float(self._home_ned[i, 2] - truth.pos_ned[i, 2]),
            horizontal_from_home_m=float(np.hypot(rel[0], rel[1])),
            yaw_rad=float(truth.euler_rad[i, 2]),
            sensors_ok=sensors_ok,
            crashed=bool(truth.crashed[i]),
        )

    def _snapshot(self, truth: FleetTruth, i: int) -> Snapshot:
        readings = self.fleet.sensors(i)
        heading = readings.mag.heading_rad
        mag = np.array(
            [MAG_FIELD_GAUSS[0] * np.cos(heading), -MAG_FIELD_GAUSS[0] * np.sin(heading), MAG_FIELD_GAUSS[2]]
        )
        return Snapshot(
            time_s=truth.time_s,
            pos_ned=truth.pos_ned[i],
            vel_ned=truth.vel_ned[i],
            euler_rad=truth.euler_rad[i],
            rates_body=readings.imu.gyro_rad_s,
            accel_body=readings.imu.accel_m_s2,
            mag_body=mag,
            pressure_pa=float(readings.baro.pressure_pa),
            temperature_c=TEMPERATURE_C,
            gps_fix=bool(readings.gps.fix),
            landed=bool(truth.landed[i]),
            armed=bool(truth.armed[i]),
            crashed=bool(truth.crashed[i]),
            sensors_ok=not bool(truth.crashed[i]),
            gps=GpsFix(
                time_s=float(readings.gps.time_s),
                lat_deg=float(readings.gps.lat_deg),
                lon_deg=float(readings.gps.lon_deg),
                alt_m=float(readings.gps.alt_m),
                vel_ned=np.asarray(readings.gps.vel_ned_m_s, dtype=float),
            ),
        )

    def advance_periods(self, count: int) -> None:
        """Run ``count`` telemetry periods now, in the caller's thread (only while not started)."""
        if self._thread is not None:
            raise RuntimeError("advance_periods is for a SitlFleet that is not running its own loop")
        for _ in range(count):
            self._advance_ticks(self._period_ticks)

    def _advance_ticks(self, ticks: int) -> None:
        remaining = ticks
        while remaining > 0:
            chunk = min(remaining, self._period_ticks - self.ticks_run % self._period_ticks)
            self.fleet.advance(chunk)
            self.ticks_run += chunk
            remaining -= chunk
            if self.ticks_run % self._period_ticks == 0:
                self._after_period()

    # ---- lockstep -----------------------------------------------------------------------------

    def _on_step_request(self, step: int, ticks: int, link: VehicleLink) -> None:
        index = self.links.index(link)
        if step <= self.lockstep_step:
            link.ack_step(step, mavlink.MAV_RESULT_ACCEPTED)
            return
        expected = next(iter(self._pending.values()), ticks)
        if step != self.lockstep_step + 1 or ticks != expected:
            link.ack_step(self.lockstep_step, mavlink.MAV_RESULT_DENIED)
            return
        self._pending[index] = ticks
        if len(self._pending) < len(self.links):
            return
        self._pending.clear()
        truth = self.fleet.truth()  # setpoints received since the last period act from the start
        for i, other in enumerate(self.links):
            other.flight.update(self._view(truth, i, sensors_ok=not bool(truth.crashed[i])))
        self._advance_ticks(ticks)
        self.lockstep_step = step
        for other in self.links:
            other.ack_step(step, mavlink.MAV_RESULT_ACCEPTED)

    def _on_reset_request(
        self, pose: tuple[float, float, float, float], seed: int, link: VehicleLink
    ) -> None:
        index = self.links.index(link)
        if any(other_seed != seed for _, other_seed in self._pending_resets.values()):
            link.ack_reset(mavlink.MAV_RESULT_DENIED)
            return
        self._pending_resets[index] = (pose, seed)
        if len(self._pending_resets) < len(self.links):
            return
        poses = np.array([self._pending_resets[i][0] for i in range(len(self.links))])
        self._pending_resets.clear()
        self._pending.clear()
        truth = self.fleet.reset(poses[:, :3], poses[:, 3], seed, armed=True)
        self._home_ned = poses[:, :3].copy()
        self.ticks_run = 0
        self.lockstep_step = 0
        for i, other in enumerate(self.links):
            other.telemetry.move_home(self._home_ned[i])
            other.restart_streams(truth.time_s)
        self._after_period()
        for other in self.links:
            other.ack_reset(mavlink.MAV_RESULT_ACCEPTED)

    # ---- reporting ----------------------------------------------------------------------------

    def counters(self) -> list[dict[str, int]]:
        return [link.counters.as_dict() for link in self.links]

    def link_report(self) -> list[str]:
        """One line per vehicle: what its endpoint received, answered and could not send."""
        lines = []
        for link, transport in zip(self.links, self.transports, strict=False):
            c = link.counters
            handler_errors = c.by_type.get("handler_error", 0)
            lines.append(
                f"sysid={link.sysid} frames_in={c.frames} commands_in={c.by_type.get('COMMAND_LONG', 0)} "
                f"acks_out={c.acks_sent} tx_dropped={transport.tx_dropped} tx_errors={c.tx_errors} "
                f"handler_errors={handler_errors} bad_crc={c.bad_crc} internal_errors={c.internal_errors}"
            )
        return lines

    @property
    def sim_time_s(self) -> float:
        return self.fleet.time_s
