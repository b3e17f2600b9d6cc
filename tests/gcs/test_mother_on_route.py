"""The mother against the route a plan was made on: closed-form errors in the execution report, the watcher's
off_route event once per plan, and what auto-replan decides on it."""

from __future__ import annotations

import asyncio

import pytest

from gcs.api.models import PlanRecord
from gcs.services.auto_replan import AutoReplanner
from gcs.services.events import EventLog
from gcs.services.execution import execution_report
from gcs.services.fleet_link import TrackSample
from gcs.services.live_problem import frame_of
from gcs.services.monitor import MonitorThresholds
from gcs.services.watcher import ExecutionWatcher
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import client_for, settings_for

EPOCH_UTC_S = 1_700_000_000.0
MOTHER_ID = 200  # the hand-made scenario's: east from (0, 0) at 150 m/s


@pytest.fixture(scope="module")
def record(tmp_path_factory) -> PlanRecord:
    with client_for(settings_for(tmp_path_factory.mktemp("plan"))) as client:
        made = client.post("/plans", json=hand_made_scenario_data())
        assert made.status_code == 201, made.text
    return PlanRecord.model_validate(made.json()).model_copy(update={"epoch_utc_s": EPOCH_UTC_S})


class _MotherFlying:
    """The recorder's view: the mother heard once a second up to `now_s` after the epoch, at (east, north) =
    where(t)."""

    def __init__(self, record: PlanRecord, now_s: float, where):
        frame = frame_of(record.plan.origin)
        self._samples = []
        for t in range(int(now_s) + 1):
            east_m, north_m = where(float(t))
            lat_deg, lon_deg, _ = frame.to_geodetic(east_m, north_m)
            self._samples.append(TrackSample(EPOCH_UTC_S + t, lat_deg, lon_deg, 90.0, 150.0))

    def track(self, system_id, since_utc_s=0.0):
        return [s for s in self._samples if system_id == MOTHER_ID and s.utc_s >= since_utc_s]

    def captures(self):
        return []

    def vehicle_now_utc_s(self, system_id):
        return self._samples[-1].utc_s


@pytest.mark.parametrize(
    "where, on_route, along_s, cross_m",
    [
        (lambda t: (150.0 * t, 0.0), True, 0.0, 0.0),
        # South of an eastward route is to her right: positive.
        (lambda t: (150.0 * t, -800.0), True, 0.0, 800.0),
        (lambda t: (150.0 * t, 1500.0), False, 0.0, -1500.0),
        # 20 s behind where the plan puts her, on the line.
        (lambda t: (150.0 * (t - 20.0), 0.0), False, -20.0, 0.0),
        (lambda t: (150.0 * (t + 10.0), 0.0), True, 10.0, 0.0),
    ],
)
def test_her_errors_against_the_planned_route_are_the_closed_form_ones(record, where, on_route, along_s, cross_m):
    report = execution_report(record, _MotherFlying(record, 100.0, where), MOTHER_ID)
    mother = report.mother
    assert mother is not None and mother.system_id == MOTHER_ID
    assert report.mothers is None  # a plan for one mother: `mother` alone
    assert mother.on_route is on_route
    assert mother.along_track_time_error_s == pytest.approx(along_s, abs=0.05)
    assert mother.cross_track_now_m == pytest.approx(cross_m, abs=1.0)


def test_before_the_epoch_or_unheard_she_is_not_judged(record):
    early = record.model_copy(update={"epoch_utc_s": EPOCH_UTC_S + 500.0})
    assert execution_report(early, _MotherFlying(record, 100.0, lambda t: (0.0, 9000.0)), MOTHER_ID).mother is None
    unheard = _MotherFlying(record, 0.0, lambda t: (0.0, 0.0))
    unheard._samples = []
    unheard.vehicle_now_utc_s = lambda system_id: None
    assert execution_report(record, unheard, MOTHER_ID).mother is None


def test_the_watcher_says_she_left_the_route_once_per_plan_and_again_after_she_came_back(record):
    log = EventLog(None)
    flying = {"where": lambda t: (150.0 * t, 0.0)}
    plans = [record]

    class Tracks:
        def __getattr__(self, name):
            return getattr(_MotherFlying(record, 100.0, flying["where"]), name)

    watcher = ExecutionWatcher(log, dict, Tracks(), lambda: plans, MOTHER_ID, MonitorThresholds())

    def route_changes() -> list[dict]:
        return [e.data for e in log.after(0) if e.kind == "mother_route_change"]

    watcher.check()
    assert route_changes() == []
    flying["where"] = lambda t: (150.0 * t, 3000.0)
    watcher.check()
    watcher.check()
    [change] = route_changes()
    assert (change["cause"], change["plan_id"], change["system_id"]) == ("off_route", record.id, MOTHER_ID)
    assert change["cross_track_now_m"] == pytest.approx(-3000.0, abs=1.0)
    flying["where"] = lambda t: (150.0 * t, 0.0)
    watcher.check()
    flying["where"] = lambda t: (150.0 * t, -3000.0)
    watcher.check()
    assert [c["cross_track_now_m"] for c in route_changes()] == [
        pytest.approx(-3000.0, abs=1.0),
        pytest.approx(3000.0, abs=1.0),
    ]
    # A new plan (a replan on the route she now flies) is judged afresh: off its route too, it is news.
    plans.insert(0, record.model_copy(update={"id": "replan"}))
    watcher.check()
    assert [c["plan_id"] for c in route_changes()] == [record.id, record.id, "replan"]


class _Link:
    def vehicles(self):
        return {}

    class recorder:  # noqa: N801 - stands in for the fleet link's recorder attribute
        @staticmethod
        def captures():
            return []


def test_off_her_mission_route_with_the_mission_source_auto_replan_says_there_is_nothing_to_plan_on(record, tmp_path):
    log = EventLog(None)
    settings = settings_for(tmp_path, mother_route_source="mission")
    replanner = AutoReplanner(settings, log, plans=None, uploads=None, link=_Link(), active_lineage=list)
    trigger = log.publish(
        "mother_route_change",
        {"system_id": MOTHER_ID, "cause": "off_route", "plan_id": record.id, "cross_track_now_m": 3000.0},
    )
    assert asyncio.run(replanner.replan([record], [trigger])) is None
    [replan] = [e for e in log.after(trigger.id) if e.kind == "replan"]
    assert replan.data["replaces"] == record.id
    assert "mother off the planned route, 3000 m across" in replan.data["reason"]
    assert replan.data["outcome"].startswith("nothing to replan: she left her mission's route")
