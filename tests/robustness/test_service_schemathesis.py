"""Issue 9, item 8 (and must-show): schemathesis against the app in process finds no server error and no
response that does not match the published OpenAPI document, over at least 300 generated cases (positive
and negative data for every operation), and every error status the API answers is documented with its JSON
body model.

The app runs with small work caps (a few UAVs, short routes, a small GA), so that the valid scenarios
schemathesis finds are planned in milliseconds and the run stays well under a minute; every other setting
is the default."""

from __future__ import annotations

import collections
import time

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given
from hypothesis import settings as hypothesis_settings
from hypothesis.errors import Unsatisfiable
from schemathesis.checks import not_a_server_error
from schemathesis.core.failures import FailureGroup
from schemathesis.generation.modes import GenerationMode
from schemathesis.python.asgi import get_client, shutdown_lifespans
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    negative_data_rejection,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from gcs.main import create_app
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import settings_for

pytestmark = pytest.mark.timeout(240)

CHECKS = [status_code_conformance, content_type_conformance, response_headers_conformance, response_schema_conformance]
# The in-process app has no MAVLink link, so routes that need one answer the documented 503; that is the
# only 5xx allowed (schemathesis' not_a_server_error counts every 5xx, so it is applied to everything else).
ALLOWED_UNAVAILABLE_KINDS = {"link_unavailable"}
EXAMPLES_PER_OPERATION_AND_MODE = 25
MIN_CASES = 300
DOCUMENTED_ERRORS = ("401", "404", "409", "413", "422", "503", "504")
TOKEN = "schemathesis-token"
AUTHORIZATION = {"Authorization": f"Bearer {TOKEN}"}


def _app(tmp_path):
    return create_app(
        settings_for(
            tmp_path,
            api_token=TOKEN,
            max_uavs=4,
            max_route_samples=4000,
            max_window_cells=16_000,
            max_uav_seconds=40_000,
            max_solver_time_limit_s=5,
            plan_timeout_s=10,
        )
    )


def _fuzz(
    operation,
    mode: GenerationMode,
    path_parameters: dict,
    cases: collections.Counter,
    statuses: collections.Counter,
    unavailable: collections.Counter,
    failures: list[str],
) -> None:
    """EXAMPLES_PER_OPERATION_AND_MODE generated cases against the operation, each response checked."""
    checks = CHECKS + ([negative_data_rejection] if mode is GenerationMode.NEGATIVE else [])

    @given(case=operation.as_strategy(generation_mode=mode, path_parameters=path_parameters or None))
    @hypothesis_settings(
        max_examples=EXAMPLES_PER_OPERATION_AND_MODE,
        deadline=None,
        derandomize=True,
        database=None,
        phases=[Phase.explicit, Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    def run(case):
        response = case.call(headers=AUTHORIZATION)
        cases[operation.label] += 1
        statuses[response.status_code] += 1
        expected_unavailable = (
            response.status_code == 503 and response.json().get("detail", {}).get("kind") in ALLOWED_UNAVAILABLE_KINDS
        )
        if expected_unavailable:
            unavailable[operation.label] += 1
        try:
            case.validate_response(
                response,
                headers=AUTHORIZATION,
                checks=checks if expected_unavailable else [not_a_server_error, *checks],
            )
        except FailureGroup as failure:  # collected, not shrunk: the report lists them all
            failures.append(f"{operation.label} ({mode}): {str(failure)[:1500]}")

    try:
        run()
    except Unsatisfiable:
        # An operation without parameters or body (GET /health) has nothing to make invalid.
        assert mode is GenerationMode.NEGATIVE, f"no positive case for {operation.label}"


def test_schemathesis_finds_no_server_error_and_no_schema_mismatch(tmp_path):
    app = _app(tmp_path)
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    cases = collections.Counter()
    statuses = collections.Counter()
    unavailable = collections.Counter()
    failures: list[str] = []
    started = time.monotonic()
    try:
        # One real plan, so that the operations on a plan are also fuzzed with an id that exists.
        with get_client(app) as client:
            created = client.post("/plans", json=hand_made_scenario_data(), headers=AUTHORIZATION)
            assert created.status_code == 201, created.text
            plan_id = created.json()["id"]
        for result in schema.get_all_operations():
            operation = result.ok()
            variants = [(GenerationMode.POSITIVE, {}), (GenerationMode.NEGATIVE, {})]
            names = {parameter.name for parameter in operation.path_parameters}
            if "plan_id" in names:
                known = {"plan_id": plan_id, **({"uav_id": 1} if "uav_id" in names else {})}
                variants.append((GenerationMode.POSITIVE, known))
            for mode, path_parameters in variants:
                _fuzz(operation, mode, path_parameters, cases, statuses, unavailable, failures)
    finally:
        shutdown_lifespans()
    total = sum(cases.values())
    print(
        f"\nschemathesis: {total} cases over {len(cases)} operations in {time.monotonic() - started:.1f} s, "
        f"statuses {dict(sorted(statuses.items()))} (503 without MAVLink: {dict(unavailable)}), "
        f"failures {len(failures)}"
    )
    assert not failures, "\n\n".join(failures[:10])
    assert total >= MIN_CASES
    assert statuses[500] == 0
    assert sum(count for status, count in statuses.items() if status >= 500) == sum(unavailable.values())


def test_every_error_status_is_documented_with_the_error_body(tmp_path):
    spec = _app(tmp_path).openapi()
    documented = collections.defaultdict(set)
    for path, methods in spec["paths"].items():
        for method, operation in methods.items():
            for status, response in operation["responses"].items():
                if status.startswith(("4", "5")):
                    schema = response["content"]["application/json"]["schema"]
                    assert schema == {"$ref": "#/components/schemas/ErrorOut"}, (path, method, status)
                    documented[status].add(f"{method.upper()} {path}")
    assert set(DOCUMENTED_ERRORS) <= set(documented), sorted(documented)
    # Every protected operation documents the 401 and the 413; the ones that read plans, the 404 and the 503.
    operations = {f"{m.upper()} {p}" for p, methods in spec["paths"].items() for m in methods}
    assert documented["401"] == operations - {"GET /health"}
    assert documented["413"] == operations
    assert "GET /plans/{plan_id}/missions/{uav_id}" in documented["504"]
    error_out = spec["components"]["schemas"]["ErrorOut"]
    assert set(error_out["required"]) == {"error", "detail"}
