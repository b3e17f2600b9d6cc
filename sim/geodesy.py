"""Local east/north plane <-> latitude/longitude around the scenario's origin, for the simulator.

A thin adapter over links/geodesy.py (azimuthal equidistant, pymap3d Vincenty), so the simulated
autopilots decode mission items with exactly the projection the ground side encodes them with, and
the scenario's default origin is the same as the ground side's. Horizontal only: altitude is handled
by the navigator as height above the origin.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from links.geodesy import DEFAULT_ORIGIN, GeodeticPoint, LocalFrame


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
    lat, lon, _alt = _frame(origin).to_geodetic(float(east_m), float(north_m))
    return LatLon(float(lat), float(lon))


def latlon_to_local(lat_deg: float, lon_deg: float, origin: GeoOrigin) -> EastNorth:
    east, north, _up = _frame(origin).to_local(float(lat_deg), float(lon_deg))
    return EastNorth(float(east), float(north))
