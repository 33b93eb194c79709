"""Global (WGS-84 lat/lon/alt) to the mission's local NED frame and back.

A fleet shares one frame: the mission origin. Each vehicle's GPS fix is converted into it, because
every real vehicle has its own home and EKF origin (DESIGN.md, frames). Over a few hundred metres an
equirectangular projection on the WGS-84 ellipsoid's local radii is accurate to millimetres.
"""

import dataclasses
import math

import numpy as np

_EQUATORIAL_RADIUS_M = 6378137.0
_FLATTENING = 1.0 / 298.257223563
_E2 = _FLATTENING * (2.0 - _FLATTENING)


@dataclasses.dataclass(frozen=True)
class GeoOrigin:
    """The mission origin: latitude and longitude in degrees, altitude in metres (AMSL)."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    @property
    def _radii_m(self) -> tuple[float, float]:
        """(north, east) metres per radian at the origin (meridian and prime-vertical radii)."""
        sin_lat = math.sin(math.radians(self.lat_deg))
        denom = 1.0 - _E2 * sin_lat * sin_lat
        meridian = _EQUATORIAL_RADIUS_M * (1.0 - _E2) / denom**1.5
        prime_vertical = _EQUATORIAL_RADIUS_M / math.sqrt(denom)
        return meridian, prime_vertical * math.cos(math.radians(self.lat_deg))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """The NED position (3,) in metres of a global position."""
        north_per_rad, east_per_rad = self._radii_m
        north = math.radians(lat_deg - self.lat_deg) * north_per_rad
        east = math.radians(lon_deg - self.lon_deg) * east_per_rad
        return np.array([north, east, self.alt_m - alt_m])

    def to_global(self, ned: np.ndarray) -> tuple[float, float, float]:
        """The (lat_deg, lon_deg, alt_m) of a NED position in metres."""
        north_per_rad, east_per_rad = self._radii_m
        lat = self.lat_deg + math.degrees(float(ned[0]) / north_per_rad)
        lon = self.lon_deg + math.degrees(float(ned[1]) / east_per_rad)
        return lat, lon, self.alt_m - float(ned[2])
