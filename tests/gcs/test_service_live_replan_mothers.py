"""Live replans across several mothers (PlanService.create_live with `replaces`), on a fake link and a fake route
service: each committed recovery stays with the mother its plan gave it (in her mothers[i].committed_recovery_times_s),
a UAV committed to a mother that is no longer there is planned again on the others, and a plan whose mothers are
none of those configured cannot be replaced. Then what auto-replan asks for across mothers: a mother's route change
replans her UAVs (and those no mother recovers), a miss re-queues the UAV alone, the others kept.

Geometry (local metres): mother 250 flies east along north = 0 from (0, 0), mother 251 north along east = 50 km
from (50, -20) km, both at 150 m/s. UAV 7 is beside 250's route, UAV 8 beside 251's, UAV 9 a little south of
250's, each flying her way. UAV 10 flies south towards 251 from (60, 80) km: mother 250 cannot recover it, for
at the plan's 100 m/s it never reaches her line ahead of her: (150 t - 60000)^2 + 80000^2 > (100 t)^2 for every t.
"""

from __future__ import annotations

import asyncio
import math
from types import SimpleNamespace

import pytest

from gcs.api.models import LivePlanRequest, PlanRecord
from gcs.plan_scenario import plan_scenario
from gcs.schemas import OriginModel, ScenarioModel
from gcs.services.auto_replan import AutoReplanner
from gcs.services.events import EventLog
from gcs.services.live_problem import frame_of
from gcs.services.mother_route import PlanningRoute
from gcs.services.planning import PlanningError, PlanningService
from gcs.services.plans import PlanService
from gcs.store import Store
from planner.path import Path, Pose, Segment
from tests.gcs.service_helpers import ROLE_MOTHER, settings_for, view

ORIGIN = OriginModel(lat_deg=45.0, lon_deg=7.0, alt_m=0.0)
ROUTES = {
    250: Path(Pose(0.0, 0.0, 0.0), (Segment.line(300_000.0),)),
    251: Path(Pose(50_000.0, -20_000.0, math.pi / 2), (Segment.line(300_000.0),)),
}
MOTHER_AT = {250: (1500.0, 0.0, 90.0), 251: (50_000.0, -10_000.0, 0.0)}
UAV_AT = {
    7: (20_000.0, 3000.0, 90.0),
    8: (53_000.0, 20_000.0, 0.0),
    9: (40_000.0, -3000.0, 90.0),
    10: (60_000.0, 80_000.0, 180.0),
}
FIRST_CLOCK_UTC_S = 1000.0
LEAD_TIME_S = 10.0


def _view(system_id: int, east_m: float, north_m: float, heading_deg: float, **state):
    lat, lon, _ = frame_of(ORIGIN).to_geodetic(east_m, north_m)
    return view(system_id, lat_deg=float(lat), lon_deg=float(lon), heading_deg=heading_deg, **state)


class _Link:
    """The mothers (each with her age: older than 3 s is stale) and the UAVs, all at one vehicle clock."""

    def __init__(self, mother_ages_s: dict[int, float], clock_utc_s: float = FIRST_CLOCK_UTC_S):
        self._vehicles = {
            sid: _view(sid, *MOTHER_AT[sid], role=ROLE_MOTHER, speed_m_s=150.0, age_s=age_s, pose_utc_s=clock_utc_s)
            for sid, age_s in mother_ages_s.items()
        } | {sid: _view(sid, *at, speed_m_s=30.0, pose_utc_s=clock_utc_s) for sid, at in UAV_AT.items()}

    def require_connection(self):
        return object()

    def vehicles(self):
        return dict(self._vehicles)

    class recorder:  # noqa: N801 - stands in for the fleet link's recorder attribute
        @staticmethod
        def captures():
            return []


class _Routes:
    def planning_route(self, frame, refresh=False, source=None, mother_system_id=None):
        return PlanningRoute(ROUTES[mother_system_id], 150.0, "mission", "")


