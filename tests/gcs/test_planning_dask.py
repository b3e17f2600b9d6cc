"""Issue 14: the service's plans on a Dask cluster (RECOVERY_PLANNING_EXECUTOR=dask), against a real
LocalCluster of worker processes. The plans are the process pool's, bit for bit; a plan past the timeout gets
the pool's answer; a plan over the memory limit is a 422 and its worker lives on; a scheduler that goes away
is a 503 naming it, and plans are answered again once it is back; without a scheduler the service does not
start."""

from __future__ import annotations

import copy
import json
import os
import socket
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from distributed import Client, LocalCluster
from pydantic import ValidationError

import gcs.services.planning as planning
from gcs.cli import main
from gcs.services.planning import PlannerUnavailableError, plan_document
from planner.limits import PlannerLimits
from tests.gcs.service_helpers import client_for, settings_for
from tests.robustness.service_helpers import EXAMPLES

# A LocalCluster started while another holds the default dashboard port says so, and takes another port.
pytestmark = pytest.mark.filterwarnings("ignore:Port 8787 is already in use")

MEMORY_LIMIT_MB = 1024
HOG_BYTES = 2 * MEMORY_LIMIT_MB * 2**20


def _local_cluster(n_workers: int, scheduler_port: int = 0) -> LocalCluster:
    return LocalCluster(
        n_workers=n_workers,
        processes=True,
        threads_per_worker=1,
        host="127.0.0.1",
        scheduler_port=scheduler_port,
        dashboard_address=None,
    )


@pytest.fixture(scope="module")
def cluster():
    started = _local_cluster(n_workers=2)
    try:
        yield started
    finally:
        started.close()


def _dask_settings(tmp_path, address: str, **overrides):
    return settings_for(tmp_path, planning_executor="dask", dask_scheduler=address, **overrides)


def _example() -> dict:
    return json.loads((EXAMPLES / "swarm10_maneuvering.json").read_text())


def _slow_example() -> dict:
    """The GA on 30 UAVs for 3 s (its time limit): longer than the 0.5 s timeout of these tests."""
    data = json.loads((EXAMPLES / "swarm30_maneuvering.json").read_text())
    data["solver"] = {"method": "ga", "generations": 20_000, "population": 500, "time_limit_s": 3.0}
    return data


def _without_runtime(plan: dict) -> dict:
    plan = copy.deepcopy(plan)
    plan["solver"].pop("runtime_s")
    return plan


def _answers(tmp_path, **settings) -> tuple[dict, tuple[int, dict]]:
    """The plan of the example, and the status and body of the slow example past a 0.5 s timeout."""
    for name in ("on_time", "late"):
        (tmp_path / name).mkdir()
    with client_for(settings_for(tmp_path / "on_time", **settings)) as client:
        planned = client.post("/plans", json=_example())
        assert planned.status_code == 201, planned.text
    with client_for(settings_for(tmp_path / "late", plan_timeout_s=0.5, **settings)) as client:
        late = client.post("/plans", json=_slow_example())
    return planned.json()["plan"], (late.status_code, late.json())


@pytest.fixture(scope="module")
def pool_answers(tmp_path_factory):
    return _answers(tmp_path_factory.mktemp("pool"), planning_executor="process")


@pytest.mark.timeout(60)
def test_the_cluster_plans_the_pools_plan_bit_for_bit_and_answers_a_late_plan_as_it_does(
    tmp_path, cluster, pool_answers
):
    pool_plan, pool_late = pool_answers
    dask_plan, dask_late = _answers(tmp_path, planning_executor="dask", dask_scheduler=cluster.scheduler_address)
    assert json.dumps(_without_runtime(dask_plan), sort_keys=True) == json.dumps(
        _without_runtime(pool_plan), sort_keys=True
    )
    assert pool_late[0] == 504 and "RECOVERY_PLAN_TIMEOUT_S" in pool_late[1]["error"]
    assert dask_late == pool_late


def hog_when_asked(document: dict, limits: PlannerLimits) -> planning.PlanningOutcome:
    """Worker entry point: a scenario described as 'hog' asks for twice the memory limit of address space (as
    numpy zeros: never touched, so it costs no RAM where no limit stops it), then plans; others plan."""

    def compute() -> dict:
        if document["description"] == "hog":
            held = np.zeros(HOG_BYTES, dtype=np.uint8)
            assert held.nbytes == HOG_BYTES
        plan = plan_document(document, limits).plan
        assert plan is not None
        return plan

    return planning.planning_outcome(compute)


