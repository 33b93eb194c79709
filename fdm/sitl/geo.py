"""Local NED metres <-> WGS-84 latitude/longitude around one origin (flat-earth tangent plane).

Accurate to centimetres over the few hundred metres a SITL fleet spans (not at the poles, where
east is undefined: homes there are refused by the command line); the ground station does
the inverse conversion to put every vehicle into the one mission frame (DESIGN.md).
"""

import math
from typing import NamedTuple

EARTH_RADIUS_M = 6378137.0


class GeoPoint(NamedTuple):
    lat_deg: float
    lon_deg: float
    alt_m: float  # above mean sea level


def ned_to_geo(origin: GeoPoint, north_m: float, east_m: float, down_m: float) -> GeoPoint:
    lat = origin.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = origin.lon_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(origin.lat_deg))))
    return GeoPoint(lat, math.remainder(lon, 360.0), origin.alt_m - down_m)  # across the antimeridian


def geo_to_ned(origin: GeoPoint, point: GeoPoint) -> tuple[float, float, float]:
    north = math.radians(point.lat_deg - origin.lat_deg) * EARTH_RADIUS_M
    dlon = math.remainder(point.lon_deg - origin.lon_deg, 360.0)
    east = math.radians(dlon) * EARTH_RADIUS_M * math.cos(math.radians(origin.lat_deg))
    return north, east, origin.alt_m - point.alt_m
