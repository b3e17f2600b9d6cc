"""Local east/north plane <-> latitude/longitude around the scenario's origin, for the simulator.

A thin adapter over links/geodesy.py (azimuthal equidistant, pymap3d Vincenty), so the simulated
autopilots decode mission items with exactly the projection the ground side encodes them with, and
the scenario's default origin is the same as the ground side's. Horizontal only: altitude is handled
by the navigator as height above the origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from pymap3d import vincenty

from links.geodesy import DEFAULT_ORIGIN, GeodesyError, GeodeticPoint, LocalFrame


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    lat_deg: float = DEFAULT_ORIGIN.lat_deg
    lon_deg: float = DEFAULT_ORIGIN.lon_deg
    alt_m: float = DEFAULT_ORIGIN.alt_m


@dataclass(frozen=True, slots=True)
class LatLon:
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True, slots=True)
class EastNorth:
    east_m: float
    north_m: float


@lru_cache(maxsize=16)
def _frame(origin: GeoOrigin) -> LocalFrame:
    return LocalFrame(GeodeticPoint(origin.lat_deg, origin.lon_deg, origin.alt_m))


def local_to_latlon(east_m: float, north_m: float, origin: GeoOrigin) -> LatLon:
    """Never refuses: an aircraft that has flown beyond the local frame's range still reports a position.

    Past links.geodesy's range guard the same azimuthal-equidistant formula is applied directly (a
    simulated vehicle flies wherever its course takes it; only planning inputs need the guard).
    """
    try:
        lat, lon, _alt = _frame(origin).to_geodetic(float(east_m), float(north_m))
    except GeodesyError:
        azimuth_deg = math.degrees(math.atan2(east_m, north_m)) % 360.0
        lat, lon = vincenty.vreckon(origin.lat_deg, origin.lon_deg, math.hypot(east_m, north_m), azimuth_deg)
        lon = (float(lon) - origin.lon_deg + 180.0) % 360.0 - 180.0 + origin.lon_deg
    return LatLon(float(lat), float(lon))


def latlon_to_local(lat_deg: float, lon_deg: float, origin: GeoOrigin) -> EastNorth:
    east, north, _up = _frame(origin).to_local(float(lat_deg), float(lon_deg))
    return EastNorth(float(east), float(north))
