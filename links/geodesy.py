"""Latitude/longitude/altitude to and from the planner's local east/north plane around an origin.

The projection is azimuthal equidistant on the WGS-84 ellipsoid, computed with PROJ's geodesics (pyproj's
Geod, Karney's algorithm: exact to nanometres, and vectorised element by element): a point's local position
is its geodesic distance from the origin along its azimuth from the origin. (pymap3d's vectorised Vincenty,
used before, computed every point of an array wrong by up to 0.3 % as soon as one point of it lay on the
origin, and failed on several points of the equator: tests/links/test_geodesy.py keeps both cases.)

Why this and not a tangent (ENU) plane: the planner measures path lengths in the plane and
timing comes from length, so the projection should keep distances; azimuthal equidistant keeps every
distance from the origin exactly and distorts only the tangential scale, by about (d/R)^2/6 at distance
d, where an ENU plane shrinks radial distances by (d/R)^2/2, three times more.

Distortion over a 200 km area (stated and tested in tests/links/test_geodesy.py):
- inside 100 km of the origin (a 200 km wide disc) the scale error is at most 4.2e-5, so a 100 km path
  changes length by at most 4.2 m, 0.042 s at 100 m/s;
- in a 200 km x 200 km square centred on the origin (corners 141 km away) it is at most 8.4e-5.
That is well inside a rendezvous budget of tens of metres, and ground-side and vehicle-side code use the
same frame, so the error cancels between planning and flying except on the real Earth.

Altitude is passed through unchanged (it is not projected): up_m is the altitude above the origin's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import overload

import numpy as np
import numpy.typing as npt
from pyproj import Geod

from links.errors import LinksError


class GeodesyError(LinksError, ValueError):
    """A coordinate is outside the domain of the local frame (bad latitude, too far from the origin)."""


# Coordinates of many points at once: the frame's methods take and return these as well as scalars.
FloatArray = npt.NDArray[np.float64]

# The ellipsoid's geodesics; immutable, and PROJ's geodesic routines are reentrant.
_WGS84 = Geod(ellps="WGS84")

# Beyond this distance from the origin a flat local plane stops making sense for this application
# (scale error 1e-3 at ~490 km); refuse rather than silently distort.
MAX_RANGE_M = 500_000.0


@dataclass(frozen=True, slots=True)
class GeodeticPoint:
    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


@dataclass(frozen=True, slots=True)
class LocalPoint:
    east_m: float
    north_m: float
    up_m: float = 0.0


# Used when a plan file gives no origin. A round point on the equator, so plans made without one are
# still reproducible; real operations should always give the origin.
DEFAULT_ORIGIN = GeodeticPoint(lat_deg=0.0, lon_deg=0.0, alt_m=0.0)


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """The local plane around an origin. Methods take and return scalars or numpy arrays."""

    origin: GeodeticPoint = DEFAULT_ORIGIN

    def __post_init__(self) -> None:
        if not (math.isfinite(self.origin.lat_deg) and -89.0 <= self.origin.lat_deg <= 89.0):
            raise GeodesyError(f"origin latitude must be within [-89, 89] deg, got {self.origin.lat_deg}")
        if not math.isfinite(self.origin.lon_deg):
            raise GeodesyError(f"origin longitude must be finite, got {self.origin.lon_deg}")

    @overload
    def to_local(self, lat_deg: float, lon_deg: float, alt_m: float = 0.0) -> tuple[float, float, float]: ...

    @overload
    def to_local(
        self, lat_deg: FloatArray, lon_deg: FloatArray, alt_m: float | FloatArray = 0.0
    ) -> tuple[FloatArray, FloatArray, FloatArray]: ...

    def to_local(
        self, lat_deg: float | FloatArray, lon_deg: float | FloatArray, alt_m: float | FloatArray = 0.0
    ) -> tuple[float | FloatArray, float | FloatArray, float | FloatArray]:
        """(east_m, north_m, up_m) of geodetic points; arrays in, arrays out."""
        lat = np.asarray(lat_deg, dtype=float)
        lon = np.asarray(lon_deg, dtype=float)
        if np.any(~np.isfinite(lat)) or np.any(np.abs(lat) > 90.0):
            raise GeodesyError(f"latitude must be within [-90, 90] deg, got {lat_deg}")
        origin_lat, origin_lon = np.broadcast_arrays(
            np.full(lat.shape, self.origin.lat_deg), np.full(lon.shape, self.origin.lon_deg)
        )
        azimuth_deg, _back_deg, range_m = _WGS84.inv(origin_lon, origin_lat, lon, lat)
        range_m = np.asarray(range_m, dtype=float)
        if np.any(range_m > MAX_RANGE_M):
            raise GeodesyError(
                f"point is {float(np.max(range_m)) / 1000:.0f} km from the origin; the local plane is only "
                f"valid within {MAX_RANGE_M / 1000:.0f} km: choose an origin nearer the operation"
            )
        azimuth_rad = np.radians(np.asarray(azimuth_deg, dtype=float))
        east = range_m * np.sin(azimuth_rad)
        north = range_m * np.cos(azimuth_rad)
        up = np.asarray(alt_m, dtype=float) - self.origin.alt_m
        return _scalar_or_array(east), _scalar_or_array(north), _scalar_or_array(up + 0.0 * east)

    def range_m(self, lat_deg: FloatArray, lon_deg: FloatArray) -> FloatArray:
        """Each point's geodesic distance from the origin, in metres (the local plane holds those within
        MAX_RANGE_M)."""
        lat = np.asarray(lat_deg, dtype=float)
        lon = np.asarray(lon_deg, dtype=float)
        origin_lat, origin_lon = np.broadcast_arrays(
            np.full(lat.shape, self.origin.lat_deg), np.full(lon.shape, self.origin.lon_deg)
        )
        _azimuth_deg, _back_deg, range_m = _WGS84.inv(origin_lon, origin_lat, lon, lat)
        return np.asarray(range_m, dtype=float)

    @overload
    def to_geodetic(self, east_m: float, north_m: float, up_m: float = 0.0) -> tuple[float, float, float]: ...

    @overload
    def to_geodetic(
        self, east_m: FloatArray, north_m: FloatArray, up_m: float | FloatArray = 0.0
    ) -> tuple[FloatArray, FloatArray, FloatArray]: ...

    def to_geodetic(
        self, east_m: float | FloatArray, north_m: float | FloatArray, up_m: float | FloatArray = 0.0
    ) -> tuple[float | FloatArray, float | FloatArray, float | FloatArray]:
        """(lat_deg, lon_deg, alt_m) of local points; arrays in, arrays out."""
        east = np.asarray(east_m, dtype=float)
        north = np.asarray(north_m, dtype=float)
        range_m = np.hypot(east, north)
        if np.any(range_m > MAX_RANGE_M):
            raise GeodesyError(
                f"local point is {float(np.max(range_m)) / 1000:.0f} km from the origin; the local plane "
                f"is only valid within {MAX_RANGE_M / 1000:.0f} km"
            )
        lat, lon = reckon(self.origin, east, north)
        alt = np.asarray(up_m, dtype=float) + self.origin.alt_m
        return _scalar_or_array(lat), _scalar_or_array(lon), _scalar_or_array(alt + 0.0 * range_m)

    def point_to_local(self, point: GeodeticPoint) -> LocalPoint:
        east, north, up = self.to_local(point.lat_deg, point.lon_deg, point.alt_m)
        return LocalPoint(east, north, up)

    def point_to_geodetic(self, point: LocalPoint) -> GeodeticPoint:
        lat, lon, alt = self.to_geodetic(point.east_m, point.north_m, point.up_m)
        return GeodeticPoint(lat, lon, alt)


def reckon(origin: GeodeticPoint, east_m: npt.ArrayLike, north_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(lat_deg, lon_deg) arrays of local points, with no range guard: LocalFrame.to_geodetic guards it; the
    simulator, whose aircraft may fly anywhere, needs a conversion that never refuses. Longitudes are kept
    within 180 degrees of the origin's."""
    east = np.asarray(east_m, dtype=float)
    north = np.asarray(north_m, dtype=float)
    azimuth_deg = np.degrees(np.arctan2(east, north))
    origin_lat = np.full(azimuth_deg.shape, origin.lat_deg)
    origin_lon = np.full(azimuth_deg.shape, origin.lon_deg)
    lon, lat, _back_deg = _WGS84.fwd(origin_lon, origin_lat, azimuth_deg, np.hypot(east, north))
    lon = (np.asarray(lon, dtype=float) - origin.lon_deg + 180.0) % 360.0 - 180.0 + origin.lon_deg
    return np.asarray(lat, dtype=float), lon


def _scalar_or_array(value: npt.ArrayLike) -> float | FloatArray:
    array = np.asarray(value, dtype=float)
    return float(array) if array.ndim == 0 else array
