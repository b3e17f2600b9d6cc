"""Auto-replan's triggers over real MAVLink on the simulator, each from a fault the simulator injects (sim.faults)
into a swarm flying its uploaded plan, in one flight, spaced so that each makes its own replan:

- a UAV joins (uav_join): it alone is planned and uploaded, the swarm's recoveries kept;
- a capture fails (capture_failed): the missed UAV is planned again (re-queued, or said unrecoverable);
- the mother gets a new route leg (mother_reroute): her route is read again and the flying UAVs replanned on it.

The tests/gcs/test_service_auto_replan.py test covers the fourth trigger, a UAV back in AUTO behind its plan.
"""

from __future__ import annotations

import math

import pytest

from tests.gcs.sitl_service import START_UTC_S, fly_live_plan, service_on_simulator, stream_events, wait_for

SPEEDUP = 20.0
LEAD_TIME_S = 60.0
# Vehicle seconds. examples/swarm10_straight.json: the mother flies north from (100, 0) km at 150 m/s; the
# plan's first recovery, of UAV 8, comes about 400 s after its epoch (before 150 s), the last near 800 s.
JOINING_UAV, JOIN_AT_S = 31, 200.0
MISSING_UAV = 8
REROUTE_AT_S = 600.0
# A gentle left turn, towards the UAVs still to recover (west of her line, 140-150 km north): they can still
# meet her on the new route.
REROUTE_ARC_RADIUS_M = 50_000.0
FAULTS = [
    {"kind": "capture_failed", "at_s": 0.0, "uav_id": MISSING_UAV},
    # Ahead of her, heading towards her: she can catch it once it has turned about.
    {
        "kind": "uav_join",
        "at_s": JOIN_AT_S,
        "uavs": [{"id": JOINING_UAV, "east_m": 106_000.0, "north_m": 100_000.0, "heading_deg": 180.0}],
    },
    {
        "kind": "mother_reroute",
        "at_s": REROUTE_AT_S,
        "segments": [
            {"kind": "line", "length_m": 10_000.0},
            {
                "kind": "arc",
                "length_m": REROUTE_ARC_RADIUS_M * math.pi / 18,
                "radius_m": REROUTE_ARC_RADIUS_M,
                "turn": "left",
            },
            {"kind": "line", "length_m": 200_000.0},
        ],
    },
]


def _replan_for(events: list[dict], words: str) -> dict | None:
    """The first replan event whose reason holds `words`."""
    return next((e for e in events if e["kind"] == "replan" and words in (e["data"]["reason"] or "")), None)


def _upload_of(events: list[dict], plan_id: str) -> dict | None:
    return next((e for e in events if e["kind"] == "upload" and e["data"]["plan_id"] == plan_id), None)


