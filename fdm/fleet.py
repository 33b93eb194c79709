"""``fdm.Fleet``: N JSBSim quadcopters stepped in lockstep, with autopilots, sensors and contacts.

It satisfies ``uavnav.backend.FleetBackend`` structurally (``num_vehicles``, ``control_period_s``,
``reset``, ``step``, ``close``) and offers the finer control the MAVLink SITL endpoint needs
(``physics_dt_s``, ``advance``, ``truth``, ``sensors``, ``home``, ``vehicles[i].autopilot``).

Timing: physics (and the autopilot, inside JSBSim's FCS) at ``physics_hz``; collisions, crash
rules and the autopilot mode machine at ``telemetry_hz``; GPS fixes at ``gps_hz``; IMU, baro and
heading whenever :meth:`Fleet.sensors` is called. The vehicles do not interact physically, so
between two telemetry ticks each JSBSim instance is run on its own for the whole interval
(lockstep at telemetry granularity); the Python cost per physics tick is one ``run()`` call per
vehicle, which is what keeps the fleet near the bare JSBSim loop (``tools/bench_fleet.py``,
``docs/fdm.md``).

Frames: positions are local NED around ``home`` (the down axis is minus the height of the CG
above the ground, so a vehicle resting on its feet has a small negative z).
"""

import dataclasses
import math
from typing import Protocol

import jsbsim
import numpy as np

from fdm.airframes import Airframe, load_airframe
from fdm.autopilot import Autopilot, Mode, default_params
from fdm.collisions import CrashRules, new_contact_pairs, pair_contacts
from fdm.config import FleetConfig, default_fleet_config
from fdm.model import FT, new_fdm
from fdm.sensors import EARTH_RADIUS_M, Home, SensorReadings, SensorSuite, ned_to_geodetic

AIRBORNE_MARGIN_M = 0.05
SETTLE_TICKS = 40
JSBSIM_MILSPEC_TURBULENCE = 3

_STATE_PROPERTIES = (
    "position/lat-geod-deg",
    "position/long-gc-deg",
    "position/h-agl-ft",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "accelerations/a-pilot-x-ft_sec2",
    "accelerations/a-pilot-y-ft_sec2",
    "accelerations/a-pilot-z-ft_sec2",
)


class AttitudeSetpointsLike(Protocol):
    """What :meth:`Fleet.step` reads: ``uavnav.backend.AttitudeSetpoints`` fits (fdm cannot import it)."""

    @property
    def roll_rad(self) -> np.ndarray: ...
    @property
    def pitch_rad(self) -> np.ndarray: ...
    @property
    def yaw_rate_rad_s(self) -> np.ndarray: ...
    @property
    def climb_rate_m_s(self) -> np.ndarray: ...


_CHECK_PROPERTIES = (
    "position/lat-geod-deg",
    "position/long-gc-deg",
    "position/h-agl-ft",
    "velocities/v-down-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
)


@dataclasses.dataclass(frozen=True)
class FleetTruth:
    """The true state of N vehicles at one instant (arrays have the vehicle axis first)."""

    time_s: float
    pos_ned: np.ndarray  # (N, 3) m
    vel_ned: np.ndarray  # (N, 3) m/s
    euler_rad: np.ndarray  # (N, 3) roll, pitch, yaw
    rates_body: np.ndarray  # (N, 3) p, q, r rad/s
    specific_force_body: np.ndarray  # (N, 3) m/s^2, what an accelerometer measures
    crashed: np.ndarray  # (N,) bool, sticky until reset
    collided: np.ndarray  # (N,) bool, touching another vehicle at the last contact check
    landed: np.ndarray  # (N,) bool
    armed: np.ndarray  # (N,) bool
    modes: tuple[Mode, ...]

    @property
    def altitude_m(self) -> np.ndarray:
        """Height of the CG above the ground (N,), positive up."""
        return -self.pos_ned[:, 2]


@dataclasses.dataclass
class Vehicle:
    index: int
    fdm: jsbsim.FGFDMExec
    autopilot: Autopilot


