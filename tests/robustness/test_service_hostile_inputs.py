"""Issue 9, items 5 and 8 (and 4's first part): every hostile input gets a 4xx (or a 503 for the store) with a
JSON body that names the problem, never a 500, and the client's keep-alive connection stays usable.

One httpx client talks to a real uvicorn server on 127.0.0.1; after each hostile request the next request
goes out on the same connection (the same local port) and is answered."""

from __future__ import annotations

import copy
import json
import sqlite3

import httpx
import pytest

from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import settings_for
from tests.robustness.service_helpers import client_port, served

pytestmark = pytest.mark.timeout(120)

JSON = {"content-type": "application/json"}


def _scenario(edit) -> dict:
    data = hand_made_scenario_data()
    edit(data)
    return data


def _set(path: str, value):
    """An edit that sets a dotted path ('mother.speed_m_s', 'uavs.0.id') in a scenario."""

    def edit(data):
        *parents, last = path.split(".")
        node = data
        for part in parents:
            node = node[int(part)] if part.isdigit() else node.setdefault(part, {})
        node[int(last) if last.isdigit() else last] = value

    return edit


def _raw(text: bytes) -> dict:
    return {"content": text, "headers": JSON}


# (what, request body as httpx keyword arguments, status, the field named (None: the whole body), words)
HOSTILE_PLAN_BODIES = [
    ("negative seed", {"json": _scenario(_set("solver.seed", -1))}, 422, "solver.seed", "greater than or equal to 0"),
    ("seed beyond int64", {"json": _scenario(_set("solver.seed", 2**70))}, 422, "solver.seed", "less than"),
    (
        "a mother at 1e-300 m/s",
        {"json": _scenario(_set("mother.speed_m_s", 1e-300))},
        422,
        "mother.speed_m_s",
        "airspeed from 1 to 1000 m/s",
    ),
    ("a UAV at 1e6 m/s", {"json": _scenario(_set("uav.speed_m_s", 1e6))}, 422, "uav.speed_m_s", "unit mistake"),
    (
        "a 1e300 m segment",
        {"json": _scenario(_set("mother.route.segments.0.length_m", 1e300))},
        422,
        "mother.route.segments[0].length_m",
        "less than or equal to 40000000",
    ),
    ("a UAV 1e300 m away", {"json": _scenario(_set("uavs.0.east_m", 1e300))}, 422, "uavs[0].east_m", "less than"),
    ("alpha 1e300", {"json": _scenario(_set("recovery.alpha", 1e300))}, 422, "recovery.alpha", "less than"),
    (
        "alpha + beta above 1",
        {"json": _scenario(lambda d: d.update(recovery={"alpha": 0.8, "beta": 0.8}))},
        422,
        "recovery.alpha",
        "alpha + beta must be at most 1",
    ),
    ("UAV id 10**30", {"json": _scenario(_set("uavs.0.id", 10**30))}, 422, "uavs[0].id", "less than or equal"),
    ("UAV id -5", {"json": _scenario(_set("uavs.0.id", -5))}, 422, "uavs[0].id", "greater than or equal to 1"),
    ("UAV id true", {"json": _scenario(_set("uavs.0.id", True))}, 422, "uavs[0].id", "valid integer"),
    ('UAV id "7"', {"json": _scenario(_set("uavs.0.id", "7"))}, 422, "uavs[0].id", "valid integer"),
    ("system id 256", {"json": _scenario(_set("uavs.0.system_id", 256))}, 422, "uavs[0].system_id", "255"),
    ("system id true", {"json": _scenario(_set("mother.system_id", True))}, 422, "mother.system_id", "integer"),
    ("a 5000-digit integer", _raw(b'{"uavs": [{"id": ' + b"7" * 5000 + b"}]}"), 422, "", "more than 4300 digits"),
    ("a 4000-digit integer", _raw(b'{"uavs": [{"id": ' + b"7" * 4000 + b"}]}"), 422, "uavs[0].id", "less than"),
    ("nesting 100000 deep", _raw(b"[" * 100_000 + b"]" * 100_000), 422, "", "nested too deeply"),
    ("nesting 500 deep in a field", _raw(b'{"uavs": ' + b"[" * 500 + b"]" * 500 + b"}"), 422, "uavs[0]", ""),
    ("a body that is not UTF-8", _raw(b'{"name": "\xff\xfe\xfa"}'), 422, "", "not UTF-8"),
    ("a JSON syntax error", _raw(b'{\n  "uavs": [1,\n}'), 422, "", "line 3 column 1"),
    ("NaN", _raw(b'{"uav": {"speed_m_s": NaN}}'), 422, "uav.speed_m_s", "finite"),
    ("Infinity", _raw(b'{"recovery": {"alpha": Infinity}}'), 422, "recovery.alpha", "finite"),
    ("a JSON array", {"json": [1, 2, 3]}, 422, "", ""),
    ("a JSON string", {"json": "plan please"}, 422, "", ""),
    ("an empty body", {"content": b"", "headers": JSON}, 422, "", "required"),
    ("a huge name", {"json": _scenario(_set("name", "x" * 100_000))}, 422, "name", "at most 200"),
]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with served(settings_for(tmp_path_factory.mktemp("hostile"), max_body_bytes=1_000_000)) as (base_url, app):
        yield base_url, app