@pytest.mark.timeout(60)
def test_a_plan_over_the_memory_limit_is_a_422_and_its_worker_lives_on(tmp_path, cluster, monkeypatch):
    monkeypatch.setattr(planning, "plan_document", hog_when_asked)
    with Client(cluster.scheduler_address, timeout=10) as observer:
        workers_before = observer.run(os.getpid)
        settings = _dask_settings(tmp_path, cluster.scheduler_address, planner_memory_mb=MEMORY_LIMIT_MB)
        with client_for(settings) as client:
            hog = client.post("/plans", json=dict(_example(), description="hog"))
            assert hog.status_code == 422, hog.text[:300]
            assert "RECOVERY_PLANNER_MEMORY_MB" in hog.json()["error"]
            for _ in range(2):  # on both workers, the hog's included
                assert client.post("/plans", json=_example()).status_code == 201
        assert observer.run(os.getpid) == workers_before  # no worker died or was restarted
        # The plan's limit was the plan's alone: each worker has its own (none) again.
        assert set(observer.run(planning.memory_limit_of_this_process).values()) == {None}


@pytest.mark.timeout(60)
def test_a_scheduler_gone_during_or_before_a_plan_is_a_503_naming_it_and_plans_resume_when_it_is_back(tmp_path):
    first = _local_cluster(n_workers=1)
    address = first.scheduler_address
    port = int(address.rpartition(":")[2])
    second = None
    try:
        with client_for(_dask_settings(tmp_path, address)) as client:
            assert client.post("/plans", json=_example()).status_code == 201
            with ThreadPoolExecutor(1) as requests:
                during = requests.submit(client.post, "/plans", json=_slow_example())
                time.sleep(1.0)  # the GA is running on the worker (for 3 s)
                first.close()
                lost = during.result(timeout=20)
            assert lost.status_code == 503, lost.text
            assert address in lost.json()["error"] and "lost during the plan" in lost.json()["error"]
            gone = client.post("/plans", json=_example())
            assert gone.status_code == 503, gone.text
            assert address in gone.json()["error"] and "RECOVERY_DASK_SCHEDULER" in gone.json()["error"]
            second = _local_cluster(n_workers=1, scheduler_port=port)
            deadline_s = time.monotonic() + 30
            while (status := client.post("/plans", json=_example()).status_code) == 503:
                assert time.monotonic() < deadline_s, "no plan answered 30 s after the scheduler came back"
                time.sleep(0.5)
            assert status == 201
    finally:
        first.close()
        if second is not None:
            second.close()


def _closed_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.timeout(30)
def test_without_a_scheduler_the_service_does_not_start(tmp_path, cluster, monkeypatch, capsys):
    with pytest.raises(ValidationError, match="RECOVERY_PLANNING_EXECUTOR=dask needs RECOVERY_DASK_SCHEDULER"):
        settings_for(tmp_path, planning_executor="dask")
    with pytest.raises(ValidationError, match="RECOVERY_DASK_SCHEDULER must be"):
        settings_for(tmp_path, planning_executor="dask", dask_scheduler="127.0.0.1")
    address = f"tcp://127.0.0.1:{_closed_port()}"
    with (
        pytest.raises(PlannerUnavailableError, match="RECOVERY_DASK_SCHEDULER") as refused,
        client_for(_dask_settings(tmp_path, address)),
    ):
        pass
    assert address in str(refused.value) and "RECOVERY_PLANNING_EXECUTOR" in str(refused.value)

    import uvicorn

    started = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **_: started.append(app))
    for name in ("RECOVERY_HOST", "RECOVERY_API_TOKEN", "RECOVERY_MAVLINK_URLS"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("RECOVERY_PLANNING_EXECUTOR", "dask")
    monkeypatch.setenv("RECOVERY_DASK_SCHEDULER", address)
    assert main(["serve", "--database", str(tmp_path / "serve.sqlite3")]) == 2
    error = capsys.readouterr().err
    assert "RECOVERY_PLANNING_EXECUTOR" in error and f"RECOVERY_DASK_SCHEDULER={address}" in error
    monkeypatch.delenv("RECOVERY_DASK_SCHEDULER")
    assert main(["serve", "--database", str(tmp_path / "serve.sqlite3")]) == 2
    assert "RECOVERY_DASK_SCHEDULER" in capsys.readouterr().err
    assert started == []
    monkeypatch.setenv("RECOVERY_DASK_SCHEDULER", cluster.scheduler_address)  # one that is there: serve starts
    assert main(["serve", "--database", str(tmp_path / "serve.sqlite3")]) == 0
    assert len(started) == 1
