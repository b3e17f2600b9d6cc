"""The mother aircraft's route, read from her autopilot as a mission and decoded into a planner Path.

Read once and cached (a mission download takes a round trip per item); `refresh` reads it again.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from gcs.services.vehicle_link import VehicleLink
from links.geodesy import LocalFrame
from links.mission_encoding import EncodingError, decode_mission
from planner.path import Path


class RouteUnavailableError(RuntimeError):
    """The mother's mission cannot be read or does not describe a route."""


@dataclass(frozen=True)
class MotherRoute:
    system_id: int
    path: Path  # local plane of `frame`
    speed_m_s: float | None  # from the route's DO_CHANGE_SPEED item, if any
    item_count: int


class MotherRouteService:
    def __init__(self, link: VehicleLink, skip_items: int = 0):
        self._link = link
        self._skip_items = skip_items  # items before the route (ArduPilot: its home in item 0)
        self._lock = threading.Lock()
        self._cache: dict[tuple[int, LocalFrame], MotherRoute] = {}

    def route(self, frame: LocalFrame, refresh: bool = False) -> MotherRoute:
        """Blocking (a MAVLink download): call from a worker thread."""
        system_id = self._link.mother_system_id
        key = (system_id, frame)
        with self._lock:
            if not refresh and key in self._cache:
                return self._cache[key]
            items = self._link.download_mission(system_id)
            try:
                decoded = decode_mission(items, frame, skip_items=self._skip_items)
            except EncodingError as error:
                raise RouteUnavailableError(f"mother {system_id}'s mission is not a route of lines and arcs: "
                                            f"{error}") from error
            route = MotherRoute(system_id, decoded.path, decoded.speed_m_s, len(items))
            self._cache[key] = route
            return route