@pytest.fixture
def client(server):
    base_url, _app = server
    with httpx.Client(base_url=base_url, timeout=30.0) as client:
        yield client


def _check_error(response: httpx.Response, status: int, field: str | None, words: str) -> dict:
    assert response.status_code == status, response.text[:500]
    assert response.headers["content-type"].startswith("application/json")
    body = response.json()
    assert set(body) == {"error", "detail"} and isinstance(body["error"], str)
    if field is not None:
        fields = [issue["field"] for issue in body["detail"]]
        assert field in fields, body
    assert words in body["error"], body["error"]
    return body


def _same_connection_still_works(client: httpx.Client, after: httpx.Response) -> None:
    health = client.get("/health")
    assert health.status_code == 200 and health.json()["status"] == "ok"
    assert client_port(health) == client_port(after), "the keep-alive connection was dropped"


@pytest.mark.parametrize(
    ("body", "status", "field", "words"),
    [case[1:] for case in HOSTILE_PLAN_BODIES],
    ids=[case[0] for case in HOSTILE_PLAN_BODIES],
)
def test_a_hostile_plan_body_is_a_json_4xx_and_the_connection_lives_on(client, body, status, field, words):
    client.get("/health")  # open the connection first
    response = client.post("/plans", **copy.deepcopy(body))
    _check_error(response, status, field, words)
    _same_connection_still_works(client, response)


def test_the_json_syntax_error_says_where(client):
    response = client.post("/plans", content=b'{"name": "a",\n "uavs": [{"id": 1,,}]}', headers=JSON)
    body = _check_error(response, 422, "", "line 2 column 20")  # the second comma
    assert "JSON decode error" not in body["error"] and "(got {})" not in body["error"]


@pytest.fixture
def plan_id(client) -> str:
    response = client.post("/plans", json=hand_made_scenario_data())
    assert response.status_code == 201, response.text
    return response.json()["id"]


HOSTILE_QUERIES = [
    ("altitude -1e9", {"altitude_m": "-1e9"}, "altitude_m"),
    ("altitude 3e38", {"altitude_m": "3e38"}, "altitude_m"),
    ("chord tolerance 1e-12", {"profile": "waypoints", "chord_tolerance_m": "1e-12"}, "chord_tolerance_m"),
    ("loiter step 0", {"profile": "loiter", "loiter_radius_step_m": "0"}, "loiter_radius_step_m"),
    ("an unknown parameter", {"chord_tolerence_m": "5"}, "chord_tolerence_m"),
    ("an unknown profile", {"profile": "spline"}, "profile"),
]


@pytest.mark.parametrize(
    ("query", "field"), [case[1:] for case in HOSTILE_QUERIES], ids=[case[0] for case in HOSTILE_QUERIES]
)
def test_a_hostile_mission_query_is_422_naming_it(client, plan_id, query, field):
    response = client.get(f"/plans/{plan_id}/missions/1", params=query)
    _check_error(response, 422, field, "")
    _same_connection_still_works(client, response)


