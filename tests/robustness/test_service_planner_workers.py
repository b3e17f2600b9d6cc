"""Issue 9, items 3 and 6 (planning): each planner process has its own memory limit, so a runaway plan fails
alone (422) while the others are answered and its worker gives the memory back; and after a kill -9 of the
service its planner workers and the multiprocessing resource tracker end too, and a restart finds a
consistent database."""

from __future__ import annotations

import asyncio
import contextlib
import copy
import json
import os
import sqlite3
import threading
import time
from pathlib import Path

import httpx
import pytest

import gcs.services.planning as planning
from gcs.schemas import ScenarioModel
from gcs.services.planning import PlanningError, PlanningService, plan_document, planning_outcome
from planner.limits import PlannerLimits
from tests.gcs.conftest import hand_made_scenario_data
from tests.robustness.service_helpers import EXAMPLES, ServiceProcess, children_of, command_line, is_alive, wait_until

pytestmark = pytest.mark.timeout(180)

WORKER_MEMORY_MB = 1024


def _resident_mb() -> float:
    with open(f"/proc/{os.getpid()}/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def hog_when_asked(document: dict, limits: PlannerLimits) -> planning.PlanningOutcome:
    """Worker entry point: a scenario described as 'hog' grows its memory 64 MB at a time, as a runaway plan
    would, until the worker's limit stops it; others plan. Each answer carries the worker's pid and its
    resident memory afterwards, in the plan's name."""

    def compute() -> dict:
        if document["description"] == "hog":
            held = []
            while True:
                held.append(bytearray(64 * 2**20))
        return plan_document(document, limits).plan

    outcome = planning_outcome(compute)
    note = f"pid {os.getpid()} rss {_resident_mb():.0f}"
    if outcome.plan is not None:
        outcome.plan["name"] = note
        return outcome
    return planning.PlanningOutcome(None, outcome.error, (*outcome.issues, ("worker", note)))


def _scenario(description: str) -> ScenarioModel:
    return ScenarioModel.model_validate(dict(hand_made_scenario_data(), description=description))


def test_each_worker_process_has_the_configured_memory_limit():
    service = PlanningService("process", 2, memory_limit_mb=WORKER_MEMORY_MB)
    try:
        limits = {service._executor.submit(planning.memory_limit_of_this_process).result(timeout=60) for _ in range(4)}
    finally:
        service.close()
    assert limits == {WORKER_MEMORY_MB * 2**20}


def test_a_runaway_plan_fails_alone_and_its_worker_lives_on():
    service = PlanningService("process", 2, timeout_s=60.0, work=hog_when_asked, memory_limit_mb=WORKER_MEMORY_MB)

    async def plans():
        # The runaway and a normal plan at once, in the same pool.
        return await asyncio.gather(
            service.plan(_scenario("hog")), service.plan(_scenario("normal")), return_exceptions=True
        )

    try:
        runaway, normal = asyncio.run(plans())
        assert not isinstance(normal, BaseException) and normal.recovered == 2
        assert isinstance(runaway, PlanningError)
        issues = dict((issue.field, issue.message) for issue in runaway.issues)
        assert "RECOVERY_PLANNER_MEMORY_MB" in issues[""]
        runaway_pid, rss_after_mb = (int(issues["worker"].split()[1]), float(issues["worker"].split()[3]))
        assert rss_after_mb < 400  # the runaway's gigabyte went back; it did not stay with the worker

        # The pool was not broken: both workers, the runaway's included, keep planning.
        async def four_more():
            return await asyncio.wait_for(asyncio.gather(*(service.plan(_scenario("normal")) for _ in range(4))), 60)

        later = asyncio.run(four_more())
        assert all(plan.recovered == 2 for plan in later)
        assert runaway_pid in {int(plan.name.split()[1]) for plan in later} or is_alive(runaway_pid)
    finally:
        service.close()


def test_a_runaway_plan_over_rest_is_a_422_naming_the_setting(tmp_path, monkeypatch):
    from tests.gcs.service_helpers import client_for, settings_for

    def hog(document, limits):
        def compute():
            raise MemoryError  # what RLIMIT_AS makes an allocation raise

        return planning_outcome(compute)

    monkeypatch.setattr(planning, "plan_document", hog)
    with client_for(settings_for(tmp_path)) as client:
        response = client.post("/plans", json=hand_made_scenario_data())
        assert response.status_code == 422, response.text
        assert "RECOVERY_PLANNER_MEMORY_MB" in response.json()["error"]


def _slow_scenario() -> dict:
    """Keeps both planner workers busy for up to a minute: the paper's GA at its largest allowed settings."""
    data = json.loads((EXAMPLES / "swarm30_maneuvering.json").read_text())
    data["solver"] = {"method": "ga", "generations": 20000, "population": 2000, "time_limit_s": 60}
    return data


def _processes_of(service_pid: int) -> dict[int, str]:
    return {pid: command_line(pid) for pid in children_of(service_pid)}


@pytest.mark.slow
def test_kill_9_during_planning_leaves_no_orphans_and_a_consistent_database(tmp_path):
    database = tmp_path / "recovery.sqlite3"
    log = tmp_path / "service.log"
    service = ServiceProcess(log, database, RECOVERY_PLANNING_WORKERS="2").wait_ready()
    survivors: list[int] = []
    try:
        with httpx.Client(base_url=service.base_url, timeout=30) as client:
            first = client.post("/plans", json=hand_made_scenario_data())
            assert first.status_code == 201, first.text
        idle_ticks = {pid: _cpu_ticks(pid) for pid in _processes_of(service.pid)}
        # Two slow plans, one per worker, from threads: their requests die with the service.
        for _ in range(2):
            threading.Thread(target=lambda: _post_quietly(service.base_url, _slow_scenario()), daemon=True).start()
        processes = wait_until(
            "two busy workers and the resource tracker",
            30,
            lambda: _busy_workers(service.pid, idle_ticks),
            period_s=0.2,
        )
        assert sum("resource_tracker" in line for line in processes.values()) == 1
        service.kill_hard()
        started = time.monotonic()
        survivors = list(processes)
        wait_until(
            "the workers and the resource tracker to end",
            10,
            lambda: not any(is_alive(pid) for pid in survivors),
            period_s=0.05,
        )
        print(
            f"\nkill -9 during planning: {len(processes)} children "
            f"({', '.join(sorted({'tracker' if 'resource_tracker' in c else 'worker' for c in processes.values()}))})"
            f" all gone {time.monotonic() - started:.2f} s after the kill"
        )
        survivors = []
    finally:
        service.stop()
        for pid in survivors:  # a failed test must not leave our processes behind
            if is_alive(pid):
                os.kill(pid, 9)

    check = sqlite3.connect(database)
    try:
        assert check.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    finally:
        check.close()
    restarted = ServiceProcess(log, database).wait_ready()
    try:
        with httpx.Client(base_url=restarted.base_url, timeout=30) as client:
            listing = client.get("/plans").json()
            assert [plan["id"] for plan in listing] == [first.json()["id"]]  # nothing half-made
            assert client.get(f"/plans/{listing[0]['id']}").json() == first.json()
            assert client.post("/plans", json=hand_made_scenario_data()).status_code == 201
    finally:
        restarted.stop()


def _post_quietly(base_url: str, body: dict) -> None:
    with contextlib.suppress(httpx.HTTPError):  # the service is killed under this request, as the test intends
        httpx.post(base_url + "/plans", json=copy.deepcopy(body), timeout=120)


def _busy_workers(service_pid: int, idle_ticks: dict[int, int]) -> dict[int, str] | None:
    """The service's children once both planner workers have burnt half a second of CPU (50 ticks) since
    idle_ticks were read, before the slow plans were sent: planning, whatever the machine's load (a rate
    threshold fails when other jobs share the two cores)."""
    processes = _processes_of(service_pid)
    workers = [pid for pid, line in processes.items() if "spawn_main" in line]
    busy = len(workers) >= 2 and all(_cpu_ticks(pid) - idle_ticks.get(pid, 0) > 50 for pid in workers)
    return processes if busy else None


def _cpu_ticks(pid: int) -> int:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0
    return int(fields[11]) + int(fields[12])  # utime + stime
