"""Auto-replan across two mothers on the simulator over real MAVLink: a UAV whose capture by mother A fails (the
simulator's capture_failed fault, sim.faults) is re-queued by the service and captured by mother B, the one that
can still recover it.

Geometry (local metres, both mothers east at 150 m/s on parallel lines, the UAVs' speed 100 m/s): mother A (250)
from (0, 0) along north = 0; mother B (251) from (-20, -4) km along north = -4 km, 20 km behind A. UAV 1 starts
60 km ahead of A on her line, flying west towards her: A recovers it first (they meet about 240 s after the start;
B could only later). 60 km rather than less, so that a plan made late on a loaded machine (seconds of wall time are
a minute of flight at 20x) still finds A ahead of the UAV. After the failed capture the UAV flies on east behind
A, on her line: A, faster, pulls away and can never be reached again, while B comes up from behind, 4 km to the
south, 50 m/s faster than the UAV, and recovers it a few minutes later (the planner's windows: none on A's route,
B's from about 180 s after the replan's epoch).
"""

from __future__ import annotations

import json

import pytest

from tests.gcs.sitl_service import START_UTC_S, fly_live_plan, service_on_simulator, stream_events, wait_for

SPEEDUP = 20.0
LEAD_TIME_S = 40.0  # 2 s of wall time: two route downloads, the plan and one upload
MOTHER_A, MOTHER_B = 250, 251
UAV = 1


def _line(east_m: float, north_m: float) -> dict:
    start = {"east_m": east_m, "north_m": north_m, "heading_deg": 90.0}
    return {"start": start, "segments": [{"kind": "line", "length_m": 400_000.0}]}


SCENARIO = {
    "name": "two mothers, one behind the other: a UAV missed by the first is caught by the second",
    "mothers": [
        {"system_id": MOTHER_A, "speed_m_s": 150.0, "route": _line(0.0, 0.0)},
        {"system_id": MOTHER_B, "speed_m_s": 150.0, "route": _line(-20_000.0, -4_000.0)},
    ],
    "uavs": [{"id": UAV, "east_m": 60_000.0, "north_m": 0.0, "heading_deg": 270.0}],
}


@pytest.mark.sitl
@pytest.mark.timeout(60)
def test_a_uav_missed_by_one_mother_is_replanned_and_caught_by_the_other(tmp_path):
    file = tmp_path / "two_mothers_in_line.json"
    file.write_text(json.dumps(SCENARIO))
    with service_on_simulator(
        tmp_path,
        str(file),  # absolute: read from here rather than examples/
        SPEEDUP,
        faults=[{"kind": "capture_failed", "at_s": 0.0, "uav_id": UAV}],
        auto_replan=True,
        auto_replan_lead_time_s=30.0,
        auto_replan_min_interval_s=0.5,
        monitor_missed_after_s=3.0,
    ) as (simulator, client, _scenario, _ports):
        first, epoch_sim_s = fly_live_plan(client, LEAD_TIME_S)
        [planned] = first["plan"]["uavs"]
        assert planned["recovered"] and planned["mother_system_id"] == MOTHER_A, planned

        def sim_event(kind: str, mother_id: int):
            return next(
                (e for e in simulator.events() if e.kind == kind and e.uav_id == UAV and e.mother_id == mother_id),
                None,
            )

        failed_until_s = epoch_sim_s + planned["recovery_time_s"] + 20.0
        failed = wait_for(
            "the failed capture by mother A",
            (failed_until_s - simulator.sim_time_s) / SPEEDUP + 5.0,
            lambda: sim_event("capture_failed", MOTHER_A),
        )

        def replanned() -> tuple[dict, dict] | None:
            events = stream_events(client)
            replan = next(
                (e for e in events if e["kind"] == "replan" and f"UAV {UAV} missed" in (e["data"]["reason"] or "")),
                None,
            )
            if replan is None:
                return None
            assert replan["data"].get("plan_id"), replan  # a plan, not a failed replan
            upload = next(
                (e for e in events if e["kind"] == "upload" and e["data"]["plan_id"] == replan["data"]["plan_id"]),
                None,
            )
            return (replan, upload) if upload is not None else None

        replan, upload = wait_for("the replan of the missed UAV and its upload", 15.0, replanned, period_s=0.25)
        record = client.get(f"/plans/{replan['data']['plan_id']}").json()
        assert record["replaces"] == first["id"]
        assert [m["system_id"] for m in record["scenario"]["mothers"]] == [MOTHER_A, MOTHER_B]
        [again] = record["plan"]["uavs"]
        # A cannot be reached any more; B can.
        assert again["recovered"] and again["mother_system_id"] == MOTHER_B, again
        assert again["windows_by_mother_s"][0] == [], again
        assert upload["data"]["uploaded_uavs"] == [UAV]
        replan_epoch_sim_s = record["epoch_utc_s"] - START_UTC_S
        assert replan_epoch_sim_s > failed.time_s

        planned_b_s = replan_epoch_sim_s + again["recovery_time_s"]
        caught = wait_for(
            "the capture by mother B",
            (planned_b_s + 20.0 - simulator.sim_time_s) / SPEEDUP + 5.0,
            lambda: sim_event("capture", MOTHER_B),
        )
        # She enters the capture radius a couple of seconds before the planned instant.
        assert caught.time_s == pytest.approx(planned_b_s, abs=5.0), (caught.time_s, planned_b_s)

        def service_capture() -> dict | None:
            return next(
                (e for e in stream_events(client) if e["kind"] == "capture" and e["data"]["system_id"] == UAV), None
            )

        capture = wait_for("the service's capture event", 10.0, service_capture, period_s=0.5)
        assert capture["data"]["mother_system_id"] == MOTHER_B
