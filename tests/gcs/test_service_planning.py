"""Planning limits: solver settings capped at the API (422 naming the field), a plan that runs past
RECOVERY_PLAN_TIMEOUT_S is a JSON 504, and a broken process pool is replaced (503 for that request, later
plans answered)."""

from __future__ import annotations

import asyncio
import copy
import os
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path as FilePath

import pytest

import gcs.services.planning as planning
from gcs.schemas import ScenarioModel
from gcs.services.planning import PlannerUnavailableError, PlanningService, plan_document
from planner.limits import PlannerLimits
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import client_for, settings_for

pytestmark = pytest.mark.timeout(120)


@pytest.mark.parametrize(("field", "value"), [("generations", 20_001), ("population", 2_001)])
def test_solver_settings_beyond_the_limits_are_422(tmp_path, scenario_data, field, value):
    with client_for(settings_for(tmp_path)) as client:
        too_much = copy.deepcopy(scenario_data)
        too_much["solver"] = {field: value}
        response = client.post("/plans", json=too_much)
        assert response.status_code == 422, response.text
        assert response.json()["detail"] == [
            {"field": f"solver.{field}", "message": f"must be at most {planning.SOLVER_LIMITS[field]}, got {value}"}
        ]
        live = client.post("/plans", json={"source": "live", "solver": {field: value}})
        assert live.status_code == 422 and live.json()["detail"][0]["field"] == f"solver.{field}"
        at_the_limit = copy.deepcopy(scenario_data)
        at_the_limit["solver"] = {"method": "exact", field: planning.SOLVER_LIMITS[field]}
        assert client.post("/plans", json=at_the_limit).status_code == 201


@pytest.mark.parametrize(
    ("setting", "value", "edit", "field", "limit"),
    [
        ("max_uavs", 2, lambda d: None, "uavs", "max_uavs"),
        ("max_uav_seconds", 1000.0, lambda d: None, "mother.speed_m_s", "max_uav_seconds"),
        ("max_route_samples", 100, lambda d: None, "recovery.sample_spacing_m", "max_route_samples"),
    ],
)
def test_work_beyond_the_configured_caps_is_422_naming_the_field_and_the_limit(
    tmp_path, scenario_data, setting, value, edit, field, limit
):
    with client_for(settings_for(tmp_path, **{setting: value})) as client:
        response = client.post("/plans", json=scenario_data)
        assert response.status_code == 422, response.text
        (issue,) = response.json()["detail"]
        assert issue["field"] == field and limit in issue["message"]
        assert client.get("/health").status_code == 200


def test_a_mother_speed_near_zero_is_422_naming_it(tmp_path, scenario_data):
    with client_for(settings_for(tmp_path)) as client:
        for speed in (0.003, 1e-300):
            slow = copy.deepcopy(scenario_data)
            slow["mother"]["speed_m_s"] = speed
            response = client.post("/plans", json=slow)
            assert response.status_code == 422, response.text
            assert response.json()["detail"][0]["field"] == "mother.speed_m_s"


def test_a_plan_past_the_timeout_is_a_json_504(tmp_path, scenario_data, monkeypatch):
    def slow_plan(document, limits):
        time.sleep(1.0)
        return plan_document(document, limits)

    monkeypatch.setattr(planning, "plan_document", slow_plan)
    with client_for(settings_for(tmp_path, plan_timeout_s=0.2)) as client:
        started = time.monotonic()
        response = client.post("/plans", json=scenario_data)
        assert time.monotonic() - started < 0.9
        assert response.status_code == 504
        assert "RECOVERY_PLAN_TIMEOUT_S" in response.json()["error"]
        assert client.get("/plans").json() == []  # nothing half-made was stored


def test_a_broken_pool_answers_503_and_is_replaced(tmp_path, scenario_data, monkeypatch):
    calls = []

    def breaks_once(document, limits):
        calls.append(document["name"])
        if len(calls) == 1:
            raise BrokenProcessPool("a worker died")
        return plan_document(document, limits)

    monkeypatch.setattr(planning, "plan_document", breaks_once)
    with client_for(settings_for(tmp_path)) as client:
        failed = client.post("/plans", json=scenario_data)
        assert failed.status_code == 503 and "retry" in failed.json()["error"]
        assert client.post("/plans", json=scenario_data).status_code == 201
    assert len(calls) == 2


def crash_once(document: dict, limits: PlannerLimits) -> planning.PlanningOutcome:
    """Worker entry point for the real pool test: the first call kills its worker process (as a crash or an
    out-of-memory kill would), later calls plan. The marker file is named by the scenario's description."""
    marker = FilePath(document["description"])
    if not marker.exists():
        marker.write_text("crashed once\n")
        os._exit(1)
    return plan_document(document, limits)


@pytest.mark.slow
def test_a_dead_worker_process_breaks_one_request_only(tmp_path):
    data = hand_made_scenario_data()
    data["description"] = str(tmp_path / "crashed")
    scenario = ScenarioModel.model_validate(data)
    service = PlanningService("process", 1, timeout_s=60.0, work=crash_once)

    async def two_plans():
        with pytest.raises(PlannerUnavailableError):
            await service.plan(scenario)
        return await service.plan(scenario)

    try:
        plan = asyncio.run(two_plans())
    finally:
        service.close()
    assert plan.recovered == 2


def hang_when_asked(document: dict, limits: PlannerLimits) -> planning.PlanningOutcome:
    """Worker entry point: a scenario described as 'hang' never finishes on its own (bounded at 60 s)."""
    if document["description"] == "hang":
        time.sleep(60)
    return plan_document(document, limits)


@pytest.mark.slow
def test_a_timed_out_plan_does_not_keep_its_worker(tmp_path):
    hanging = ScenarioModel.model_validate(dict(hand_made_scenario_data(), description="hang"))
    normal = ScenarioModel.model_validate(hand_made_scenario_data())
    service = PlanningService("process", 1, timeout_s=3.0, work=hang_when_asked)

    async def hang_then_plan():
        with pytest.raises(planning.PlanTimeoutError):
            await service.plan(hanging)
        # With one worker, this plan would wait the hanging one's 60 s if that worker were kept.
        return await asyncio.wait_for(service.plan(normal), 30)

    try:
        started = time.monotonic()
        plan = asyncio.run(hang_then_plan())
        elapsed_s = time.monotonic() - started
    finally:
        service.close()
    assert plan.recovered == 2 and elapsed_s < 30