def _plan(tmp_path, link: _Link, request: LivePlanRequest, stored: list[PlanRecord], **settings) -> PlanRecord:
    """create_live with the records of `stored` in the store first (the plans it may replace)."""
    settings = settings_for(tmp_path, **(settings or {"mother_system_ids": "250,251"}))
    store = Store(settings.database_path)
    planning = PlanningService("thread", 1, 60.0)
    try:
        for record in stored:
            store.save_plan(record.id, record.created_utc_s, record.model_dump(mode="json"))
        return asyncio.run(PlanService(settings, store, planning, link, _Routes()).create_live(request))
    finally:
        planning.close()
        store.close()


def _request(**fields) -> LivePlanRequest:
    return LivePlanRequest(source="live", lead_time_s=LEAD_TIME_S, origin=ORIGIN, **fields)


@pytest.fixture(scope="module")
def lineage(tmp_path_factory) -> list[PlanRecord]:
    """UAVs 7 and 8 planned across both mothers, each to the one beside it; then UAV 10 planned to 251 by a replan
    that keeps them (UAV 9 is not planned yet). Newest first."""
    first = _plan(tmp_path_factory.mktemp("first"), _Link({250: 0.1, 251: 0.1}), _request(uav_ids=[7, 8]), [])
    mothers = {entry.system_id: entry.mother_system_id for entry in first.plan.uavs if entry.recovered}
    assert mothers == {7: 250, 8: 251}
    request = _request(uav_ids=[10], replaces=first.id, keep_uav_ids=[7, 8])
    second = _plan(tmp_path_factory.mktemp("second"), _Link({250: 0.1, 251: 0.1}), request, [first])
    [ten] = second.plan.uavs
    assert ten.recovered and ten.mother_system_id == 251
    return [second, first]


def _recovery_utc_s(lineage: list[PlanRecord], system_id: int) -> float:
    """Its planned recovery (vehicle time) in the newest plan of the lineage that holds it."""
    record, entry = next((r, e) for r in lineage for e in r.plan.uavs if e.system_id == system_id)
    assert entry.recovery_time_s is not None and record.epoch_utc_s is not None
    return record.epoch_utc_s + entry.recovery_time_s


@pytest.mark.timeout(60)
def test_each_kept_recovery_stays_with_her_mother(tmp_path, lineage):
    # 20 s later; 7 and 8 kept: each mother's committed recovery is her own UAV's, in s from the new epoch.
    clock_utc_s = FIRST_CLOCK_UTC_S + 20.0
    record = _plan(
        tmp_path,
        _Link({250: 0.1, 251: 0.1}, clock_utc_s),
        _request(replaces=lineage[0].id, keep_uav_ids=[7, 8, 10]),
        lineage,
    )
    epoch_utc_s = clock_utc_s + LEAD_TIME_S
    assert record.epoch_utc_s == pytest.approx(epoch_utc_s)
    mothers = {m.system_id: m for m in record.scenario.mothers or []}
    assert mothers[250].committed_recovery_times_s == pytest.approx([_recovery_utc_s(lineage, 7) - epoch_utc_s])
    assert mothers[251].committed_recovery_times_s == pytest.approx(
        sorted(_recovery_utc_s(lineage, sid) - epoch_utc_s for sid in (8, 10))
    )
    assert record.scenario.committed_recovery_times_s == []
    assert [u.id for u in record.scenario.uavs] == [9]
    assert "UAV 8 (committed: its recovery at vehicle time" in record.scenario.description
    assert "stays as planned with mother 251" in record.scenario.description
    [nine] = record.plan.uavs
    assert nine.recovered and nine.mother_system_id == 250
    # Not within mother 250's service time of UAV 7's kept recovery.
    tau_s = record.scenario.recovery.service_time_s
    assert abs(nine.recovery_time_s - mothers[250].committed_recovery_times_s[0]) >= tau_s - 1e-6
    # The stored scenario is planned again as it was (the format reads the per-mother commitments back).
    assert PlanRecord.model_validate(record.model_dump(mode="json")).scenario == record.scenario


