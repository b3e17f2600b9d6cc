"""The execution monitor's states over real MAVLink on the simulator, from faults the simulator injects (sim.faults)
into a swarm flying its uploaded plan, auto-replan off, so that each fault shows as it is:

- a UAV whose radio goes quiet (uav_link_loss) is `lost` while unheard, then `on_track` again (it flew its
  mission meanwhile), and is captured;
- a UAV held in LOITER for a short while (uav_loiter) is `deviating` back in AUTO, off its path beyond the
  deviating cross-track threshold but inside the off-plan one (10 s on its 2 km circle: about 250 m). Its
  LOITER lasts half a wall second at 20x, less than the 1 s between heartbeats, so its mode may not be heard
  (when it is, the state is `off_plan`: tests/gcs/test_service_monitor.py holds a UAV in LOITER for that).
  Back late and off its line, it may then miss its slot, with auto-replan off;
- a UAV whose capture fails (capture_failed) is `missed` RECOVERY_MONITOR_MISSED_AFTER_S after its slot;
- the others are `captured`.

The states come from the service's event stream (the watcher's deviation, capture and miss events), so every
change is seen, however short, and /execution agrees at the end.
"""

from __future__ import annotations

import pytest

from tests.gcs.sitl_service import fly_live_plan, service_on_simulator, stream_events, wait_for

SPEEDUP = 20.0
LEAD_TIME_S = 60.0
# In vehicle seconds. The plan's recoveries of examples/swarm10_straight.json come 400-800 s after its epoch,
# first UAV 8, last UAV 6; the epoch is before 150 s (the plan is made once every vehicle is heard).
MISSING_UAV = 8
LOST_UAV, LOST_AT_S, LOST_FOR_S = 6, 200.0, 100.0  # 5 s of wall time at 20x: beyond the 3 s of staleness
LOITERING_UAV, LOITER_AT_S, LOITER_FOR_S = 4, 250.0, 10.0
FAULTS = [
    {"kind": "capture_failed", "at_s": 0.0, "uav_id": MISSING_UAV},
    {"kind": "uav_link_loss", "at_s": LOST_AT_S, "uav_id": LOST_UAV, "duration_s": LOST_FOR_S},
    {"kind": "uav_loiter", "at_s": LOITER_AT_S, "uav_id": LOITERING_UAV, "duration_s": LOITER_FOR_S},
]
MISSED_AFTER_S = 3.0


def _states(events: list[dict], uav_id: int) -> list[tuple[str, str | None]]:
    """(state, mode) of one UAV in the order the watcher reported them."""
    return [
        (e["data"]["state"], e["data"]["mode"])
        for e in events
        if e["kind"] in ("deviation", "capture", "miss") and e["data"]["uav_id"] == uav_id
    ]


@pytest.mark.sitl
@pytest.mark.timeout(240)
def test_lost_deviating_off_plan_missed_and_captured_from_injected_faults(tmp_path):
    with service_on_simulator(
        tmp_path, "swarm10_straight.json", SPEEDUP, faults=FAULTS, monitor_missed_after_s=MISSED_AFTER_S
    ) as (simulator, client, _scenario, _ports):
        record, epoch_sim_s = fly_live_plan(client, LEAD_TIME_S)
        assert epoch_sim_s < LOST_AT_S - 50.0, "the plan came too late for the faults"
        planned = {u["id"]: u for u in record["plan"]["uavs"] if u["recovered"]}
        assert {MISSING_UAV, LOST_UAV, LOITERING_UAV} <= set(planned), record["plan"]["solver"]
        last_slot_sim_s = epoch_sim_s + max(u["recovery_time_s"] for u in planned.values())

        def settled() -> bool:
            # Every planned UAV captured or missed, or the flight past its last slot with room for a miss.
            done = {e["data"]["uav_id"] for e in stream_events(client) if e["kind"] in ("capture", "miss")}
            return set(planned) <= done or simulator.sim_time_s > last_slot_sim_s + MISSED_AFTER_S + 20.0

        wait_for("every planned UAV captured or missed", (last_slot_sim_s + 60.0) / SPEEDUP * 2 + 30, settled, 0.5)
        events = stream_events(client)
        execution = {u["id"]: u for u in client.get(f"/plans/{record['id']}/execution").json()["uavs"]}

    lost = _states(events, LOST_UAV)
    assert ("lost", "AUTO") in lost, lost
    after_lost = lost[lost.index(("lost", "AUTO")) + 1 :]
    assert after_lost and after_lost[0] == ("on_track", "AUTO"), lost
    assert after_lost[-1][0] == "captured", lost
    vehicle_events = [(e["kind"], e["data"].get("system_id")) for e in events if e["kind"].startswith("vehicle_")]
    lost_at = vehicle_events.index(("vehicle_lost", LOST_UAV))
    assert ("vehicle_seen", LOST_UAV) in vehicle_events[lost_at:], vehicle_events

    loiter = _states(events, LOITERING_UAV)
    assert ("deviating", "AUTO") in loiter, loiter
    assert all(state == "off_plan" for state, mode in loiter if mode == "LOITER"), loiter

    assert _states(events, MISSING_UAV) == [("missed", "AUTO")]
    [miss] = [e for e in events if e["kind"] == "miss" and e["data"]["uav_id"] == MISSING_UAV]
    assert miss["data"]["plan_id"] == record["id"]
    captured = {e["data"]["uav_id"] for e in events if e["kind"] == "capture"}
    assert captured >= set(planned) - {MISSING_UAV, LOITERING_UAV}, (captured, sorted(planned))
    assert execution[MISSING_UAV]["state"] == "missed"
    assert all(execution[uav_id]["state"] == "captured" for uav_id in captured)
