"""Live scenarios over several mothers: each mother located on her own route and cut there at the epoch, the
scenario given as `mothers`; the mothers that are not there left out, saying why, and a 409 when none is."""

from __future__ import annotations

import pytest

from gcs.api.models import LivePlanRequest
from gcs.schemas import OriginModel
from gcs.services.live_problem import (
    LiveMotherRoute,
    LiveStateError,
    RouteTrackingError,
    build_live_scenario,
    frame_of,
    plannable_mother_ids,
)
from planner.path import Path, Pose, Segment
from tests.gcs.service_helpers import ROLE_MOTHER, view

ORIGIN = OriginModel(lat_deg=45.0, lon_deg=7.0, alt_m=0.0)
EAST_LINE = Path(Pose(0.0, 0.0, 0.0), (Segment.line(300_000.0),))
NORTH_LINE = Path(Pose(50_000.0, -20_000.0, 1.5707963267948966), (Segment.line(300_000.0),))


def _at(east_m: float, north_m: float) -> tuple[float, float]:
    lat, lon, _ = frame_of(ORIGIN).to_geodetic(east_m, north_m)
    return float(lat), float(lon)


def _mother(system_id: int, east_m: float, north_m: float, heading_deg: float, **state):
    lat, lon = _at(east_m, north_m)
    values = {"lat_deg": lat, "lon_deg": lon, "heading_deg": heading_deg, "speed_m_s": 150.0, "pose_utc_s": 1000.0}
    return view(system_id, role=ROLE_MOTHER, **(values | state))


def _uav(system_id: int, east_m: float, north_m: float):
    lat, lon = _at(east_m, north_m)
    return view(system_id, lat_deg=lat, lon_deg=lon, heading_deg=0.0, speed_m_s=100.0, pose_utc_s=1000.0)


def test_two_mothers_each_cut_on_her_own_route_at_the_epoch():
    vehicles = {
        250: _mother(250, 1500.0, 0.0, 90.0),
        251: _mother(251, 50_000.0, -10_000.0, 0.0, speed_m_s=140.0),
        7: _uav(7, 20_000.0, 3000.0),
    }
    request = LivePlanRequest(source="live", lead_time_s=10.0, origin=ORIGIN)
    live = build_live_scenario(
        request,
        vehicles,
        250,
        EAST_LINE,
        150.0,
        ORIGIN,
        30.0,
        3.0,
        more_mothers=[LiveMotherRoute(251, NORTH_LINE, None)],
    )
    scenario = live.scenario
    assert scenario.mother is None and scenario.mothers is not None
    first, second = scenario.mothers
    assert (first.system_id, second.system_id) == (250, 251)
    # 10 s ahead: 250 at 150 m/s (her route's speed) east of 1500 m, 251 at her reported 140 m/s north of -10 km.
    assert (first.route.start.east_m, first.route.start.north_m) == pytest.approx((3000.0, 0.0), abs=1.0)
    assert (second.route.start.east_m, second.route.start.north_m) == pytest.approx((50_000.0, -8600.0), abs=1.0)
    assert (first.speed_m_s, second.speed_m_s) == pytest.approx((150.0, 140.0))
    assert [uav.id for uav in scenario.uavs] == [7]


def test_configured_for_several_with_one_there_still_gives_mothers():
    vehicles = {250: _mother(250, 1500.0, 0.0, 90.0), 7: _uav(7, 20_000.0, 3000.0)}
    request = LivePlanRequest(source="live", lead_time_s=10.0, origin=ORIGIN)
    live = build_live_scenario(request, vehicles, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0, several_mothers=True)
    assert live.scenario.mother is None and [m.system_id for m in live.scenario.mothers or []] == [250]


def test_a_mother_off_her_route_is_named():
    vehicles = {
        250: _mother(250, 1500.0, 0.0, 90.0),
        251: _mother(251, 90_000.0, 0.0, 0.0),  # 40 km east of her north line
        7: _uav(7, 20_000.0, 3000.0),
    }
    request = LivePlanRequest(source="live", lead_time_s=10.0, origin=ORIGIN)
    with pytest.raises(RouteTrackingError, match="mother 251 is 40000 m from her route"):
        build_live_scenario(
            request, vehicles, 250, EAST_LINE, 150.0, ORIGIN, 30.0, 3.0, [], [LiveMotherRoute(251, NORTH_LINE, None)]
        )


def test_the_mothers_there_are_planned_and_the_others_named():
    vehicles = {250: _mother(250, 0.0, 0.0, 90.0, age_s=9.0), 251: _mother(251, 50_000.0, 0.0, 0.0)}
    fresh, left_out = plannable_mother_ids((250, 251, 252), vehicles, 3.0)
    assert fresh == (251,)
    assert left_out == {250: "no fresh position, 9.0 s since heard", 252: "not heard"}


def test_no_mother_there_is_409_naming_each():
    vehicles = {250: _mother(250, 0.0, 0.0, 90.0, age_s=9.0)}
    with pytest.raises(
        LiveStateError,
        match=r"no mother has a fresh position \(mother 250: no fresh position, 9.0 s.*mother 251: not heard\)",
    ) as raised:
        plannable_mother_ids((250, 251), vehicles, 3.0)
    assert raised.value.http_status == 409
