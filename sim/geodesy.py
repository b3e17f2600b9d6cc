"""Where a simulated vehicle is, in latitude/longitude, wherever it has flown.

The simulator uses links.geodesy directly (its GeodeticPoint origin, LocalFrame and LocalPoint), so the
simulated autopilots decode mission items with exactly the projection the ground side encodes them with.
This module holds the one thing links.geodesy deliberately does not offer: a conversion that never refuses.
Horizontal only: altitude is handled by the navigator as height above the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

from links.geodesy import GeodesyError, GeodeticPoint, LocalFrame, reckon


@dataclass(frozen=True, slots=True)
class LatLon:
    lat_deg: float
    lon_deg: float


def local_to_latlon(east_m: float, north_m: float, origin: GeodeticPoint) -> LatLon:
    """Never refuses: an aircraft that has flown beyond the local frame's range still reports a position.

    Within range this is links.geodesy's LocalFrame.to_geodetic; past its range guard (or around an origin it
    refuses), links.geodesy's unguarded reckoning: a simulated vehicle flies wherever its course takes it, and
    only planning inputs need the guard.
    """
    try:
        # Built per call rather than cached in module state: it costs two comparisons, next to a reckoning.
        lat, lon, _alt = LocalFrame(origin).to_geodetic(float(east_m), float(north_m))
    except GeodesyError:
        lats, lons = reckon(origin, east_m, north_m)
        lat, lon = float(lats), float(lons)
    return LatLon(float(lat), float(lon))