@pytest.mark.timeout(60)
def test_a_uav_committed_to_a_mother_gone_stale_is_planned_again_on_the_others(tmp_path, lineage):
    clock_utc_s = FIRST_CLOCK_UTC_S + 20.0
    link = _Link({250: 0.1, 251: 9.0}, clock_utc_s)
    # Auto-replan's shape: UAV 9 named, the others kept.
    record = _plan(tmp_path, link, _request(replaces=lineage[0].id, uav_ids=[9], keep_uav_ids=[7, 8, 10]), lineage)
    assert [m.system_id for m in record.scenario.mothers or []] == [250]
    [mother] = record.scenario.mothers or []
    assert mother.committed_recovery_times_s == pytest.approx([_recovery_utc_s(lineage, 7) - clock_utc_s - LEAD_TIME_S])
    assert sorted(u.id for u in record.scenario.uavs) == [8, 9, 10]
    assert (
        "planned again, their mother not in this plan: UAV 8 (committed to mother 251: no fresh position, 9.0 s since "
        "heard), UAV 10 (committed to mother 251" in record.scenario.description
    )
    by_id = {entry.id: entry for entry in record.plan.uavs}
    # Mother 250 alone is planned: UAV 8 can turn back to her line in time, UAV 10 cannot and the plan says so.
    assert by_id[8].recovered and by_id[8].mother_system_id == 250
    assert by_id[9].recovered and by_id[9].mother_system_id == 250
    assert not by_id[10].recovered and by_id[10].mother_system_id is None and by_id[10].reason


@pytest.mark.timeout(60)
def test_reconfigured_to_one_of_its_mothers_the_replan_is_hers(tmp_path, lineage):
    # The operator now runs mother 250 alone (RECOVERY_MOTHER_SYSTEM_ID): her commitment is kept, as one mother's,
    # and UAV 8 (committed to 251, not configured) is planned again, for her.
    clock_utc_s = FIRST_CLOCK_UTC_S + 20.0
    link = _Link({250: 0.1, 251: 0.1}, clock_utc_s)
    record = _plan(
        tmp_path,
        link,
        _request(replaces=lineage[0].id, keep_uav_ids=[7, 8, 10]),
        lineage,
        mother_system_id=250,
    )
    assert record.scenario.mothers is None and record.scenario.mother is not None
    assert record.scenario.committed_recovery_times_s == pytest.approx(
        [_recovery_utc_s(lineage, 7) - clock_utc_s - LEAD_TIME_S]
    )
    assert sorted(u.id for u in record.scenario.uavs) == [8, 9, 10]
    assert "UAV 8 (committed to mother 251: not configured now)" in record.scenario.description
    assert record.plan.mother is not None and record.plan.mothers is None


@pytest.mark.timeout(60)
def test_a_plan_none_of_whose_mothers_is_configured_cannot_be_replaced(tmp_path, lineage):
    with pytest.raises(PlanningError) as raised:
        _plan(tmp_path, _Link({250: 0.1}), _request(replaces=lineage[0].id), lineage, mother_system_id=252)
    [issue] = raised.value.issues
    assert raised.value.http_status == 422 and issue.field == "replaces"
    assert "planned for the mothers 250, 251, and the mothers configured are 252" in issue.message
    assert "plan afresh (no `replaces`)" in issue.message


class _RecordingPlans:
    """Stands in for PlanService: records what auto-replan asks for, and answers with the plan it replaces."""

    def __init__(self, answer: PlanRecord):
        self.asked: list[tuple[LivePlanRequest, object]] = []
        self._answer = answer

    async def create_live(self, request, route_sources=None):
        self.asked.append((request, route_sources))
        return self._answer


class _Uploads:
    active_upload_request = None

    async def start(self, record, request):
        return SimpleNamespace(state="done")


