"""A live plan on a route that runs over itself: examples/swarm10_maneuvering.json's mother route, whose last line
(x = 100 km, y 20..120 km) lies on its first (y 0..80 km). A mother on her first leg is placed on it, not on the last
leg (which would cut the route there and leave no recovery window for any UAV): by her current mission item when
she reports one, else by the earliest of the overlapping passes; with the last leg's item current, on the last leg."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path as FilePath

import pytest

from gcs.api.models import LivePlanRequest
from gcs.convert import path_from_model
from gcs.schemas import OriginModel, ScenarioModel
from gcs.services.live_problem import build_live_scenario, frame_of
from links.geodesy import GeodeticPoint
from links.mission_items import MissionItem
from links.mother_route import decode_mother_route
from sim.route_mission import route_to_mission
from tests.gcs.service_helpers import ROLE_MOTHER, view

EXAMPLE = FilePath(__file__).resolve().parents[2] / "examples" / "swarm10_maneuvering.json"
ORIGIN = OriginModel(lat_deg=0.0, lon_deg=0.0, alt_m=0.0)
SPEED_M_S = 150.0
LEAD_TIME_S = 10.0
# route_to_mission's items for this route: 0 speed, 1 start, 2 first line, 3-4 the left arc, 5 the middle line,
# 6-7 the right arc, 8 the last line.
FIRST_LINE_SEQ, MIDDLE_LINE_SEQ, LAST_LINE_SEQ = 2, 5, 8


def _example_route():
    scenario = ScenarioModel.model_validate(json.loads(EXAMPLE.read_text()))
    assert scenario.mother is not None
    return path_from_model(scenario.mother.route)


def _mission_route():
    """The route as the ground station has it: the mother's mission (the simulator's), downloaded and decoded."""
    sim_items = route_to_mission(_example_route(), SPEED_M_S, 100.0, GeodeticPoint(0.0, 0.0, 0.0))
    items = [
        MissionItem(
            item.command, item.frame, item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z
        )
        for item in sim_items
    ]
    return decode_mother_route(250, items, frame_of(ORIGIN))


def _live(route, item_legs, east_m: float, north_m: float, current_seq: int | None):
    """The live scenario LEAD_TIME_S ahead of a mother at (east_m, north_m) flying north at SPEED_M_S."""
    frame = frame_of(ORIGIN)
    mother_lat, mother_lon, _ = frame.to_geodetic(east_m, north_m)
    uav_lat, uav_lon, _ = frame.to_geodetic(150_000.0, 60_000.0)
    mother = view(
        250,
        role=ROLE_MOTHER,
        lat_deg=float(mother_lat),
        lon_deg=float(mother_lon),
        heading_deg=0.0,
        speed_m_s=SPEED_M_S,
        pose_utc_s=1000.0,
    )
    vehicles = {
        250: dataclasses.replace(mother, mission_current_seq=current_seq),
        7: view(7, lat_deg=float(uav_lat), lon_deg=float(uav_lon), heading_deg=270.0, pose_utc_s=1000.0),
    }
    request = LivePlanRequest(source="live", lead_time_s=LEAD_TIME_S, origin=ORIGIN)
    live = build_live_scenario(
        request, vehicles, 250, route, SPEED_M_S, ORIGIN, 30.0, 3.0, mother_item_legs=tuple(item_legs)
    )
    assert live.scenario.mother is not None
    return live.scenario.mother.route


def _length_m(route_model) -> float:
    return sum(segment.length_m for segment in route_model.segments)


AHEAD_M = SPEED_M_S * LEAD_TIME_S


@pytest.mark.parametrize("cross_m", [-0.3, 0.0, 0.3])
@pytest.mark.parametrize("current_seq", [None, FIRST_LINE_SEQ, 0, 1, MIDDLE_LINE_SEQ, 99])
def test_a_mother_on_her_first_leg_is_planned_on_it(cross_m, current_seq):
    # No seq, or one that names no leg (the speed change, the start, past the end), or a leg 30 km away (she is not
    # flying it): the earliest pass. Her first line's item: that leg.
    mission = _mission_route()
    ahead = _live(mission.path, mission.item_legs, 100_000.0 + cross_m, 50_000.0, current_seq)
    assert ahead.start.east_m == pytest.approx(100_000.0, abs=0.05)
    assert ahead.start.north_m == pytest.approx(50_000.0 + AHEAD_M, abs=0.05)
    assert _length_m(ahead) == pytest.approx(mission.path.length_m - 50_000.0 - AHEAD_M, abs=0.05)
    first = ahead.segments[0]  # the rest of her first line, to y = 80 km
    assert (first.kind, first.length_m) == ("line", pytest.approx(80_000.0 - 50_000.0 - AHEAD_M, abs=0.05))


@pytest.mark.parametrize("cross_m", [-0.3, 0.0, 0.3])
def test_on_the_examples_own_route_without_items_the_first_leg(cross_m):
    route = _example_route()
    ahead = _live(route, (), 100_000.0 + cross_m, 50_000.0, None)
    assert ahead.start.north_m == pytest.approx(50_000.0 + AHEAD_M, abs=1e-3)
    assert _length_m(ahead) == pytest.approx(route.length_m - 50_000.0 - AHEAD_M, abs=1e-3)


@pytest.mark.parametrize("cross_m", [-0.3, 0.0, 0.3])
def test_with_her_last_legs_item_current_she_is_on_the_last_leg(cross_m):
    mission = _mission_route()
    last_leg = mission.item_legs[-1]
    assert last_leg.seq == LAST_LINE_SEQ
    ahead = _live(mission.path, mission.item_legs, 100_000.0 + cross_m, 50_000.0, LAST_LINE_SEQ)
    # The last line starts at y = 20 km: she is 30 km into it, and only the rest of it is left.
    assert ahead.start.north_m == pytest.approx(50_000.0 + AHEAD_M, abs=0.05)
    assert _length_m(ahead) == pytest.approx(100_000.0 - 30_000.0 - AHEAD_M, abs=0.05)
    assert _length_m(ahead) == pytest.approx(mission.path.length_m - last_leg.start_m - 30_000.0 - AHEAD_M, abs=0.05)


def test_switched_early_to_the_next_item_she_stays_where_she_is():
    # Autopilots make the next item current before they reach a waypoint: 200 m short of her first line's end with
    # the arc's first item current, she is placed 200 m short of it (CURRENT_LEG_MARGIN_M), not at the arc's start.
    mission = _mission_route()
    ahead = _live(mission.path, mission.item_legs, 100_000.0, 79_800.0, FIRST_LINE_SEQ + 1)
    assert _length_m(ahead) == pytest.approx(mission.path.length_m - 79_800.0 - AHEAD_M, abs=0.05)
