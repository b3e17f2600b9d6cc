"""The wind, from the vehicles' own telemetry: the median of their wind triangles.

Each airborne vehicle that reports its heading and airspeed tells the wind it flies in: its ground velocity less
its airspeed along its heading (links.telemetry.VehicleState.wind_m_s). One vehicle's value carries its own
errors (airspeed calibration, sideslip, a turn between its VFR_HUD and its position); the median over the fresh
vehicles, per component, is robust to a few bad ones, and the spread says how far they agree. The planner ignores
wind (docs/wind.md): the estimate is for the operator, who decides how the missions hold their speed.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable
from dataclasses import dataclass

from gcs.api.models import WindOut
from gcs.errors import ServiceError
from gcs.services.fleet_link import VehicleView


class NoWindEstimateError(ServiceError, LookupError):
    """No fresh vehicle reports what the wind triangle needs (heading, airspeed, ground speed): 409."""

    http_status = 409


@dataclass(frozen=True)
class WindEstimate:
    east_m_s: float
    north_m_s: float
    system_ids: tuple[int, ...]  # the vehicles it is estimated from
    spread_m_s: float  # the largest distance of one vehicle's wind from the median

    @property
    def speed_m_s(self) -> float:
        return math.hypot(self.east_m_s, self.north_m_s)

    @property
    def from_deg(self) -> float:
        """Compass direction it blows FROM (0 when calm)."""
        return math.degrees(math.atan2(-self.east_m_s, -self.north_m_s)) % 360.0 if self.speed_m_s > 0 else 0.0


def wind_out(estimate: WindEstimate) -> WindOut:
    """The estimate as GET /wind and plan records give it."""
    return WindOut(
        east_m_s=estimate.east_m_s,
        north_m_s=estimate.north_m_s,
        speed_m_s=estimate.speed_m_s,
        from_deg=estimate.from_deg,
        system_ids=list(estimate.system_ids),
        spread_m_s=estimate.spread_m_s,
    )


def estimate_wind(vehicles: Iterable[VehicleView]) -> WindEstimate:
    """The median wind of the fresh vehicles that tell one; NoWindEstimateError when none does.

    Examples
    --------
    >>> from dataclasses import replace
    >>> base = VehicleView(1, "uav", "AUTO", True, 0.0, 0.0, 100.0, 0.0, 90.0, 0.0, 0.1, 10, 0, 0.0, None, None)
    >>> east = {1: 0.1, 2: -0.1, 3: 0.0}
    >>> views = [replace(base, system_id=i, wind_east_m_s=e, wind_north_m_s=-10.0) for i, e in east.items()]
    >>> estimate = estimate_wind(views)
    >>> round(estimate.speed_m_s, 2), round(estimate.from_deg), estimate.system_ids, round(estimate.spread_m_s, 2)
    (10.0, 0, (1, 2, 3), 0.1)
    """
    winds = {
        view.system_id: (view.wind_east_m_s, view.wind_north_m_s)
        for view in vehicles
        if not view.stale and view.wind_east_m_s is not None and view.wind_north_m_s is not None
    }
    if not winds:
        raise NoWindEstimateError(
            "no fresh airborne vehicle reports a heading (GLOBAL_POSITION_INT hdg), an airspeed (VFR_HUD) and a ground "
            "speed over 1 m/s, which the wind triangle needs"
        )
    east = statistics.median(east for east, _north in winds.values())
    north = statistics.median(north for _east, north in winds.values())
    spread = max(math.hypot(e - east, n - north) for e, n in winds.values())
    return WindEstimate(east, north, tuple(sorted(winds)), spread)
