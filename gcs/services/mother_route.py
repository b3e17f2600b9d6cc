"""The mother aircraft's route, read from her autopilot as a mission and decoded into a planner Path
(links.mother_route does both; this service caches the result and gives its errors their HTTP meaning).

Read once and cached (a mission download takes a round trip per item); `refresh` reads it again.
"""

from __future__ import annotations

import threading
from typing import ClassVar

from gcs.errors import ServiceError
from gcs.services.fleet_link import VehicleLink
from links.geodesy import LocalFrame
from links.mother_route import MotherRoute, MotherRouteError


class RouteUnavailableError(ServiceError, RuntimeError):
    """The mother's mission cannot be read or does not describe a route."""

    http_status: ClassVar[int] = 502


class MotherRouteService:
    def __init__(self, link: VehicleLink, skip_items: int = 0):
        self._link = link
        self._skip_items = skip_items  # items before the route (ArduPilot: its home in item 0)
        self._lock = threading.Lock()
        self._cache: dict[tuple[int, LocalFrame], MotherRoute] = {}

    def route(self, frame: LocalFrame, refresh: bool = False) -> MotherRoute:
        """Blocking (a MAVLink download): call from a worker thread."""
        key = (self._link.mother_system_id, frame)
        with self._lock:
            if not refresh and key in self._cache:
                return self._cache[key]
            try:
                route = self._link.download_mother_route(frame, self._skip_items)
            except MotherRouteError as error:
                raise RouteUnavailableError(str(error)) from error
            self._cache[key] = route
            return route