def _auto_replan(tmp_path, lineage: list[PlanRecord], kind: str, data: dict) -> tuple[LivePlanRequest, object]:
    settings = settings_for(tmp_path, mother_system_ids="250,251", mother_route_source="auto")
    log = EventLog(None)
    plans = _RecordingPlans(lineage[0])
    link = _Link({250: 0.1, 251: 0.1})
    replanner = AutoReplanner(settings, log, plans, _Uploads(), link, active_lineage=lambda: lineage)
    trigger = log.publish(kind, data)
    assert asyncio.run(replanner.replan(lineage, [trigger])) is lineage[0]
    [asked] = plans.asked
    return asked


@pytest.mark.timeout(30)
def test_a_mothers_route_change_replans_her_uavs_across_the_mothers_and_keeps_the_others(tmp_path, lineage):
    change = {"system_id": 251, "cause": "mission_changed", "items_before": 9, "items_now": 4}
    request, route_sources = _auto_replan(tmp_path, lineage, "mother_route_change", change)
    # Hers (8 by the first plan, 10 by the second) and UAV 9, which no plan recovers; 250's UAV 7 keeps its recovery.
    assert request.uav_ids == [8, 9, 10] and request.keep_uav_ids == [7]
    assert request.refresh_route and request.mother_route_source is None and route_sources is None


@pytest.mark.timeout(30)
def test_a_mother_off_her_route_has_hers_alone_predicted(tmp_path, lineage):
    off = {"system_id": 250, "cause": "off_route", "plan_id": lineage[0].id, "cross_track_now_m": 3000.0}
    request, route_sources = _auto_replan(tmp_path, lineage, "mother_route_change", off)
    assert request.uav_ids == [7, 9] and request.keep_uav_ids == [8, 10]
    assert request.mother_route_source is None and route_sources == {250: "predicted"}


@pytest.mark.timeout(30)
def test_a_miss_requeues_the_uav_across_the_mothers(tmp_path, lineage):
    miss = {"plan_id": lineage[1].id, "uav_id": 7, "system_id": 7, "mother_system_id": 250}
    request, route_sources = _auto_replan(tmp_path, lineage, "miss", miss)
    assert request.uav_ids == [7] and request.keep_uav_ids == [8, 10] and route_sources is None


@pytest.mark.timeout(30)
def test_a_mothers_own_commitments_plan_as_the_single_mothers():
    # The same mother, as `mother` with committed_recovery_times_s and as a one-element `mothers` with hers: the
    # same recovery times, and each kept a service time from the commitments (the planner's rule, not this test's).
    route = {"start": {"east_m": 0, "north_m": 0, "heading_deg": 90}, "segments": [{"kind": "line", "length_m": 3e5}]}
    uavs = [{"id": i, "east_m": 20_000.0 * i, "north_m": 2000.0, "heading_deg": 90} for i in (1, 2, 3)]
    committed_s = [150.0, 330.0]
    single = plan_scenario(
        ScenarioModel.model_validate(
            {"mother": {"system_id": 21, "route": route}, "uavs": uavs, "committed_recovery_times_s": committed_s}
        )
    )
    several = plan_scenario(
        ScenarioModel.model_validate(
            {"mothers": [{"system_id": 21, "route": route, "committed_recovery_times_s": committed_s}], "uavs": uavs}
        )
    )
    assert [e.recovery_time_s for e in several.uavs] == [e.recovery_time_s for e in single.uavs]
    free = plan_scenario(ScenarioModel.model_validate({"mothers": [{"system_id": 21, "route": route}], "uavs": uavs}))
    assert [e.recovery_time_s for e in free.uavs] != [e.recovery_time_s for e in several.uavs]
    tau_s = 60.0
    for entry in several.uavs:
        assert entry.recovered and all(abs(entry.recovery_time_s - c) >= tau_s - 1e-6 for c in committed_s)