class Fleet:
    """N vehicles of one airframe in lockstep; see the module docstring."""

    def __init__(self, num_vehicles: int, config: FleetConfig | None = None) -> None:
        if num_vehicles < 1:
            raise ValueError(f"num_vehicles must be >= 1, got {num_vehicles}")
        self.config = config if config is not None else default_fleet_config()
        self.airframe: Airframe = load_airframe(self.config.airframe)
        c = self.config
        self.home = Home(c.home_lat_deg, c.home_lon_deg, c.home_alt_m)
        self._dt = 1.0 / c.physics_hz
        self._telemetry_ticks = c.ticks_per(c.telemetry_hz)
        self._gps_ticks = c.ticks_per(c.sensors.gps_hz)
        self._control_ticks = c.ticks_per(c.control_hz)
        params = default_params()
        self.vehicles: list[Vehicle] = []
        for i in range(num_vehicles):
            fdm = new_fdm(self.airframe, self._dt)
            self.vehicles.append(Vehicle(i, fdm, Autopilot(fdm, self.airframe, params)))
        self._runs = [v.fdm.run for v in self.vehicles]
        self._tick = 0
        self._crashed = np.zeros(num_vehicles, dtype=bool)
        self._contacts = np.zeros((num_vehicles, num_vehicles), dtype=bool)
        self._descent = [0.0] * num_vehicles  # down speed at the previous check, m/s
        self.collision_events = 0
        self._sensors = SensorSuite(c.sensors, self.home, num_vehicles, seed=0)
        self._crash_rules = CrashRules(
            rest_height_m=self.airframe.rest_height_m,
            crash_speed_m_s=c.crash_speed_m_s,
            crash_tilt_rad=c.crash_tilt_rad,
            flip_tilt_rad=c.flip_tilt_rad,
            geofence_m=c.geofence_m,
        )
        # raw JSBSim state -> (north, east, down) m, NED velocity m/s, Euler, body rates, specific force
        lat_m = np.pi / 180.0 * EARTH_RADIUS_M
        self._state_offset = np.zeros(len(_STATE_PROPERTIES))
        self._state_offset[:2] = (self.home.lat_deg, self.home.lon_deg)
        self._state_scale = np.ones(len(_STATE_PROPERTIES))
        self._state_scale[:3] = (lat_m, lat_m * np.cos(np.radians(self.home.lat_deg)), -FT)
        self._state_scale[3:6] = FT
        self._state_scale[12:15] = FT
        self._bind_state_nodes()
        self._state: tuple[np.ndarray, ...] | None = None
        self._state_tick = -1
        self._state = self._read_state()

    # -- FleetBackend -------------------------------------------------------------------------

    @property
    def num_vehicles(self) -> int:
        return len(self.vehicles)

    @property
    def control_period_s(self) -> float:
        return self._control_ticks * self._dt

    @property
    def physics_dt_s(self) -> float:
        return self._dt

    @property
    def time_s(self) -> float:
        return self._tick * self._dt

    def reset(
        self,
        spawn_ned: np.ndarray,
        spawn_yaw_rad: np.ndarray,
        seed: int,
        armed: bool = True,
        *,
        spawn_roll_pitch_rad: np.ndarray | None = None,
    ) -> FleetTruth:
        """Place every vehicle at ``spawn_ned`` (N, 3) facing ``spawn_yaw_rad`` (N,).

        A spawn at or below the resting height puts the vehicle on its feet (armed and idle when
        ``armed``); a spawn higher up puts it in the air, armed and holding that altitude (with
        an optional initial roll and pitch, e.g. to test upset recovery). Sensors and turbulence
        are reseeded from ``seed``.
        """
        n = self.num_vehicles
        spawn_ned = np.asarray(spawn_ned, dtype=float).reshape(n, 3)
        spawn_yaw = np.asarray(spawn_yaw_rad, dtype=float).reshape(n)
        roll_pitch = np.zeros((n, 2))
        if spawn_roll_pitch_rad is not None:
            roll_pitch = np.asarray(spawn_roll_pitch_rad, dtype=float).reshape(n, 2)
        lat, lon, _ = ned_to_geodetic(self.home, spawn_ned)
        rest = self.airframe.rest_height_m
        airborne = -spawn_ned[:, 2] > rest + AIRBORNE_MARGIN_M
        seeds = np.random.SeedSequence([seed, 0xF1EE7]).generate_state(n)
        for i, vehicle in enumerate(self.vehicles):
            fdm = new_fdm(self.airframe, self._dt)
            vehicle.fdm = fdm
            height = -spawn_ned[i, 2] if airborne[i] else rest
            fdm["ic/lat-geod-deg"] = float(lat[i])
            fdm["ic/long-gc-deg"] = float(lon[i])
            fdm["ic/terrain-elevation-ft"] = self.home.alt_m / FT
            fdm["ic/h-agl-ft"] = height / FT
            fdm["ic/psi-true-rad"] = float(spawn_yaw[i])
            fdm["ic/phi-rad"] = float(roll_pitch[i, 0])
            fdm["ic/theta-rad"] = float(roll_pitch[i, 1])
            for axis in ("u", "v", "w"):
                fdm[f"ic/{axis}-fps"] = 0.0
            for axis in ("p", "q", "r"):
                fdm[f"ic/{axis}-rad_sec"] = 0.0
            fdm["atmosphere/randomseed"] = int(seeds[i]) % 2**31
            vehicle.autopilot.reset(fdm, armed=False, airborne_alt_m=None)
            if not fdm.run_ic():
                raise RuntimeError(f"JSBSim refused the initial conditions of vehicle {i}")
            self._apply_wind(fdm)  # after run_ic, which resets the atmosphere's winds
            if airborne[i]:
                vehicle.autopilot.reset(fdm, armed=True, airborne_alt_m=float(height))
            else:
                for _ in range(SETTLE_TICKS):
                    fdm.run()
                vehicle.autopilot.reset(fdm, armed=armed, airborne_alt_m=None)
        self._runs = [v.fdm.run for v in self.vehicles]
        self._bind_state_nodes()
        self._state_tick = -1
        self._tick = 0
        self._crashed[:] = False
        self._descent = [0.0] * n
        self.collision_events = 0
        self._sensors = SensorSuite(self.config.sensors, self.home, n, seed=seed)
        self._state = self._read_state()
        self._contacts = pair_contacts(self._state[0], 2 * self.config.collision_radius_m)
        self._telemetry_update()
        return self.truth()

    def step(self, setpoints: AttitudeSetpointsLike) -> FleetTruth:
        """Hold attitude + climb-rate setpoints (arrays (N,)) for one control period."""
        for i, vehicle in enumerate(self.vehicles):
            if not self._crashed[i]:
                vehicle.autopilot.set_attitude_target(
                    float(setpoints.roll_rad[i]),
                    float(setpoints.pitch_rad[i]),
                    float(setpoints.yaw_rate_rad_s[i]),
                    climb_rate_m_s=float(setpoints.climb_rate_m_s[i]),
                )
        self.advance(self._control_ticks)
        return self.truth()

    def close(self) -> None:
        self.vehicles.clear()
        self._runs.clear()

    # -- finer control (SITL) ----------------------------------------------------------------

    def advance(self, ticks: int) -> None:
        """Run every vehicle ``ticks`` physics ticks, stopping at each telemetry tick for checks."""
        remaining = int(ticks)
        period = self._telemetry_ticks
        while remaining > 0:
            chunk = min(remaining, period - self._tick % period)
            for run in self._runs:
                for _ in range(chunk):
                    run()
            self._tick += chunk
            remaining -= chunk
            if self._tick % period == 0:
                self._telemetry_update()

    def truth(self) -> FleetTruth:
        """The true state now (fresh arrays, the caller may keep or change them)."""
        pos, vel, euler, rates, force = (a.copy() for a in self._read_state())
        return FleetTruth(
            time_s=self.time_s,
            pos_ned=pos,
            vel_ned=vel,
            euler_rad=euler,
            rates_body=rates,
            specific_force_body=force,
            crashed=self._crashed.copy(),
            collided=np.any(self._contacts, axis=1),
            landed=np.array([v.autopilot.landed for v in self.vehicles]),
            armed=np.array([v.autopilot.armed for v in self.vehicles]),
            modes=tuple(v.autopilot.mode for v in self.vehicles),
        )

    def sensors(self, i: int) -> SensorReadings:
        """Sensor readings of vehicle ``i`` now (each carries its own timestamp; GPS lags)."""
        pos, _, euler, rates, force = self._read_state()
        return self._sensors.readings(i, self.time_s, rates[i], force[i], pos[i], float(euler[i, 2]))

    # -- internals -----------------------------------------------------------------------------

    def _apply_wind(self, fdm: jsbsim.FGFDMExec) -> None:
        wind = self.config.wind
        fdm["atmosphere/wind-north-fps"] = wind.north_m_s / FT
        fdm["atmosphere/wind-east-fps"] = wind.east_m_s / FT
        fdm["atmosphere/wind-down-fps"] = wind.down_m_s / FT
        if wind.turbulence == "milspec":
            fdm["atmosphere/turb-type"] = JSBSIM_MILSPEC_TURBULENCE
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = wind.wind_at_6m_m_s / FT
            fdm["atmosphere/turbulence/milspec/severity"] = wind.turbulence_severity
        else:
            fdm["atmosphere/turb-type"] = 0

    def _bind_state_nodes(self) -> None:
        """Property nodes of the truth, read directly (several times cheaper than ``fdm[name]``)."""
        self._fdms = [v.fdm for v in self.vehicles]
        self._state_nodes = [
            fdm.get_property_manager().get_node(name) for fdm in self._fdms for name in _STATE_PROPERTIES
        ]
        self._check_nodes = [
            fdm.get_property_manager().get_node(name) for fdm in self._fdms for name in _CHECK_PROPERTIES
        ]

    def _read_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Truth of every vehicle, converted to SI and NED in a few whole-array operations."""
        if self._state_tick == self._tick and self._state is not None:
            return self._state
        raw = np.array([node.get_double_value() for node in self._state_nodes]).reshape(
            len(self._fdms), len(_STATE_PROPERTIES)
        )
        raw -= self._state_offset
        raw *= self._state_scale
        raw[:, 8] = np.mod(raw[:, 8] + np.pi, 2 * np.pi) - np.pi  # yaw in [-pi, pi)
        self._state_tick = self._tick
        self._state = (raw[:, 0:3], raw[:, 3:6], raw[:, 6:9], raw[:, 9:12], raw[:, 12:15])
        return self._state

    def _telemetry_update(self) -> None:
        """Crash rules, contacts, the autopilots' mode machines and GPS fixes (telemetry rate).

        Reads only the six properties the checks need, as plain floats (the full truth is read
        when someone asks for it); see ``fdm.collisions`` for why this loop is scalar Python.
        """
        c = self.config
        values = [node.get_double_value() for node in self._check_nodes]
        n = self.num_vehicles
        lat0, lon0 = self.home.lat_deg, self.home.lon_deg
        m_per_lat, m_per_lon = self._state_scale[0], self._state_scale[1]
        newly = [False] * n
        positions = []
        for i in range(n):
            lat, lon, h_ft = values[6 * i : 6 * i + 3]
            positions.append(((lat - lat0) * m_per_lat, (lon - lon0) * m_per_lon, -h_ft * FT))
        if n > 1:
            contacts = pair_contacts(np.array(positions), 2 * c.collision_radius_m)
            self.collision_events += new_contact_pairs(self._contacts, contacts)
            self._contacts = contacts
            if c.collision_crashes:
                newly = contacts.any(axis=1).tolist()
        rules = self._crash_rules
        for i, vehicle in enumerate(self.vehicles):
            if self._crashed[i]:
                continue
            north, east, down = positions[i]
            v_down = values[6 * i + 3] * FT
            cos_tilt = math.cos(values[6 * i + 4]) * math.cos(values[6 * i + 5])
            altitude = -down
            if newly[i] or rules.crashed(altitude, self._descent[i], cos_tilt, north * north + east * east):
                self._crashed[i] = True
                vehicle.autopilot.mark_crashed()
            else:
                vehicle.autopilot.update(altitude, -v_down, math.acos(max(-1.0, min(1.0, cos_tilt))))
                if vehicle.autopilot.brakes:  # rare (hold, land): read what it needs directly
                    fdm = vehicle.fdm
                    vehicle.autopilot.brake(
                        fdm["velocities/v-north-fps"] * FT,
                        fdm["velocities/v-east-fps"] * FT,
                        fdm["attitude/psi-rad"],
                    )
            self._descent[i] = v_down
        if c.sensors_enabled and self._tick % self._gps_ticks == 0:
            _, vel, _, _, _ = self._read_state()
            self._sensors.sample_gps(self.time_s, np.array(positions), vel)
