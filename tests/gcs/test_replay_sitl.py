"""A flight recorded by the service (RECOVERY_TLOG_DIR) on the simulator, replayed by `recovery replay` into a
fresh service with a new database, gives the same vehicle list and the same live plan: the same epoch, order
and recovery times. pymavlink's mavlogdump.py reads the recorded log.

Like with like: a live plan's epoch is the newest vehicle time heard plus the lead time (vehicle clocks only),
so both services must have heard the same last frame. The live run therefore stops the simulator before it
plans: the log then ends where the service's knowledge ends. The mother's route is predicted from her track
(a replay cannot answer the mission download that `mission`/`auto` would make). That prediction reads her
track back from the vehicle time *now*, which the service extrapolates with its ground clock; the fit itself
uses the 30 s before her newest sample, so both plans see the same samples as long as each is asked for within
30 vehicle seconds of her last frame (here 3 s of wall time: both streams run at 10 vehicle seconds per second).
"""

from __future__ import annotations

import json
import subprocess
import sys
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
# The same in both services: the mother's route from her track, and vehicles not stale for a while after the
# stream ends (staleness is ground time: the plan must not depend on how quickly it is asked for).
COMMON = dict(mother_route_source="predicted", stale_after_s=20.0)
# What a vehicle view says about the vehicle, not about when it was last heard.
UNTIMED = ("age_s", "stale")


def _vehicles(client) -> list[dict]:
    views = sorted(client.get("/vehicles").json(), key=lambda v: v["system_id"])
    return [{k: v for k, v in view.items() if k not in UNTIMED} for view in views]


def _live_plan(client) -> dict:
    made = client.post("/plans", json={"source": "live", "lead_time_s": LEAD_TIME_S, "name": "replay test"})
    assert made.status_code == 201, made.text
    return made.json()


def _what_a_plan_decides(record: dict) -> dict:
    plan = record["plan"]
    return {
        "epoch_utc_s": record["epoch_utc_s"],
        "sequence": plan["sequence"],
        "recovery_times_s": {u["id"]: u["recovery_time_s"] for u in plan["uavs"]},
        "objective": plan["objective"],
        "scenario": record["scenario"],
    }


@pytest.mark.sitl
@pytest.mark.timeout(150)
def test_a_replayed_flight_rebuilds_the_vehicles_and_the_live_plan(tmp_path):
    tlog_dir = tmp_path / "tlogs"
    (tmp_path / "live").mkdir()
    flight = service_on_simulator(
        tmp_path / "live", "swarm10_maneuvering.json", SPEEDUP, tlog_dir=str(tlog_dir), **COMMON
    )
    with flight as (simulator, client, _scenario, _ports):
        wait_for("40 s of the mother's track", 30, lambda: simulator.sim_time_s > 40.0)
        simulator.stop()  # the flight ends: from here the log and the service know the same frames
        time.sleep(0.3)  # the last datagrams reach the service
        live_vehicles = _vehicles(client)
        live = _live_plan(client)
    (log,) = sorted(tlog_dir.glob("*.tlog"))
    records = list(read_tlog(log))
    assert "mother route predicted from her track" in live["scenario"]["description"]
    assert {v["system_id"] for v in live_vehicles} == {*range(1, 11), MOTHER_SYSTEM_ID}

    # pymavlink's log dumper reads the service's log: every record, the vehicles' telemetry among them.
    dumped = subprocess.run(
        [sys.executable, str(MAVLOGDUMP), "--format", "json", str(log)], capture_output=True, text=True, timeout=60
    )
    assert dumped.returncode == 0, dumped.stderr
    kinds = Counter(json.loads(line)["meta"]["type"] for line in dumped.stdout.splitlines() if line.startswith("{"))
    assert sum(kinds.values()) == len(records)
    assert kinds["HEARTBEAT"] > 0 and kinds["SYSTEM_TIME"] > 0 and kinds["GLOBAL_POSITION_INT"] > 0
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
    with client_for(fresh) as client:
        started_s = time.monotonic()
        replay = subprocess.run(
            [
                sys.executable,
                "-m",
                "gcs.cli",
                "replay",
                str(log),
                "--mavlink",
                f"udpout:127.0.0.1:{port}",
                "--speedup",
                str(REPLAY_SPEEDUP),
            ],
            capture_output=True,
            text=True,
            timeout=90,
            cwd=ROOT,
        )
        replay_wall_s = time.monotonic() - started_s
        assert replay.returncode == 0, replay.stderr
        replayed_vehicles = _vehicles(client)
        replayed = _live_plan(client)
    print(replay.stderr.strip())
    print(f"replayed in {replay_wall_s:.1f} s of wall time")
    assert "of ground stations (255/190) not re-sent" in replay.stderr

    assert replayed_vehicles == live_vehicles  # positions, clocks, modes, even the packet counts
    assert _what_a_plan_decides(replayed) == _what_a_plan_decides(live)
    assert live["plan"]["recovered"] >= 1
