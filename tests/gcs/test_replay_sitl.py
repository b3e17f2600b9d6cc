"""A flight recorded by the service (RECOVERY_TLOG_DIR) on the simulator, replayed by `recovery replay` into a
fresh service with a new database, gives the same vehicle list and the same live plans: on the mother's mission
route (RECOVERY_MOTHER_ROUTE_SOURCE=auto, as `make demo` plans), downloaded from the replay, the same route, epoch,
order and recovery times; and on her route predicted from her track, the same too. pymavlink's mavlogdump.py reads
the recorded log.

Like with like: a live plan's epoch is the newest vehicle time heard plus the lead time (vehicle clocks only),
so both services must have heard the same last frame. The live run therefore stops the simulator before it
plans: the log then ends where the service's knowledge ends. Her mission is downloaded while she flies
(GET /mother/route, which caches it): that download, her MISSION_COUNT and items, is in the log, and it is what
the replay answers the fresh service's download with. The replay lingers after its last frame (--linger-s) so
the fresh service can download it there, and is ended with Ctrl-C (SIGINT) once it has.

The predicted route reads her track back from the vehicle time *now*, which the service extrapolates with its
ground clock; the fit itself uses the 30 s before her newest sample, so both plans see the same samples as long
as each is asked for within 30 vehicle seconds of her last frame (3 s of wall time: the recording ran at 8 vehicle
seconds per ground second, the replay at 1.25x that). So that plan is asked for first, in both services.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from gcs.core.config import Settings
from links.tlog import read_tlog
from tests.gcs.service_helpers import client_for, free_udp_port
from tests.gcs.sitl_service import MOTHER_SYSTEM_ID, service_on_simulator, wait_for

SPEEDUP = 8.0
REPLAY_SPEEDUP = 1.25
LEAD_TIME_S = 30.0
ROOT = Path(__file__).resolve().parents[2]
MAVLOGDUMP = Path(sys.executable).parent / "mavlogdump.py"
# The same in both services: her mission route when it can be downloaded (else her track), and vehicles not
# stale for a while after the stream ends (staleness is ground time: the plan must not depend on how quickly it
# is asked for).
COMMON = dict(mother_route_source="auto", stale_after_s=20.0)
# What a vehicle view says about the vehicle, not about when it was last heard.
UNTIMED = ("age_s", "stale")


def _vehicles(client) -> list[dict]:
    views = sorted(client.get("/vehicles").json(), key=lambda v: v["system_id"])
    return [{k: v for k, v in view.items() if k not in UNTIMED} for view in views]


def _live_plan(client, route_source: str | None = None) -> dict:
    request = {"source": "live", "lead_time_s": LEAD_TIME_S, "name": "replay test"}
    if route_source is not None:
        request["mother_route_source"] = route_source
    made = client.post("/plans", json=request)
    assert made.status_code == 201, made.text
    return made.json()


def _what_a_plan_decides(record: dict) -> dict:
    plan = record["plan"]
    return {
        "epoch_utc_s": record["epoch_utc_s"],
        "sequence": plan["sequence"],
        "recovery_times_s": {u["id"]: u["recovery_time_s"] for u in plan["uavs"]},
        "objective": plan["objective"],
        "scenario": record["scenario"],  # the UAVs' states and the mother's route, as planned on
    }


def _mother_route(client) -> dict:
    route = client.get("/mother/route")
    assert route.status_code == 200, route.text
    return route.json()


@pytest.mark.sitl
@pytest.mark.timeout(150)
def test_a_replayed_flight_rebuilds_the_vehicles_and_the_live_plans_with_her_downloaded_mission(tmp_path):
    tlog_dir = tmp_path / "tlogs"
    (tmp_path / "live").mkdir()
    flight = service_on_simulator(
        tmp_path / "live", "swarm10_maneuvering.json", SPEEDUP, tlog_dir=str(tlog_dir), **COMMON
    )
    with flight as (simulator, client, _scenario, _ports):
        wait_for("40 s of the mother's track", 30, lambda: simulator.sim_time_s > 40.0)
        live_route = _mother_route(client)  # her mission, downloaded while she flies (and cached)
        simulator.stop()  # the flight ends: from here the log and the service know the same frames
        time.sleep(0.3)  # the last datagrams reach the service
        live_vehicles = _vehicles(client)
        live_predicted = _live_plan(client, "predicted")
        live = _live_plan(client)
    (log,) = sorted(tlog_dir.glob("*.tlog"))
    records = list(read_tlog(log))
    assert "mother route predicted from her track" in live_predicted["scenario"]["description"]
    assert "predicted" not in live["scenario"]["description"]  # her mission's route
    assert {v["system_id"] for v in live_vehicles} == {*range(1, 11), MOTHER_SYSTEM_ID}

    # pymavlink's log dumper reads the service's log: every record, the vehicles' telemetry and her mission among
    # them.
    dumped = subprocess.run(
        [sys.executable, str(MAVLOGDUMP), "--format", "json", str(log)], capture_output=True, text=True, timeout=60
    )
    assert dumped.returncode == 0, dumped.stderr
    lines = [json.loads(line) for line in dumped.stdout.splitlines() if line.startswith("{")]
    kinds = Counter(line["meta"]["type"] for line in lines)
    assert sum(kinds.values()) == len(records)
    assert kinds["HEARTBEAT"] > 0 and kinds["SYSTEM_TIME"] > 0 and kinds["GLOBAL_POSITION_INT"] > 0
    # Her answer to the service's download (mavlogdump's JSON names no sender; nothing else sends a count to 255).
    (her_count,) = [line["data"] for line in lines if line["meta"]["type"] == "MISSION_COUNT"]
    assert her_count["target_system"] == 255 and her_count["count"] == live_route["item_count"]
    print(f"\nrecorded {len(records)} frames over {(records[-1].time_s - records[0].time_s):.1f} s: {dict(kinds)}")

    port = free_udp_port()
    fresh = Settings(
        database_path=str(tmp_path / "replayed.sqlite3"),  # a new database: nothing carried over
        planning_executor="thread",
        mavlink_urls=f"udpin:127.0.0.1:{port}",
        api_token=None,
        mother_system_id=MOTHER_SYSTEM_ID,
        **COMMON,
    )
    command = [
        *(sys.executable, "-m", "gcs.cli", "replay", str(log), "--mavlink", f"udpout:127.0.0.1:{port}"),
        *("--speedup", str(REPLAY_SPEEDUP), "--linger-s", "60"),
    ]
    with client_for(fresh) as client:
        started_s = time.monotonic()
        replay = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        told: list[str] = []
        reader = threading.Thread(target=lambda: told.extend(iter(replay.stderr.readline, "")), daemon=True)
        reader.start()
        try:
            wait_for("the replay's last frame", 60, lambda: any("every frame sent" in line for line in told))
            replay_wall_s = time.monotonic() - started_s
            replayed_vehicles = _vehicles(client)
            replayed_predicted = _live_plan(client, "predicted")
            replayed = _live_plan(client)  # downloads her mission from the replay
            replayed_route = _mother_route(client)
        finally:
            replay.send_signal(signal.SIGINT)  # ends the linger: the replay prints its summary and exits 0
            code = replay.wait(timeout=10)
            reader.join(5)
    stderr = "".join(told)
    print(stderr.strip())
    print(f"replayed in {replay_wall_s:.1f} s of wall time")
    assert code == 0, stderr
    assert "of ground stations (255/190) not re-sent" in stderr
    assert f"the log holds downloads of the missions of system(s) {MOTHER_SYSTEM_ID}" in stderr
    assert f"answering system 255's download of system {MOTHER_SYSTEM_ID}'s mission with the" in stderr
    assert "frames in answer to mission downloads" in stderr

    assert replayed_vehicles == live_vehicles  # positions, clocks, modes, even the packet counts
    assert replayed_route == live_route  # her mission, downloaded from the replay
    assert "predicted" not in replayed["scenario"]["description"]
    assert _what_a_plan_decides(replayed) == _what_a_plan_decides(live)
    assert _what_a_plan_decides(replayed_predicted) == _what_a_plan_decides(live_predicted)
    assert live["plan"]["recovered"] >= 1
