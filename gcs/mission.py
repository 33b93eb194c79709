"""The mission file: who flies, where to, under which limits; validated before anything flies.

Loaded with :func:`uavnav.config.load_config`, so a wrong key or value is one line naming the file,
the key, the value and what was expected. Cross-field rules (duplicate system ids, targets outside
the geofence, a target and a connection given twice) are checked here too; the policy fit (a model
for this many agents) is checked by :mod:`gcs.policy_choice` before any link opens.
"""

import dataclasses
import enum
from pathlib import Path

import numpy as np

from gcs.geo import GeoOrigin
from uavnav.config import InvalidValue, load_config, setting

SITL = "sitl"
AUTO_POLICY = "auto"
_PYMAVLINK_SCHEMES = ("tcp:", "tcpin:", "udp:", "udpin:", "udpout:", "udpbcast:", "/dev/", "COM")


class EndAction(enum.Enum):
    """What every vehicle does once the mission is over."""

    HOVER = "hover"
    LAND = "land"


class LinkBackend(enum.Enum):
    """The client library that talks to one vehicle."""

    PYMAVLINK = "pymavlink"
    MAVSDK = "mavsdk"


class Personality(enum.Enum):
    """The autopilot a local SITL fleet imitates."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"


@dataclasses.dataclass(frozen=True)
class OriginConfig:
    lat: float = setting(ge=-90.0, le=90.0)
    lon: float = setting(ge=-180.0, le=180.0)
    alt: float = 0.0


@dataclasses.dataclass(frozen=True)
class TargetConfig:
    """Exactly one of ``ned_m`` ([north, east] or [north, east, down] from the origin, metres)
    or ``lat_lon_alt`` ([deg, deg, m AMSL]). Without a down/alt the target sits at cruise altitude."""

    ned_m: tuple[float, ...] | None = None
    lat_lon_alt: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if (self.ned_m is None) == (self.lat_lon_alt is None):
            raise InvalidValue("ned_m", self.ned_m, "exactly one of 'ned_m' or 'lat_lon_alt'")
        if self.ned_m is not None and len(self.ned_m) not in (2, 3):
            raise InvalidValue("ned_m", list(self.ned_m), "[north, east] or [north, east, down] in metres")


@dataclasses.dataclass(frozen=True)
class VehicleConfig:
    """One vehicle. ``connection`` is a pymavlink URL (``tcp:HOST:PORT``, ``udpin:HOST:PORT``,
    ``udpout:HOST:PORT``; for MAVSDK ``udp://:14540`` style) or ``sitl`` for the local fleet."""

    name: str
    system_id: int = setting(ge=1, le=254)
    target: TargetConfig
    connection: str = SITL
    backend: LinkBackend = LinkBackend.PYMAVLINK
    signing_key: str | None = None
    spawn_ned_m: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("-", "").replace("_", "").isalnum():
            raise InvalidValue("name", self.name, "a non-empty name of letters, digits, '-' or '_'")
        if self.connection != SITL:
            if self.backend is LinkBackend.MAVSDK and "://" not in self.connection:
                raise InvalidValue(
                    "connection", self.connection, "a MAVSDK URL such as udpin://0.0.0.0:14540"
                )
            pymavlink_url = self.connection.startswith(_PYMAVLINK_SCHEMES) and "://" not in self.connection
            if self.backend is LinkBackend.PYMAVLINK and not pymavlink_url:
                raise InvalidValue(
                    "connection",
                    self.connection,
                    "'sitl' or a pymavlink URL (tcp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT, serial)",
                )


@dataclasses.dataclass(frozen=True)
class GeofenceConfig:
    """A box around the origin: |north|, |east| <= half_width_m, altitude (up) within [min, max].

    The floor (``min_alt_m``) can be left out: the GCS applies it only once a vehicle has climbed
    to cruise, as ArduPilot enables its fence floor only once a vehicle has reached it after
    takeoff. On the ground and in the climb a vehicle's height estimate is not settled yet, and a
    floor just below the ground would otherwise be "left" by a vehicle that is standing on it.
    """

    half_width_m: float = setting(6.0, gt=0.0)
    max_alt_m: float = setting(3.0, gt=0.0)
    min_alt_m: float = setting(-0.5, le=0.0)

    def contains(self, ned: np.ndarray, with_floor: bool = True) -> bool:
        altitude = -float(ned[2])
        horizontal = bool(np.all(np.abs(np.asarray(ned[:2])) <= self.half_width_m))
        above_floor = altitude >= self.min_alt_m or not with_floor
        return horizontal and above_floor and altitude <= self.max_alt_m


@dataclasses.dataclass(frozen=True)
class TimeoutsConfig:
    """Seconds (mission time: wall time times the SITL speedup) and retry counts."""

    connect_s: float = setting(30.0, gt=0.0)
    healthy_s: float = setting(30.0, gt=0.0)
    command_ack_s: float = setting(1.0, gt=0.0)
    command_retries: int = setting(8, ge=0)  # 9 tries: 0.36^9 ~ 1e-4 failure on a 20 %-loss link
    ascent_s: float = setting(20.0, gt=0.0)
    reach_s: float = setting(90.0, gt=0.0)
    hover_s: float = setting(3.0, ge=0.0)
    land_s: float = setting(20.0, gt=0.0)
    link_lost_s: float = setting(3.0, gt=0.0)


@dataclasses.dataclass(frozen=True)
class GuardConfig:
    """The GCS's last-resort brake under the policy (:mod:`gcs.guard`)."""

    enabled: bool = True
    buffer_m: float = setting(0.3, ge=0.0)  # a predicted path keeps min_separation_m plus this
    fence_margin_m: float = setting(0.5, ge=0.0)  # a stopping point keeps this far inside the fence


@dataclasses.dataclass(frozen=True)
class EkfConfig:
    """Estimator settings that depend on the vehicles' sensors."""

    gps_latency_s: float = setting(0.0, ge=0.0, le=1.0)  # how old a GPS fix is when it arrives


def local_sitl_endpoint(personality: Personality, port: int) -> str:
    """Vehicle 0's side of a local fleet on ``port`` (``uavnav sitl --endpoint``): ArduPilot SITL
    serves TCP, PX4 SITL sends UDP to the ground station."""
    kind = "tcp" if personality is Personality.ARDUPILOT else "udpout"
    return f"{kind}:127.0.0.1:{port}"


@dataclasses.dataclass(frozen=True)
class SitlConfig:
    """The local fleet started for ``connection: sitl`` vehicles (``uavnav sitl`` as a subprocess)."""

    personality: Personality = Personality.ARDUPILOT
    speedup: float = setting(1.0, gt=0.0)
    seed: int = 0
    endpoint: str | None = None  # vehicle 0's side, as `uavnav sitl --endpoint`; None: the SITL default


@dataclasses.dataclass(frozen=True)
class MissionConfig:
    origin: OriginConfig
    vehicles: tuple[VehicleConfig, ...]
    cruise_alt_m: float = setting(1.0, gt=0.0)
    policy: str = AUTO_POLICY
    use_safety_layer: bool = True
    latency_compensation: bool = True  # lead the policy's positions by each link's round trip
    control_hz: float = setting(10.0, gt=0.0, le=50.0)
    policy_hz: float | None = setting(None, gt=0.0, le=50.0)  # None: the rate the model was trained at
    reach_radius_m: float = setting(0.3, gt=0.0)
    min_separation_m: float = setting(0.5, gt=0.0)
    geofence: GeofenceConfig = GeofenceConfig()
    timeouts: TimeoutsConfig = TimeoutsConfig()
    ekf: EkfConfig = EkfConfig()
    guard: GuardConfig = GuardConfig()
    end_action: EndAction = EndAction.LAND
    signing_key: str | None = None
    sitl: SitlConfig | None = None

    def __post_init__(self) -> None:
        if not self.vehicles:
            raise InvalidValue("vehicles", [], "a list of at least one vehicle")
        if self.cruise_alt_m > self.geofence.max_alt_m:
            raise InvalidValue("cruise_alt_m", self.cruise_alt_m, "an altitude inside the geofence")
        seen_ids: dict[int, str] = {}
        seen_names: set[str] = set()
        for index, vehicle in enumerate(self.vehicles):
            if vehicle.system_id in seen_ids:
                raise InvalidValue(
                    f"vehicles[{index}].system_id",
                    vehicle.system_id,
                    f"a system id not already used by vehicle '{seen_ids[vehicle.system_id]}'",
                )
            seen_ids[vehicle.system_id] = vehicle.name
            if vehicle.name in seen_names:
                raise InvalidValue(f"vehicles[{index}].name", vehicle.name, "a name unique in the mission")
            seen_names.add(vehicle.name)
            if vehicle.backend is LinkBackend.MAVSDK and (vehicle.signing_key or self.signing_key):
                raise InvalidValue(
                    f"vehicles[{index}].backend",
                    "mavsdk",
                    "backend 'pymavlink' for a signed link (signing_key)",
                )
            target = self.target_ned(index)
            if not self.geofence.contains(target):
                raise InvalidValue(
                    f"vehicles[{index}].target",
                    [round(float(v), 3) for v in target],
                    f"a target inside the geofence (|north|, |east| <= {self.geofence.half_width_m:g} m, "
                    f"altitude {self.geofence.min_alt_m:g}..{self.geofence.max_alt_m:g} m)",
                )

    @property
    def num_vehicles(self) -> int:
        return len(self.vehicles)

    @property
    def geo_origin(self) -> GeoOrigin:
        return GeoOrigin(self.origin.lat, self.origin.lon, self.origin.alt)

    def target_ned(self, index: int) -> np.ndarray:
        """Vehicle ``index``'s target (3,) in the mission NED frame, metres."""
        target = self.vehicles[index].target
        if target.lat_lon_alt is not None:
            return self.geo_origin.to_ned(*target.lat_lon_alt)
        assert target.ned_m is not None
        down = target.ned_m[2] if len(target.ned_m) == 3 else -self.cruise_alt_m
        return np.array([target.ned_m[0], target.ned_m[1], down], dtype=float)

    def targets_ned(self) -> np.ndarray:
        return np.stack([self.target_ned(i) for i in range(self.num_vehicles)])

    def uses_sitl(self) -> bool:
        return any(v.connection == SITL for v in self.vehicles)


def load_mission(path: str | Path) -> MissionConfig:
    """Read and validate a mission file; a bad one raises a one-line ConfigError."""
    return load_config(path, MissionConfig)
