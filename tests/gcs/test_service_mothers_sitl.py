"""Two mothers on the simulator over real MAVLink: the service told both (RECOVERY_MOTHER_SYSTEM_IDS=250,251)
makes a live plan across them, uploads it with start, each UAV's mission names its mother (a DO_FOLLOW item, read
back from the simulator by a pymavlink ground station), and the first recoveries are captured by the mother
the plan gave them (the simulator's own capture events say which mother caught each UAV), as the service's
capture events say too."""

from __future__ import annotations

import pytest

from links.mavlink_dialect import get_mavutil
from tests.gcs.sitl_service import START_UTC_S, service_on_simulator, stream_events, wait_for
from tests.sim.helpers import Gcs

SPEEDUP = 32.0
LEAD_TIME_S = 240.0  # 7.5 s of wall time at SPEEDUP: two route downloads, the plan and 60 uploads
CAPTURES_PER_MOTHER = 2  # the first recoveries of each mother are waited for
MISSIONS_READ_PER_MOTHER = 2


@pytest.mark.sitl
@pytest.mark.timeout(60)
def test_a_live_plan_across_two_mothers_is_flown_each_uav_to_its_own_mother(tmp_path):
    with service_on_simulator(tmp_path, "two_mothers_60.json", SPEEDUP, extra_links=1) as (
        simulator,
        client,
        scenario,
        (station_port,),
    ):
        # The live plan is made in the plane the simulator flies, the example's: its origin is about the middle
        # of the operation (every route point within 300 km of it).
        origin = {
            "lat_deg": scenario.origin.lat_deg,
            "lon_deg": scenario.origin.lon_deg,
            "alt_m": scenario.origin.alt_m,
        }
        assert [m["system_id"] for m in client.get("/mothers").json()["mothers"]] == [250, 251]
        made = client.post("/plans", json={"source": "live", "lead_time_s": LEAD_TIME_S, "origin": origin})
        assert made.status_code == 201, made.text
        record = made.json()
        epoch_s = record["epoch_utc_s"] - START_UTC_S
        upload = client.post(f"/plans/{record['id']}/upload", json={"start": True})
        assert upload.status_code == 200 and upload.json()["state"] == "done", upload.text
        plan = record["plan"]
        assert [m["system_id"] for m in plan["mothers"]] == [250, 251]
        assert all(m["recovered"] >= CAPTURES_PER_MOTHER for m in plan["mothers"]), plan["mothers"]
        planned_mother = {e["system_id"]: e["mother_system_id"] for e in plan["uavs"] if e["recovered"]}
        planned_s = {e["system_id"]: epoch_s + e["recovery_time_s"] for e in plan["uavs"] if e["recovered"]}

        # Each mother's first UAVs took a mission naming her (MAV_CMD_DO_FOLLOW, param1 her system id).
        station = Gcs(station_port)
        try:
            do_follow = get_mavutil().mavlink.MAV_CMD_DO_FOLLOW
            for mother in plan["mothers"]:
                for uav_id in mother["sequence"][:MISSIONS_READ_PER_MOTHER]:
                    system_id = next(e["system_id"] for e in plan["uavs"] if e["id"] == uav_id)
                    items = station.download(system_id)
                    assert items is not None, f"UAV {system_id}'s mission could not be read back"
                    named = [int(item.param1) for item in items if item.command == do_follow]
                    assert named == [mother["system_id"]], (system_id, named)
        finally:
            station.close()

        # Up to each mother's CAPTURES_PER_MOTHER-th planned recovery, and some slack for the capture report.
        until_s = epoch_s + max(m["recovery_times_s"][CAPTURES_PER_MOTHER - 1] for m in plan["mothers"]) + 20.0

        def captures_by_mother() -> dict[int, list[tuple[int, float]]]:
            """(UAV, simulated capture time) of each capture, by the mother who made it."""
            found: dict[int, list[tuple[int, float]]] = {250: [], 251: []}
            for event in simulator.events():
                if event.kind == "capture" and event.mother_id in found:
                    found[event.mother_id].append((event.uav_id, event.time_s))
            return found

        def enough() -> bool:
            return all(len(v) >= CAPTURES_PER_MOTHER for v in captures_by_mother().values())

        wait_s = (until_s - simulator.sim_time_s) / SPEEDUP + 5.0
        wait_for(f"{CAPTURES_PER_MOTHER} captures by each mother", wait_s, enough)
        for mother_id, captures in captures_by_mother().items():
            for uav_id, time_s in captures:
                assert planned_mother[uav_id] == mother_id, (uav_id, mother_id)
                # She enters the capture radius a couple of seconds before the planned instant.
                assert time_s == pytest.approx(planned_s[uav_id], abs=5.0), (uav_id, time_s, planned_s[uav_id])

        # The service's capture events name the mother too, the one the simulator says caught the UAV.
        caught_by = {
            uav_id: mother_id for mother_id, captures in captures_by_mother().items() for uav_id, _ in captures
        }

        def service_captures() -> dict[int, int] | None:
            named = {
                e["data"]["system_id"]: e["data"].get("mother_system_id")
                for e in stream_events(client)
                if e["kind"] == "capture"
            }
            return named if set(caught_by) <= set(named) else None

        named = wait_for("the service's capture events", 15.0, service_captures, period_s=0.5)
        assert {sid: named[sid] for sid in caught_by} == caught_by
