"""Auto-replan over real MAVLink on the simulator: a UAV that another ground station holds in LOITER is left to
it; once back in AUTO and behind its plan, it alone is replanned and re-uploaded, around the others' recoveries,
which keep their missions."""

from __future__ import annotations

import time

import pytest

from links.mavlink_dialect import get_mavutil
from sim.aircraft import MODE_AUTO, MODE_LOITER
from tests.gcs.sitl_service import START_UTC_S, fly_live_plan, service_on_simulator, stream_events, wait_for

SPEEDUP = 20.0
LEAD_TIME_S = 60.0
# Vehicle seconds: the UAV comes back about this far behind its plan, beyond the deviating 5 s. A longer hold
# can leave it unrecoverable (the mother passes before it can reach her route): the replan then says so.
LOITER_S = 10.0


def _auto_replanning_service(tmp_path):
    """swarm10_straight at SPEEDUP with auto-replan on (60 s of lead, replans 0.5 s apart), and a second
    simulator link for the other ground station that switches modes."""
    return service_on_simulator(
        tmp_path,
        "swarm10_straight.json",
        SPEEDUP,
        extra_links=1,
        auto_replan=True,
        auto_replan_lead_time_s=60.0,
        auto_replan_min_interval_s=0.5,
    )


@pytest.mark.sitl
@pytest.mark.timeout(180)
def test_a_uav_back_from_loiter_is_replanned_and_uploaded_alone(tmp_path):
    with _auto_replanning_service(tmp_path) as (simulator, client, _scenario, (other_port,)):
        first, epoch_sim_s = fly_live_plan(client, LEAD_TIME_S)
        wait_for("30 s of the plan flown", 60, lambda: simulator.sim_time_s > epoch_sim_s + 30.0)
        recovered = [u for u in first["plan"]["uavs"] if u["recovered"]]
        assert len(recovered) >= 2, first["plan"]["solver"]
        # The UAV with the latest recovery has the most time in hand.
        held = max(recovered, key=lambda u: u["recovery_time_s"])["id"]

        other = get_mavutil().mavlink_connection(
            f"udpout:127.0.0.1:{other_port}", source_system=254, source_component=190
        )
        flag = get_mavutil().mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

        def switch(mode: int, name: str) -> None:
            deadline = time.monotonic() + 15.0
            while time.monotonic() < deadline:
                other.mav.set_mode_send(held, flag, mode)
                time.sleep(0.3)
                if any(v["system_id"] == held and v["mode"] == name for v in client.get("/vehicles").json()):
                    return
            pytest.fail(f"UAV {held} did not switch to {name}")

        try:
            switch(MODE_LOITER, "LOITER")
            held_from_s = simulator.sim_time_s
            wait_for("the loiter", 30, lambda: simulator.sim_time_s > held_from_s + LOITER_S)
            # Held by someone else: no replan for it (its off_plan event says LOITER and triggers nothing).
            assert not [e for e in stream_events(client) if e["kind"] == "replan"]
            switch(MODE_AUTO, "AUTO")
        finally:
            other.close()

        def replanned_upload():
            uploads = [
                e for e in stream_events(client) if e["kind"] == "upload" and e["data"]["plan_id"] != first["id"]
            ]
            return uploads[0] if uploads else None

        upload_event = wait_for("the auto-replan's upload", 60, replanned_upload)
        replan = client.get(f"/plans/{upload_event['data']['plan_id']}").json()
    # Only the UAV back from its loiter is replanned and re-uploaded; the others keep their recoveries, which
    # the new plan keeps the service time from.
    assert upload_event["data"]["uploaded_uavs"] == [held], (upload_event, replan["plan"]["uavs"])
    assert upload_event["data"]["start"] is True
    assert replan["replaces"] == first["id"] and f"UAV {held}" in replan["reason"]
    assert [u["id"] for u in replan["scenario"]["uavs"]] == [held]
    kept = replan["scenario"]["committed_recovery_times_s"]
    # The first recovery is minutes after the replan: none is captured yet, so every other one is kept.
    assert len(kept) == len(recovered) - 1
    tau_s = replan["scenario"]["recovery"]["service_time_s"]
    times = [u["recovery_time_s"] for u in replan["plan"]["uavs"] if u["recovered"]]
    assert all(abs(t - c) >= tau_s - 1e-6 for t in times for c in kept)


@pytest.mark.sitl
@pytest.mark.timeout(180)
def test_the_mother_leaving_her_route_is_a_replan_on_her_route_predicted_from_her_track(tmp_path):
    with _auto_replanning_service(tmp_path) as (simulator, client, scenario, (other_port,)):
        first, epoch_sim_s = fly_live_plan(client, LEAD_TIME_S)
        wait_for("20 s of the plan flown", 60, lambda: simulator.sim_time_s > epoch_sim_s + 20.0)
        execution = client.get(f"/plans/{first['id']}/execution").json()
        assert execution["mother"]["on_route"], execution["mother"]
        assert abs(execution["mother"]["cross_track_now_m"]) < 50.0, execution["mother"]

        other = get_mavutil().mavlink_connection(
            f"udpout:127.0.0.1:{other_port}", source_system=254, source_component=190
        )
        flag = get_mavutil().mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        mother_id = simulator.mother_system_id

        def off_route() -> dict | None:
            other.mav.set_mode_send(mother_id, flag, MODE_LOITER)  # again until heard: a datagram may be lost
            changes = [e for e in stream_events(client) if e["kind"] == "mother_route_change"]
            return changes[0] if changes else None

        try:
            change = wait_for("her leaving the planned route", 30, off_route, 0.3)
            left_at_sim_s = simulator.sim_time_s

            def replanned() -> dict | None:
                replans = [e for e in stream_events(client) if e["kind"] == "replan"]
                return replans[0] if replans else None

            replan_event = wait_for("the replan", 30, replanned)
        finally:
            for _ in range(5):
                other.mav.set_mode_send(mother_id, flag, MODE_AUTO)
            other.close()
        record = client.get(f"/plans/{replan_event['data']['plan_id']}").json()
    assert change["data"]["cause"] == "off_route" and change["data"]["plan_id"] == first["id"], change
    offset_m = abs(change["data"]["cross_track_now_m"])
    late_s = abs(change["data"]["along_track_time_error_s"])
    assert offset_m > 1000.0 or late_s > 15.0, change
    assert record["replaces"] == first["id"]
    assert "mother off the planned route" in record["reason"], record["reason"]
    # Planned on her route as her track says she flies it, from where she is at the replan's epoch: circling.
    description = record["scenario"]["description"]
    assert "mother route predicted from her track (turning" in description, description
    assert record["epoch_utc_s"] - START_UTC_S > left_at_sim_s - 5.0
    route_start = record["scenario"]["mother"]["route"]["start"]
    first_start = first["scenario"]["mother"]["route"]["start"]
    assert abs(route_start["east_m"] - first_start["east_m"]) > 100.0 or abs(route_start["heading_deg"]) > 10.0
