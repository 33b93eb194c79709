"""Fleet configuration: frozen dataclasses loaded strictly from YAML (``fdm/data/fleet.yaml``).

``fdm`` must not import ``uavnav``, so this is a small loader of its own: unknown keys, wrong
types and bad values raise :class:`~fdm.errors.FdmConfigError` with one line naming the file,
the key, the value and what was expected. Rates are checked here, at start-up.
"""

import dataclasses
import types
import typing
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml

from fdm.errors import FdmConfigError
from fdm.sensors import SensorConfig

MIN_AUTOPILOT_HZ = 200.0


@dataclasses.dataclass(frozen=True)
class WindConfig:
    north_m_s: float = 0.0
    east_m_s: float = 0.0
    down_m_s: float = 0.0
    turbulence: Literal["none", "milspec"] = "none"
    turbulence_severity: int = 3
    wind_at_6m_m_s: float = 3.0


@dataclasses.dataclass(frozen=True)
class FleetConfig:
    airframe: str = "mavic"
    physics_hz: float = 200.0
    telemetry_hz: float = 20.0
    control_hz: float = 10.0
    home_lat_deg: float = 47.397742
    home_lon_deg: float = 8.545594
    home_alt_m: float = 488.0
    collision_radius_m: float = 0.2
    collision_crashes: bool = False
    crash_speed_m_s: float = 3.0
    crash_tilt_rad: float = 1.2
    flip_tilt_rad: float = 2.0
    geofence_m: float = 1000.0
    sensors_enabled: bool = True
    sensors: SensorConfig = dataclasses.field(default_factory=SensorConfig)
    wind: WindConfig = dataclasses.field(default_factory=WindConfig)

    def __post_init__(self) -> None:
        check_rates(self)

    def ticks_per(self, hz: float) -> int:
        """Physics ticks in one period of a rate that divides the physics rate."""
        return round(self.physics_hz / hz)


def _divides(low: float, high: float) -> bool:
    ratio = high / low
    return low > 0 and ratio >= 1 and abs(ratio - round(ratio)) < 1e-9


def check_rates(config: FleetConfig) -> None:
    """physics >= telemetry >= control >= ..., each a divisor of the one above; GPS divides telemetry."""
    if config.physics_hz < MIN_AUTOPILOT_HZ:
        raise FdmConfigError(
            f"key 'physics_hz': got {config.physics_hz}, expected >= {MIN_AUTOPILOT_HZ:g} "
            "(the autopilot runs at the physics rate)"
        )
    chain = (
        ("telemetry_hz", config.telemetry_hz, "physics_hz", config.physics_hz),
        ("control_hz", config.control_hz, "telemetry_hz", config.telemetry_hz),
        ("sensors.gps_hz", config.sensors.gps_hz, "telemetry_hz", config.telemetry_hz),
    )
    for key, low, above, high in chain:
        if not _divides(low, high):
            raise FdmConfigError(f"key '{key}': got {low}, expected a rate that divides {above}={high}")


def _convert(value: Any, kind: Any, key: str, source: str) -> Any:
    origin = typing.get_origin(kind)
    if dataclasses.is_dataclass(kind):
        if not isinstance(value, dict):
            raise FdmConfigError(f"{source}: key '{key}': got {value!r}, expected a mapping")
        return _build(kind, value, source, prefix=f"{key}.")
    if origin is Literal:
        if value not in typing.get_args(kind):
            allowed = " | ".join(map(str, typing.get_args(kind)))
            raise FdmConfigError(f"{source}: key '{key}': got {value!r}, expected one of {allowed}")
        return value
    if origin is types.UnionType:
        raise TypeError(f"unsupported field type {kind}")
    if kind is bool:
        if not isinstance(value, bool):
            raise FdmConfigError(f"{source}: key '{key}': got {value!r}, expected true or false")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise FdmConfigError(f"{source}: key '{key}': got {value!r}, expected an integer")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise FdmConfigError(f"{source}: key '{key}': got {value!r}, expected a number")
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise FdmConfigError(f"{source}: key '{key}': got {value!r}, expected a string")
        return value
    raise TypeError(f"unsupported field type {kind}")


def _build(schema: type, data: dict[str, Any], source: str, prefix: str = "") -> Any:
    hints = typing.get_type_hints(schema)
    fields = {f.name for f in dataclasses.fields(schema)}
    for key in data:
        if key not in fields:
            raise FdmConfigError(
                f"{source}: unknown key '{prefix}{key}', expected one of {', '.join(sorted(fields))}"
            )
    values = {key: _convert(value, hints[key], f"{prefix}{key}", source) for key, value in data.items()}
    try:
        return schema(**values)
    except FdmConfigError as error:
        raise FdmConfigError(f"{source}: {error}") from None


def fleet_config_from_mapping(data: dict[str, Any], source: str = "fleet config") -> FleetConfig:
    if not isinstance(data, dict):
        raise FdmConfigError(f"{source}: expected a mapping of keys, got {type(data).__name__}")
    return _build(FleetConfig, data, source)


def load_fleet_config(path: str | Path) -> FleetConfig:
    """Load a fleet config file; every key is optional (defaults as in ``fdm/data/fleet.yaml``)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise FdmConfigError(f"{path}: cannot read ({error.strerror})") from None
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as error:
        raise FdmConfigError(f"{path}: not valid YAML ({str(error).splitlines()[0]})") from None
    return fleet_config_from_mapping(data, str(path))


def default_fleet_config() -> FleetConfig:
    text = resources.files("fdm.data").joinpath("fleet.yaml").read_text(encoding="utf-8")
    return fleet_config_from_mapping(yaml.safe_load(text), "fdm/data/fleet.yaml")
