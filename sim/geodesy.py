"""Local east/north plane <-> WGS84 latitude/longitude around a configured origin.

Kept small on purpose so it can be swapped for links/geodesy.py (written the same way, with
pymap3d's ENU conversions) once both sides share one module. Horizontal only: east/north are the ENU
coordinates of the point *at the origin's altitude* (not of the tangent-plane point, which at 50 km
lies 200 m above the ellipsoid). That makes the round trip local -> lat/lon -> local exact to well
under a millimetre at any range, whoever does the reverse step with pymap3d at the origin altitude.
"""

from __future__ import annotations

from dataclasses import dataclass

import pymap3d

# A documented default so scenarios without an "origin" still map somewhere sensible (PX4's SITL home,
# Zurich). Any origin works; both ends of a link must agree on it.
DEFAULT_ORIGIN_LAT_DEG = 47.397742
DEFAULT_ORIGIN_LON_DEG = 8.545594
DEFAULT_ORIGIN_ALT_M = 488.0


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    lat_deg: float = DEFAULT_ORIGIN_LAT_DEG
    lon_deg: float = DEFAULT_ORIGIN_LON_DEG
    alt_m: float = DEFAULT_ORIGIN_ALT_M


@dataclass(frozen=True, slots=True)
class LatLon:
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True, slots=True)
class EastNorth:
    east_m: float
    north_m: float


def local_to_latlon(east_m: float, north_m: float, origin: GeoOrigin) -> LatLon:
    # Drop the tangent-plane point back to the origin's altitude: one correction of "up" is enough,
    # the residual is ~(range/earth radius)^2 times the drop.
    up_m = 0.0
    for _ in range(2):
        lat, lon, alt = pymap3d.enu2geodetic(east_m, north_m, up_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
        up_m -= alt - origin.alt_m
    return LatLon(float(lat), float(lon))


def latlon_to_local(lat_deg: float, lon_deg: float, origin: GeoOrigin) -> EastNorth:
    east, north, _up = pymap3d.geodetic2enu(lat_deg, lon_deg, origin.alt_m, origin.lat_deg, origin.lon_deg,
                                            origin.alt_m)
    return EastNorth(float(east), float(north))
