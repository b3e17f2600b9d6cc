"""PlanService.create_live with several mothers configured, on a fake link and a fake route service: the plan is
for the mothers with a fresh position, each on her own route, and names the ones left out; none there is 409."""

from __future__ import annotations

import asyncio
import math

import pytest

from gcs.api.models import LivePlanRequest, PlanRecord
from gcs.schemas import OriginModel
from gcs.services.live_problem import LiveStateError, frame_of
from gcs.services.mother_route import PlanningRoute
from gcs.services.planning import PlanningService
from gcs.services.plans import PlanService
from gcs.store import Store
from planner.path import Path, Pose, Segment
from tests.gcs.service_helpers import ROLE_MOTHER, settings_for, view

ORIGIN = OriginModel(lat_deg=45.0, lon_deg=7.0, alt_m=0.0)
# 250 flies east along north = 0, 251 north along east = 50 km: each UAV below is beside one of them only.
ROUTES = {
    250: Path(Pose(0.0, 0.0, 0.0), (Segment.line(300_000.0),)),
    251: Path(Pose(50_000.0, -20_000.0, math.pi / 2), (Segment.line(300_000.0),)),
}
MOTHER_AT = {250: (1500.0, 0.0, 90.0), 251: (50_000.0, -10_000.0, 0.0)}
UAV_AT = {7: (20_000.0, 3000.0, 90.0), 8: (53_000.0, 20_000.0, 0.0)}


def _view(system_id: int, east_m: float, north_m: float, heading_deg: float, **state):
    lat, lon, _ = frame_of(ORIGIN).to_geodetic(east_m, north_m)
    return view(system_id, lat_deg=float(lat), lon_deg=float(lon), heading_deg=heading_deg, **state)


class _Link:
    def __init__(self, mother_ages_s: dict[int, float]):
        self._vehicles = {
            sid: _view(sid, *MOTHER_AT[sid], role=ROLE_MOTHER, speed_m_s=150.0, age_s=age_s)
            for sid, age_s in mother_ages_s.items()
        } | {sid: _view(sid, *at) for sid, at in UAV_AT.items()}

    def require_connection(self):
        return object()

    def vehicles(self):
        return dict(self._vehicles)

    class recorder:  # noqa: N801 - stands in for the fleet link's recorder attribute
        @staticmethod
        def captures():
            return []


class _Routes:
    """Each mother's mission route; records whose route was asked for."""

    def __init__(self):
        self.asked: list[int | None] = []

    def planning_route(self, frame, refresh=False, source=None, mother_system_id=None):
        self.asked.append(mother_system_id)
        return PlanningRoute(ROUTES[mother_system_id], 150.0, "mission", "")


def _create_live(tmp_path, link: _Link, routes: _Routes) -> PlanRecord:
    settings = settings_for(tmp_path, mother_system_ids="250,251")
    store = Store(settings.database_path)
    planning = PlanningService("thread", 1, 60.0)
    try:
        service = PlanService(settings, store, planning, link, routes)
        request = LivePlanRequest(source="live", lead_time_s=10.0, origin=ORIGIN)
        return asyncio.run(service.create_live(request))
    finally:
        planning.close()
        store.close()


@pytest.mark.timeout(60)
def test_two_fresh_mothers_are_both_planned_each_on_her_route(tmp_path):
    routes = _Routes()
    record = _create_live(tmp_path, _Link({250: 0.1, 251: 0.1}), routes)
    assert routes.asked == [250, 251]
    plan = record.plan
    assert plan.mother is None and [m.system_id for m in plan.mothers or []] == [250, 251]
    first, second = plan.mothers or []
    # 10 s of lead at 150 m/s: each starts 1500 m on from where she was heard, on her own route.
    assert (first.route.start.east_m, first.route.start.north_m) == pytest.approx((3000.0, 0.0), abs=1.0)
    assert (second.route.start.east_m, second.route.start.north_m) == pytest.approx((50_000.0, -8500.0), abs=1.0)
    by_id = {entry.system_id: entry for entry in plan.uavs}
    assert (by_id[7].mother_system_id, by_id[8].mother_system_id) == (250, 251)
    assert by_id[7].recovered and by_id[8].recovered
    assert "left out" not in record.scenario.description


@pytest.mark.timeout(60)
def test_a_stale_mother_is_left_out_and_named(tmp_path):
    routes = _Routes()
    record = _create_live(tmp_path, _Link({250: 0.1, 251: 9.0}), routes)
    assert routes.asked == [250]  # her route is not even read
    assert [m.system_id for m in record.plan.mothers or []] == [250]
    assert "left out, mothers: mother 251 (no fresh position, 9.0 s since heard)" in record.scenario.description
    recovered = {entry.system_id: entry.mother_system_id for entry in record.plan.uavs if entry.recovered}
    assert recovered.get(7) == 250 and set(recovered.values()) == {250}


@pytest.mark.timeout(60)
def test_no_fresh_mother_is_409_naming_each(tmp_path):
    routes = _Routes()
    with pytest.raises(LiveStateError, match=r"mother 250: no fresh position.*mother 251: not heard") as raised:
        _create_live(tmp_path, _Link({250: 9.0}), routes)
    assert raised.value.http_status == 409 and routes.asked == []