@pytest.mark.sitl
@pytest.mark.timeout(240)
def test_a_join_a_miss_and_a_reroute_each_replan_what_they_concern(tmp_path):
    with service_on_simulator(
        tmp_path,
        "swarm10_straight.json",
        SPEEDUP,
        faults=FAULTS,
        auto_replan=True,
        auto_replan_lead_time_s=60.0,
        auto_replan_min_interval_s=0.5,
        monitor_missed_after_s=3.0,
    ) as (simulator, client, _scenario, _ports):
        first, epoch_sim_s = fly_live_plan(client, LEAD_TIME_S)
        assert epoch_sim_s < JOIN_AT_S - 30.0, "the plan came too late for the faults"
        planned = [u["id"] for u in first["plan"]["uavs"] if u["recovered"]]
        assert MISSING_UAV in planned, first["plan"]["solver"]

        wanted = (f"UAV {JOINING_UAV} new", f"UAV {MISSING_UAV} missed", "mother route changed")

        def replanned_all() -> bool:
            events = stream_events(client)
            replans = [_replan_for(events, words) for words in wanted]
            uploaded = all(replan and _upload_of(events, replan["data"]["plan_id"]) for replan in replans)
            return uploaded or simulator.sim_time_s > REROUTE_AT_S + 2 * LEAD_TIME_S

        wait_for("the three replans and their uploads", (REROUTE_AT_S + 60.0) / SPEEDUP * 2 + 30, replanned_all, 0.5)
        events = stream_events(client)
        summary = [
            (e["id"], e["kind"], e["data"].get("reason") or e["data"].get("uav_id"))
            for e in events
            if e["kind"] in ("replan", "upload", "miss", "mother_route_change") or e["kind"] == "vehicle_seen"
        ]
        for words in wanted:
            assert _replan_for(events, words) is not None, (words, summary)
        records = {
            e["data"]["plan_id"]: client.get(f"/plans/{e['data']['plan_id']}").json()
            for e in events
            if e["kind"] in ("plan", "replan")
        }

    joined = _replan_for(events, f"UAV {JOINING_UAV} new")
    joined_record = records[joined["data"]["plan_id"]]
    assert [u["id"] for u in joined_record["scenario"]["uavs"]] == [JOINING_UAV]
    assert joined_record["replaces"] == first["id"]
    [joined_uav] = joined_record["plan"]["uavs"]
    assert joined_uav["recovered"], joined_uav
    # It alone is uploaded; the swarm's recoveries are kept, spaced by the service time from its own.
    assert _upload_of(events, joined_record["id"])["data"]["uploaded_uavs"] == [JOINING_UAV]
    kept = joined_record["scenario"]["committed_recovery_times_s"]
    assert len(kept) == len(planned)
    tau_s = joined_record["scenario"]["recovery"]["service_time_s"]
    assert all(abs(joined_uav["recovery_time_s"] - t) >= tau_s - 1e-6 for t in kept)

    missed = _replan_for(events, f"UAV {MISSING_UAV} missed")
    missed_record = records[missed["data"]["plan_id"]]
    assert [u["id"] for u in missed_record["scenario"]["uavs"]] == [MISSING_UAV]
    [again] = missed_record["plan"]["uavs"]
    # Re-queued, or said why not: on this straight route the mother, faster than the UAV, has passed it.
    assert again["recovered"] or again["reason"], again
    uploaded = _upload_of(events, missed_record["id"])["data"]["uploaded_uavs"]
    assert uploaded == ([MISSING_UAV] if again["recovered"] else []), (uploaded, again)

    rerouted = _replan_for(events, "mother route changed")
    rerouted_record = records[rerouted["data"]["plan_id"]]
    route = rerouted_record["scenario"]["mother"]["route"]
    arcs = [s for s in route["segments"] if s["kind"] == "arc"]
    assert arcs and arcs[0]["radius_m"] == pytest.approx(REROUTE_ARC_RADIUS_M, rel=1e-3), route
    # Her route from where she is at the replan's epoch, still on the 10 km leg north from her old line.
    epoch_sim_s = rerouted_record["epoch_utc_s"] - START_UTC_S
    assert REROUTE_AT_S < epoch_sim_s < REROUTE_AT_S + LEAD_TIME_S + 10.0 / 150.0 * 1000.0
    assert (route["start"]["east_m"], route["start"]["north_m"]) == pytest.approx(
        (100_000.0, 150.0 * epoch_sim_s), abs=500.0
    ), route["start"]
    # Every UAV flying and not captured is planned again on her new route (or kept, on final approach): the ones
    # no plan recovered so far (they hold no slot, so none is kept) and the joined one among them.
    captured = {e["data"]["uav_id"] for e in events if e["kind"] == "capture" and e["id"] < rerouted["id"]}
    replanned_ids = {u["id"] for u in rerouted_record["scenario"]["uavs"]}
    never_planned = {u["id"] for u in first["plan"]["uavs"] if not u["recovered"]}
    assert not replanned_ids & captured, (replanned_ids, captured)
    assert never_planned | {JOINING_UAV} <= replanned_ids | captured, replanned_ids
    # Her new route keeps some in reach; those, and only those, get new missions.
    on_new_route = sorted(u["id"] for u in rerouted_record["plan"]["uavs"] if u["recovered"])
    assert on_new_route, rerouted_record["plan"]["uavs"]
    assert sorted(_upload_of(events, rerouted_record["id"])["data"]["uploaded_uavs"]) == on_new_route
