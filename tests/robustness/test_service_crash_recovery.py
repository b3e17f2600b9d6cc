"""Issue 9, item 6 (upload side): kill -9 of the service during a real upload to the simulator, then a restart.

The simulator (`recovery sim`, a subprocess) delays every datagram by 0.25 s each way, so an upload takes
many seconds and is surely under way when the service is killed. Afterwards: none of the service's
processes lives on, the database passes its integrity check, the upload is recorded as `interrupted` (it
was recorded before its first MAVLink byte), and the execution report still has every UAV's telemetry track
from before the kill, although the restarted service has no MAVLink link at all."""

from __future__ import annotations

import json
import os
import sqlite3
import time

import httpx
import pytest

from tests.robustness.service_helpers import (
    EXAMPLES,
    ServiceProcess,
    SimulatorProcess,
    children_of,
    command_line,
    is_alive,
    wait_until,
)

pytestmark = [pytest.mark.timeout(240), pytest.mark.sitl, pytest.mark.slow]

SCENARIO = EXAMPLES / "swarm10_maneuvering.json"
MOTHER_SYSTEM_ID = 250


def _origin_variables() -> dict[str, str]:
    origin = json.loads(SCENARIO.read_text())["origin"]
    return {
        "RECOVERY_ORIGIN_LAT_DEG": str(origin["lat_deg"]),
        "RECOVERY_ORIGIN_LON_DEG": str(origin["lon_deg"]),
        "RECOVERY_ORIGIN_ALT_M": str(origin["alt_m"]),
        "RECOVERY_MOTHER_SYSTEM_ID": str(MOTHER_SYSTEM_ID),
        "RECOVERY_POSITION_RATE_HZ": "5",
    }


def _every_uav_meets_the_mother(database, since_utc_s: float, expected: set[int]) -> bool:
    """Every vehicle archived since since_utc_s, and every UAV with a sample inside the mother's archived span, which
    the execution report's closest approach needs (the archive copies about once a second: on a loaded machine one
    vehicle may have a single sample, or all of its after her last)."""
    reader = sqlite3.connect(f"file:{database}?mode=ro", uri=True, timeout=1.0)
    try:
        rows = reader.execute(
            "SELECT system_id, MIN(utc_s), MAX(utc_s) FROM track_samples WHERE utc_s >= ? GROUP BY system_id",
            (since_utc_s,),
        )
        spans = {row[0]: (row[1], row[2]) for row in rows}
        if not expected <= spans.keys() or spans[MOTHER_SYSTEM_ID][1] <= spans[MOTHER_SYSTEM_ID][0]:
            return False
        met = reader.execute(
            "SELECT DISTINCT system_id FROM track_samples WHERE utc_s BETWEEN ? AND ?", spans[MOTHER_SYSTEM_ID]
        )
        return expected <= {row[0] for row in met}
    except sqlite3.OperationalError:
        return False  # busy: the service is writing; asked again shortly
    finally:
        reader.close()


def test_kill_9_during_an_upload_leaves_an_interrupted_record_and_the_tracks(tmp_path):
    database = tmp_path / "recovery.sqlite3"
    log = tmp_path / "service.log"
    simulator = SimulatorProcess(
        SCENARIO,
        tmp_path / "sim.log",
        "--speedup",
        "5",
        "--delay",
        "1",
        "--delay-s",
        "0.25",
        "--mother-sysid",
        str(MOTHER_SYSTEM_ID),
    )
    service = None
    children: list[int] = []
    try:
        service = ServiceProcess(
            log, database, f"udpout:127.0.0.1:{simulator.port}", **_origin_variables()
        ).wait_ready()
        expected = {uav["id"] for uav in json.loads(SCENARIO.read_text())["uavs"]} | {MOTHER_SYSTEM_ID}
        with httpx.Client(base_url=service.base_url, timeout=60) as api:

            def all_fresh():
                fresh = {v["system_id"] for v in api.get("/vehicles").json() if not v["stale"] and v["vehicle_utc_s"]}
                return expected <= fresh

            wait_until("telemetry from every vehicle", 60, all_fresh, period_s=0.25)
            plan = api.post("/plans", json={"source": "live", "lead_time_s": 120})
            assert plan.status_code == 201, plan.text
            plan_id = plan.json()["id"]
            accepted = api.post(f"/plans/{plan_id}/upload", json={"wait": False})
            assert accepted.status_code == 202, accepted.text

            def transfer_under_way():
                vehicles = api.get(f"/plans/{plan_id}/upload").json()["vehicles"]
                return any(v["items_done"] > 0 for v in vehicles)

            wait_until("the transfer to carry items", 30, transfer_under_way, period_s=0.1)
            # The archive copies telemetry about once a second: wait until it holds every vehicle's samples
            # from the plan's track window on (what a kill -9 may cost is the last second).
            since_utc_s = plan.json()["epoch_utc_s"] - plan.json()["lead_time_s"]
            wait_until(
                "every vehicle's track since the plan in the database",
                15,
                lambda: _every_uav_meets_the_mother(database, since_utc_s, expected),
                period_s=0.1,
            )
            running = api.get(f"/plans/{plan_id}/upload").json()
            assert running["state"] == "running"
            assert not all(v["ok"] for v in running["vehicles"])
        children = children_of(service.pid)
        child_lines = [command_line(pid) for pid in children]
        assert sum("spawn_main" in line for line in child_lines) >= 1  # planner workers
        assert sum("resource_tracker" in line for line in child_lines) == 1
        service.kill_hard()
        killed_at = time.monotonic()
        wait_until("the service's processes to end", 10, lambda: not any(is_alive(pid) for pid in children))
        gone_after_s = time.monotonic() - killed_at
        children = []

        check = sqlite3.connect(database)
        try:
            assert check.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
            stored = json.loads(
                check.execute("SELECT document FROM uploads WHERE plan_id = ?", (plan_id,)).fetchone()[0]
            )
            samples = check.execute("SELECT COUNT(DISTINCT system_id) FROM track_samples").fetchone()[0]
        finally:
            check.close()
        assert stored["state"] == "running"  # as the kill left it: recorded before the first byte

        # Restarted without MAVLink: whatever execution shows now came from the database.
        service = ServiceProcess(log, database, **_origin_variables()).wait_ready()
        with httpx.Client(base_url=service.base_url, timeout=60) as api:
            upload = api.get(f"/plans/{plan_id}/upload").json()
            assert upload["state"] == "interrupted"
            assert all(
                v["ok"] is False and "crash or a kill" in v["reason"] for v in upload["vehicles"] if not v["verified"]
            )
            execution = api.get(f"/plans/{plan_id}/execution").json()
            statuses = {u["id"]: u["status"] for u in execution["uavs"]}
            assert "no telemetry" not in statuses.values(), statuses
            assert all(u["closest_approach_m"] is not None for u in execution["uavs"] if u["planned_recovered"])
        print(
            f"\nkill -9 during an upload: {len(child_lines)} service children gone {gone_after_s:.2f} s after the "
            f"kill; upload {upload['state']}, {sum(v['items_done'] for v in upload['vehicles'])} items had gone; "
            f"tracks of {samples} vehicles kept; execution after restart: {sorted(set(statuses.values()))}"
        )
    finally:
        if service is not None:
            service.stop()
        simulator.stop()
        for pid in children:  # only if the test failed before they ended: they are ours
            if is_alive(pid):
                os.kill(pid, 9)
