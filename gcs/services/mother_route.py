"""The mother aircraft's route, read from her autopilot as a mission and decoded into a planner Path
(links.mother_route does both; this service caches the result and gives its errors their HTTP meaning).

Read once and cached (a mission download takes a round trip per item); `refresh` reads it again.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from gcs.errors import ServiceError
from gcs.services.fleet_link import MissionTransferError, VehicleLink
from gcs.services.route_prediction import DEFAULT_HORIZON_S, RoutePredictionError, predict_route
from links.geodesy import LocalFrame
from links.mission_encoding import ItemLeg
from links.mother_route import MotherRoute, MotherRouteError
from planner.path import Path

# Where a live plan's mother route comes from: her mission; her track, predicted; or her mission when it can be
# read and is a route, else her track (RECOVERY_MOTHER_ROUTE_SOURCE).
RouteSource = Literal["mission", "predicted", "auto"]
# How much of her track the prediction reads (it fits over its own, shorter, window).
_PREDICTION_TRACK_S = 60.0


class RouteUnavailableError(ServiceError, RuntimeError):
    """The mother's mission cannot be read or does not describe a route."""

    http_status: ClassVar[int] = 502


class UnknownMotherError(ServiceError, LookupError):
    """A mother was named whose system id is not configured (RECOVERY_MOTHER_SYSTEM_IDS)."""

    http_status: ClassVar[int] = 404


@dataclass(frozen=True)
class PlanningRoute:
    """The route a live plan is made on, and where it came from."""

    path: Path
    speed_m_s: float | None
    source: Literal["mission", "predicted"]
    note: str  # for the plan's description: "" for her mission
    # Her mission's items' legs (links.mother_route: her current item tells overlapping legs apart); () predicted.
    item_legs: tuple[ItemLeg, ...] = ()


class MotherRouteService:
    def __init__(
        self,
        link: VehicleLink,
        skip_items: int = 0,
        source: RouteSource = "auto",
        prediction_horizon_s: float = DEFAULT_HORIZON_S,
    ):
        self._source = source
        self._prediction_horizon_s = prediction_horizon_s
        self._link = link
        self._skip_items = skip_items  # items before the route (ArduPilot: its home in item 0)
        self._lock = threading.Lock()
        self._cache: dict[tuple[int, LocalFrame], MotherRoute] = {}

    def mother_id(self, mother_system_id: int | None = None) -> int:
        """`mother_system_id` if it is a configured mother's (UnknownMotherError if not); None: the first."""
        configured = self._link.mother_system_ids
        if mother_system_id is None:
            return configured[0]
        if mother_system_id not in configured:
            raise UnknownMotherError(
                f"system {mother_system_id} is not a mother: the mothers are {', '.join(map(str, configured))} "
                "(RECOVERY_MOTHER_SYSTEM_IDS)"
            )
        return mother_system_id

    def route(self, frame: LocalFrame, refresh: bool = False, mother_system_id: int | None = None) -> MotherRoute:
        """Blocking (a MAVLink download): call from a worker thread. The route of mother `mother_system_id`
        (None: the first), each mother's cached on its own."""
        mother_id = self.mother_id(mother_system_id)
        key = (mother_id, frame)
        with self._lock:
            if not refresh and key in self._cache:
                return self._cache[key]
            try:
                route = self._link.download_mother_route(frame, self._skip_items, mother_id)
            except MotherRouteError as error:
                raise RouteUnavailableError(str(error)) from error
            self._cache[key] = route
            return route

    def planning_route(
        self,
        frame: LocalFrame,
        refresh: bool = False,
        source: RouteSource | None = None,
        mother_system_id: int | None = None,
    ) -> PlanningRoute:
        """Blocking: mother `mother_system_id`'s (None: the first's) mission's route, or (source permitting;
        default the service's) her route predicted from her track when the mission cannot be read or is no
        route. RouteUnavailableError says why neither could be had."""
        source = source or self._source
        mother_id = self.mother_id(mother_system_id)
        why_not_mission = ""
        if source != "predicted":
            try:
                route = self.route(frame, refresh, mother_id)
                return PlanningRoute(
                    path=route.path, speed_m_s=route.speed_m_s, source="mission", note="", item_legs=route.item_legs
                )
            except (RouteUnavailableError, MissionTransferError) as error:  # no route in it, or none delivered
                if source == "mission":
                    raise
                why_not_mission = f"{error}; "
        # Only the recent samples are read (the recorder reads from the newest back), not her whole track.
        now_utc_s = self._link.recorder.vehicle_now_utc_s(mother_id)
        recent = [] if now_utc_s is None else self._link.recorder.track(mother_id, now_utc_s - _PREDICTION_TRACK_S)
        try:
            if not recent:
                raise RoutePredictionError(f"no track of mother {mother_id} has been heard")
            east, north, _ = frame.to_local(
                np.array([s.lat_deg for s in recent]), np.array([s.lon_deg for s in recent])
            )
            predicted = predict_route(
                np.array([s.utc_s for s in recent]),
                np.atleast_1d(east),
                np.atleast_1d(north),
                horizon_s=self._prediction_horizon_s,
            )
        except RoutePredictionError as error:
            raise RouteUnavailableError(f"{why_not_mission}and her route cannot be predicted: {error}") from error
        turn = (
            "straight"
            if predicted.turn_rate_rad_s == 0.0
            else f"turning {math.degrees(predicted.turn_rate_rad_s):+.2f} deg/s"
        )
        note = (
            f"mother route predicted from her track ({turn} at {predicted.speed_m_s:.1f} m/s over "
            f"{predicted.horizon_s:g} s{', her mission: ' + why_not_mission.rstrip('; ') if why_not_mission else ''}): "
            "replan as she flies"
        )
        return PlanningRoute(path=predicted.path, speed_m_s=predicted.speed_m_s, source="predicted", note=note)
