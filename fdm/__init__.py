"""Vehicle side: JSBSim quadcopter model, autopilot, sensors, in-process fleet, MAVLink SITL endpoint."""

from fdm.config import FleetConfig, WindConfig, load_fleet_config
from fdm.errors import FdmConfigError
from fdm.fleet import Fleet, FleetTruth

__all__ = ["FdmConfigError", "Fleet", "FleetConfig", "FleetTruth", "WindConfig", "load_fleet_config"]
