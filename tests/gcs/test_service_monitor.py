"""The execution monitor over real MAVLink on the simulator: a swarm flying its uploaded plan is on_track with
small errors; a UAV switched to LOITER by another ground station is off_plan at once, with its mode named."""

from __future__ import annotations

import time

import pytest

from links.mavlink_dialect import get_mavutil
from sim.aircraft import MODE_LOITER
from tests.gcs.sitl_service import fly_live_plan, service_on_simulator, wait_for

SPEEDUP = 20.0
LEAD_TIME_S = 60.0
LOITERING_UAV = 3


@pytest.mark.sitl
@pytest.mark.timeout(180)
def test_on_track_while_flying_the_plan_and_off_plan_once_switched_to_loiter(tmp_path):
    # A second simulator link for the other ground station, the one that switches a UAV's mode.
    with service_on_simulator(tmp_path, "swarm10_straight.json", SPEEDUP, extra_links=1) as (
        simulator,
        client,
        _scenario,
        (other_port,),
    ):
        record, epoch_sim_s = fly_live_plan(client, LEAD_TIME_S)
        wait_for("a minute of the plan flown", 60, lambda: simulator.sim_time_s > epoch_sim_s + 60.0)

        def execution() -> dict[int, dict]:
            return {u["id"]: u for u in client.get(f"/plans/{record['id']}/execution").json()["uavs"]}

        flying = {uid: u for uid, u in execution().items() if u["planned_recovered"]}
        assert flying, "the plan recovers no UAV"
        for uav in flying.values():
            assert uav["state"] == "on_track", uav
            assert uav["mode"] == "AUTO"
            # The simulator's guidance follows the path closely: well inside the deviating thresholds.
            assert abs(uav["along_track_time_error_s"]) < 2.0, uav
            assert abs(uav["cross_track_now_m"]) < 30.0, uav
        assert LOITERING_UAV in flying

        other = get_mavutil().mavlink_connection(
            f"udpout:127.0.0.1:{other_port}", source_system=254, source_component=190
        )
        try:
            mavlink = get_mavutil().mavlink
            deadline = time.monotonic() + 15.0
            seen: dict = {}
            while time.monotonic() < deadline:
                # Sent again until it shows: a datagram may be lost on a loaded machine.
                other.mav.set_mode_send(LOITERING_UAV, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_LOITER)
                time.sleep(0.5)
                seen = execution()[LOITERING_UAV]
                if seen["mode"] == "LOITER":
                    break
            assert seen["mode"] == "LOITER" and seen["state"] == "off_plan", seen
        finally:
            other.close()
        now = execution()
        others = [u for uid, u in now.items() if uid != LOITERING_UAV and uid in flying]
        assert all(u["state"] in ("on_track", "captured") for u in others), others
