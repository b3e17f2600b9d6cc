"""The execution report of a plan for two mothers: each UAV is judged against its own mother's track (the one
its plan entry names), the report's mother and clock are the first mother's. Closed-form numbers: the mothers
fly their planned routes exactly, and the UAV sits a fixed distance behind its own mother up to its capture."""

from __future__ import annotations

import pytest

from gcs.api.models import PlanRecord
from gcs.services.events import EventLog
from gcs.services.execution import execution_report
from gcs.services.fleet_link import CaptureReport, TrackSample
from gcs.services.live_problem import frame_of
from gcs.services.monitor import MonitorThresholds
from gcs.services.watcher import ExecutionWatcher
from tests.gcs.service_helpers import client_for, settings_for

EPOCH_UTC_S = 1_700_000_000.0
MOTHER_SPEED_M_S = 150.0
# Two parallel eastward routes 100 km apart; one UAV beside each, 20 km ahead of her start.
MOTHER_NORTH_M = {250: 0.0, 251: 100_000.0}
UAV_SYSTEM_IDS = {1: 11, 2: 12}
BEHIND_M = 40.0  # how far behind its mother the UAV flies up to its capture


def _two_mothers_scenario() -> dict:
    def mother(system_id: int) -> dict:
        start = {"east_m": 0.0, "north_m": MOTHER_NORTH_M[system_id], "heading_deg": 90.0}
        return {
            "system_id": system_id,
            "speed_m_s": MOTHER_SPEED_M_S,
            "route": {"start": start, "segments": [{"kind": "line", "length_m": 300_000.0}]},
        }

    return {
        "name": "two mothers, one UAV each",
        "mothers": [mother(250), mother(251)],
        "uavs": [
            {"id": 1, "east_m": 20_000.0, "north_m": 0.0, "heading_deg": 90.0, "system_id": UAV_SYSTEM_IDS[1]},
            {"id": 2, "east_m": 20_000.0, "north_m": 100_000.0, "heading_deg": 90.0, "system_id": UAV_SYSTEM_IDS[2]},
        ],
    }


@pytest.fixture(scope="module")
def record(tmp_path_factory) -> PlanRecord:
    with client_for(settings_for(tmp_path_factory.mktemp("plan"), mother_system_ids="250,251")) as client:
        made = client.post("/plans", json=_two_mothers_scenario())
        assert made.status_code == 201, made.text
    return PlanRecord.model_validate(made.json()).model_copy(update={"epoch_utc_s": EPOCH_UTC_S})


class _TwoMothersFlying:
    """The recorder's view: both mothers on their routes once a second up to `now_s` after the epoch; UAV 2
    BEHIND_M behind mother `beside` (251 is its own) for 30 s up to its capture report. `off_m`: how far north of
    her route each mother flies (none: on it)."""

    def __init__(
        self,
        record: PlanRecord,
        now_s: float,
        uav_2_capture_s: float,
        beside: int = 251,
        off_m: dict[int, float] | None = None,
    ):
        frame = frame_of(record.plan.origin)
        self._capture_s = uav_2_capture_s
        self._tracks: dict[int, list[TrackSample]] = {250: [], 251: [], UAV_SYSTEM_IDS[2]: []}

        def sample(t: float, east_m: float, north_m: float) -> TrackSample:
            lat_deg, lon_deg, _ = frame.to_geodetic(east_m, north_m)
            return TrackSample(EPOCH_UTC_S + t, float(lat_deg), float(lon_deg), 90.0, MOTHER_SPEED_M_S)

        for t in range(int(now_s) + 1):
            for system_id, north_m in MOTHER_NORTH_M.items():
                north_m += (off_m or {}).get(system_id, 0.0)
                self._tracks[system_id].append(sample(float(t), MOTHER_SPEED_M_S * t, north_m))
        for t in range(int(uav_2_capture_s) - 30, int(uav_2_capture_s) + 1):
            east_m = MOTHER_SPEED_M_S * t - BEHIND_M
            self._tracks[UAV_SYSTEM_IDS[2]].append(sample(float(t), east_m, MOTHER_NORTH_M[beside]))

    def track(self, system_id, since_utc_s=0.0):
        return [s for s in self._tracks.get(system_id, []) if s.utc_s >= since_utc_s]

    def captures(self):
        return [CaptureReport(UAV_SYSTEM_IDS[2], EPOCH_UTC_S + self._capture_s, "captured by 251")]

    def vehicle_now_utc_s(self, system_id):
        return self._tracks[system_id][-1].utc_s if system_id in MOTHER_NORTH_M else None


def test_the_plan_gives_each_uav_the_mother_beside_it(record):
    by_id = {entry.id: entry for entry in record.plan.uavs}
    assert (by_id[1].mother_system_id, by_id[2].mother_system_id) == (250, 251)
    assert by_id[2].recovered and by_id[2].recovery_pose is not None