HOSTILE_UPLOADS = [
    ("altitude -1e9", {"altitude_m": -1e9}, "altitude_m"),
    ("altitude 3e38", {"altitude_m": 3e38}, "altitude_m"),
    ("chord tolerance 1e-12", {"chord_tolerance_m": 1e-12}, "chord_tolerance_m"),
    ("UAV ids as strings", {"uav_ids": ["1"]}, "uav_ids[0]"),
    ("UAV ids as booleans", {"uav_ids": [True]}, "uav_ids[0]"),
]


@pytest.mark.parametrize(
    ("body", "field"), [case[1:] for case in HOSTILE_UPLOADS], ids=[case[0] for case in HOSTILE_UPLOADS]
)
def test_a_hostile_upload_body_is_422_naming_it(client, plan_id, body, field):
    response = client.post(f"/plans/{plan_id}/upload", json=body)
    _check_error(response, 422, field, "")
    _same_connection_still_works(client, response)


def test_live_request_ids_are_strict_system_ids(client):
    for bad in (0, 256, True, "7", 10**30):
        response = client.post("/plans", json={"source": "live", "uav_ids": [bad]})
        _check_error(response, 422, "uav_ids[0]", "")
    response = client.post("/plans", json={"source": "live", "mother_speed_m_s": 1e-300})
    _check_error(response, 422, "mother_speed_m_s", "airspeed")
    _same_connection_still_works(client, response)


@pytest.mark.parametrize(
    ("method", "path", "status"),
    [
        ("GET", "/no/such/route", 404),
        ("GET", "/plans/nope", 404),
        ("GET", "/plans/nope/missions/1", 404),
        ("GET", "/plans/nope/upload", 404),
        ("DELETE", "/plans", 405),
        ("GET", "/plans/x/missions/notanumber", 422),
    ],
)
def test_errors_outside_bodies_have_a_json_detail(client, method, path, status):
    response = client.request(method, path)
    body = _check_error(response, status, None, "")
    assert body["detail"], body  # 404 bodies have a detail too
    _same_connection_still_works(client, response)


def test_a_locked_database_is_a_json_503_and_the_plan_is_not_lost(server, client):
    _base_url, app = server
    database = app.state.settings.database_path
    locker = sqlite3.connect(database, timeout=0.1)
    app.state.services.store._db.execute("PRAGMA busy_timeout = 200")  # answer within the test's patience
    try:
        locker.execute("BEGIN EXCLUSIVE")
        response = client.post("/plans", json=hand_made_scenario_data())
        body = _check_error(response, 503, None, "was computed but could not be stored")
        assert "locked" in body["error"]
        # The computed plan comes back in the 503, whole.
        assert body["detail"]["kind"] == "plan_not_stored"
        assert body["detail"]["record"]["plan"]["recovered"] == 2
        _same_connection_still_works(client, response)
        listing = client.get("/plans")
        _check_error(listing, 503, None, "locked")
    finally:
        locker.rollback()
        locker.close()
        app.state.services.store._db.execute("PRAGMA busy_timeout = 5000")
    assert client.get("/plans").status_code == 200


def test_a_read_only_database_is_a_json_503(server, client):
    _base_url, app = server
    db = app.state.services.store._db
    db.execute("PRAGMA query_only = ON")  # as a read-only file or mount does: every write is refused
    try:
        response = client.post("/plans", json=hand_made_scenario_data())
        body = _check_error(response, 503, None, "readonly")
        assert body["detail"]["record"]["id"]
        _same_connection_still_works(client, response)
        assert client.get("/plans").status_code == 200  # reading still works
    finally:
        db.execute("PRAGMA query_only = OFF")


def test_the_openapi_document_is_served_and_json(client):
    spec = client.get("/openapi.json").json()
    assert json.dumps(spec)  # serialisable, and so publishable


def test_even_an_unforeseen_500_keeps_the_connection(server, client, monkeypatch):
    _base_url, app = server

    async def broken():
        raise RuntimeError("a bug nobody foresaw")

    client.get("/health")
    monkeypatch.setattr(app.state.services.plans, "summaries", broken)
    response = client.get("/plans")
    body = _check_error(response, 500, None, "internal error")
    assert body["detail"]["exception"] == "RuntimeError" and "nobody foresaw" not in response.text
    _same_connection_still_works(client, response)
