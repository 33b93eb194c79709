"""Fleet backends the CLI layer builds for the 3D world (only uavnav/commands may import fdm)."""

from typing import Any

from uavnav.errors import ConfigError


def fleet_config_for(config: Any) -> Any:
    """The ``fdm.FleetConfig`` matching a :class:`uavnav.envs.fleet.FleetEnvConfig`."""
    from fdm import FdmConfigError, FleetConfig, WindConfig

    try:
        return FleetConfig(
            airframe=config.airframe,
            physics_hz=config.physics_hz,
            telemetry_hz=config.telemetry_hz,
            control_hz=config.control_hz,
            collision_radius_m=config.collision_distance_m / 2.0,
            sensors_enabled=config.sensors,
            wind=WindConfig(
                north_m_s=config.wind_north_m_s,
                east_m_s=config.wind_east_m_s,
                turbulence=config.turbulence,
                turbulence_severity=config.turbulence_severity,
            ),
        )
    except FdmConfigError as error:
        raise ConfigError(f"fleet world: {error}") from None


def make_inprocess_fleet(config: Any) -> Any:
    """An ``fdm.Fleet`` of ``config.num_agents`` JSBSim vehicles for a ``FleetEnvConfig`` (wrapped in
    ``gcs.estimated_fleet.EstimatedFleet`` when the world observes through the EKF)."""
    from fdm import FdmConfigError, Fleet

    fleet_config = fleet_config_for(config)
    try:
        fleet = Fleet(config.num_agents, fleet_config)
    except FdmConfigError as error:
        raise ConfigError(f"fleet world: {error}") from None
    if config.observations != "ekf":
        return fleet
    from gcs.ekf import EkfNoise
    from gcs.estimated_fleet import EstimatedFleet

    # the fixes' age is known to the estimator, as the shipped missions tell the GCS (ekf.gps_latency_s)
    noise = EkfNoise(gps_latency_s=fleet_config.sensors.gps_latency_s)
    return EstimatedFleet(fleet, config.control_hz, config.telemetry_hz, noise)


def make_mavlink_fleet(config: Any, urls: list[str]) -> Any:
    """A ``gcs`` MAVLink fleet backend over a running ``uavnav sitl --lockstep`` fleet at ``urls``
    (one pymavlink URL per vehicle, in system id order, as ``uavnav sitl`` prints them)."""
    from gcs.link import CommandError, LinkError
    from gcs.mavlink_backend import LockstepError, MavlinkFleetBackend

    if len(urls) != config.num_agents:
        raise ConfigError(f"--mavlink: {len(urls)} vehicle URLs for a world of {config.num_agents} agents")
    try:
        return MavlinkFleetBackend(urls, config.control_hz, config.physics_hz, config.telemetry_hz)
    except (CommandError, LinkError, LockstepError, ValueError) as error:
        raise ConfigError(f"--mavlink: {error}") from None