def test_a_uav_is_judged_against_its_own_mother(record):
    entry = next(e for e in record.plan.uavs if e.id == 2)
    planned_s = entry.recovery_time_s
    assert planned_s is not None and entry.recovery_pose is not None
    # The planned recovery point is on 251's route where she is at the planned time.
    assert entry.recovery_pose.north_m == pytest.approx(MOTHER_NORTH_M[251], abs=1.0)
    assert entry.recovery_pose.east_m == pytest.approx(MOTHER_SPEED_M_S * planned_s, abs=1.0)
    capture_s = float(int(planned_s))  # a whole second: the UAV has a sample there
    report = execution_report(record, _TwoMothersFlying(record, capture_s + 20.0, capture_s), 250)
    # The report's clock and mother are the first mother's.
    assert report.mother is not None and report.mother.system_id == 250 and report.mother.on_route
    assert report.vehicle_time_s == pytest.approx(capture_s + 20.0)
    uav = next(u for u in report.uavs if u.id == 2)
    assert uav.status == "captured" and uav.captured
    assert uav.capture_time_s == pytest.approx(capture_s)
    assert uav.time_error_s == pytest.approx(capture_s - planned_s)
    # Against mother 251: BEHIND_M behind her, straight behind. Against 250 it would be 100 km.
    assert uav.miss_distance_m == pytest.approx(BEHIND_M, abs=0.5)
    assert uav.closest_approach_m == pytest.approx(BEHIND_M, abs=0.5)
    assert uav.lateral_offset_m == pytest.approx(0.0, abs=0.5)
    # 251 at the capture time is (capture_s - planned_s) s of her flight from the planned point.
    assert uav.recovery_point_error_m == pytest.approx(MOTHER_SPEED_M_S * (planned_s - capture_s), abs=1.0)
    assert uav.error_at_planned_instant_m is not None
    assert report.captured == 1


def test_a_uav_far_from_its_own_mother_is_not_close_because_another_mother_passes(record):
    entry = next(e for e in record.plan.uavs if e.id == 2)
    assert entry.recovery_time_s is not None
    capture_s = float(int(entry.recovery_time_s))
    # UAV 2 flown BEHIND_M behind mother 250 instead: against its own (251) it is 100 km off.
    flying = _TwoMothersFlying(record, capture_s + 20.0, capture_s, beside=250)
    uav = next(u for u in execution_report(record, flying, 250).uavs if u.id == 2)
    assert uav.closest_approach_m == pytest.approx(MOTHER_NORTH_M[251], rel=0.01)
    assert uav.miss_distance_m == pytest.approx(MOTHER_NORTH_M[251], rel=0.01)


def test_the_watchers_events_name_each_uavs_mother(record):
    entry = next(e for e in record.plan.uavs if e.id == 2)
    assert entry.recovery_time_s is not None
    capture_s = float(int(entry.recovery_time_s))
    log = EventLog(None)
    flying = _TwoMothersFlying(record, capture_s + 20.0, capture_s)
    watcher = ExecutionWatcher(log, dict, flying, lambda: [record], 250, MonitorThresholds())
    watcher.check()
    news = {e.data["uav_id"]: (e.kind, e.data) for e in log.after(0) if e.kind in ("capture", "miss", "deviation")}
    kind, data = news[2]
    assert kind == "capture" and data["mother_system_id"] == 251 and data["system_id"] == UAV_SYSTEM_IDS[2]
    # UAV 1 was never heard: lost, and its news names its own mother.
    kind, data = news[1]
    assert (kind, data["state"], data["mother_system_id"]) == ("deviation", "lost", 250)
    report = execution_report(record, flying, 250)
    assert {u.id: u.mother_system_id for u in report.uavs} == {1: 250, 2: 251}


def test_each_mother_is_judged_against_her_own_route_and_the_watcher_says_which_left_it(record):
    entry = next(e for e in record.plan.uavs if e.id == 2)
    assert entry.recovery_time_s is not None
    capture_s = float(int(entry.recovery_time_s))
    on_route = _TwoMothersFlying(record, capture_s + 20.0, capture_s)
    report = execution_report(record, on_route, 250)
    assert [(m.system_id, m.on_route) for m in report.mothers or []] == [(250, True), (251, True)]
    assert report.mother == (report.mothers or [None])[0]
    # 251 flies 3 km north of her eastward route: to her left, negative; 250 stays on hers.
    off = _TwoMothersFlying(record, capture_s + 20.0, capture_s, off_m={251: 3000.0})
    report = execution_report(record, off, 250)
    by_id = {m.system_id: m for m in report.mothers or []}
    assert by_id[250].on_route and not by_id[251].on_route
    assert by_id[251].cross_track_now_m == pytest.approx(-3000.0, abs=1.0)
    assert by_id[251].along_track_time_error_s == pytest.approx(0.0, abs=0.05)
    log = EventLog(None)
    flying = {"now": off}

    class Tracks:
        def __getattr__(self, name):
            return getattr(flying["now"], name)

    watcher = ExecutionWatcher(log, dict, Tracks(), lambda: [record], 250, MonitorThresholds())
    watcher.check()
    watcher.check()

    def off_route() -> list[tuple[int, str]]:
        return [
            (e.data["system_id"], e.data["plan_id"])
            for e in log.after(0)
            if e.kind == "mother_route_change" and e.data["cause"] == "off_route"
        ]

    assert off_route() == [(251, record.id)]  # once, and only hers
    flying["now"] = on_route
    watcher.check()
    flying["now"] = _TwoMothersFlying(record, capture_s + 20.0, capture_s, off_m={250: -3000.0, 251: 3000.0})
    watcher.check()
    # 251 back on her route, then off again (news again), and 250 off hers: in the plan's order of mothers.
    assert off_route() == [(251, record.id), (250, record.id), (251, record.id)]
