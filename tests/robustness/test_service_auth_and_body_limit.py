"""Issue 9, item 4: the token is checked before the body is read, bodies are limited
(RECOVERY_MAX_BODY_BYTES, 413) without reading past the limit, and GET /plans reads no plan document."""

from __future__ import annotations

import asyncio
import socket
import sqlite3
import time

import httpx
import pytest

from gcs.api.middleware import BodyLimit
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import client_for, settings_for
from tests.robustness.service_helpers import client_port, served

pytestmark = pytest.mark.timeout(120)

TOKEN = "s3cret"
LIMIT_BYTES = 200_000


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    settings = settings_for(tmp_path_factory.mktemp("auth"), api_token=TOKEN, max_body_bytes=LIMIT_BYTES)
    with served(settings) as (base_url, _app):
        yield base_url


def test_unauthenticated_malformed_json_is_401_not_422(server):
    with httpx.Client(base_url=server, timeout=10) as client:
        for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": f"Basic {TOKEN}"}):
            response = client.post(
                "/plans", content=b"{not json", headers={"content-type": "application/json", **headers}
            )
            assert response.status_code == 401, response.text
            assert response.json()["detail"] == {"kind": "unauthorized"}
            assert response.headers["www-authenticate"] == "Bearer"
        health = client.get("/health")
        assert health.status_code == 200 and client_port(health) == client_port(response)
        good = client.post(
            "/plans",
            content=b"{not json",
            headers={"content-type": "application/json", "Authorization": f"Bearer {TOKEN}"},
        )
        assert good.status_code == 422  # with the token, the body is read and found wanting


def _raw_request(base_url: str, head: bytes, body_part: bytes, timeout_s: float = 5.0) -> tuple[bytes, float]:
    """Send a request's head and only part of its body; the response and how long it took to come."""
    host, port = base_url.removeprefix("http://").split(":")
    with socket.create_connection((host, int(port)), timeout=timeout_s) as sock:
        started = time.monotonic()
        sock.sendall(head + body_part)
        response = b""
        while b"\r\n\r\n" not in response:
            chunk = sock.recv(65536)
            if not chunk:
                break
            response += chunk
        return response, time.monotonic() - started


def test_a_declared_50_mb_body_is_413_before_it_is_sent(server):
    # Only 10 bytes of the 50 MB follow the head: an answer within the timeout proves nothing waited for them.
    for authorization in (b"", f"Authorization: Bearer {TOKEN}\r\n".encode()):
        head = (
            b"POST /plans HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            + authorization
            + b"Content-Length: 50000000\r\n\r\n"
        )
        response, elapsed_s = _raw_request(server, head, b'{"uavs": [')
        assert response.startswith(b"HTTP/1.1 413"), response[:200]
        assert b"connection: close" in response.lower()
        assert elapsed_s < 2.0


def test_a_chunked_body_over_the_limit_is_413(server):
    with httpx.Client(base_url=server, timeout=10, headers={"Authorization": f"Bearer {TOKEN}"}) as client:

        def chunks():
            for _ in range(3 * LIMIT_BYTES // 10_000):
                yield b" " * 10_000

        response = client.post("/plans", content=chunks(), headers={"content-type": "application/json"})
        assert response.status_code == 413, response.text
        assert str(LIMIT_BYTES) in response.json()["error"] and "RECOVERY_MAX_BODY_BYTES" in response.json()["error"]
        assert client.get("/health").status_code == 200
        # A body under the limit is read as usual.
        assert client.post("/plans", json=hand_made_scenario_data()).status_code == 201


def test_the_limit_reads_no_more_than_the_limit():
    """At the ASGI level: how much BodyLimit lets the app pull from the client before it answers 413."""
    chunk_bytes, limit_bytes = 1000, 10_500
    pulled = []

    async def receive():
        pulled.append(chunk_bytes)
        return {"type": "http.request", "body": b"x" * chunk_bytes, "more_body": True}

    async def greedy_app(scope, receive, send):
        while True:  # reads forever, as a handler that trusts its client would
            await receive()

    sent = []

    async def send(message):
        sent.append(message)

    middleware = BodyLimit(greedy_app, max_body_bytes=limit_bytes)
    asyncio.run(asyncio.wait_for(middleware({"type": "http", "headers": []}, receive, send), 5))
    assert sum(pulled) <= limit_bytes + chunk_bytes
    assert sent[0]["status"] == 413


def test_health_stays_fast_while_bodies_are_refused(server):
    head = (
        b"POST /plans HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: 50000000\r\n\r\n"
    )
    with httpx.Client(base_url=server, timeout=10) as client:
        for _ in range(20):
            _raw_request(server, head, b"[")
            started = time.monotonic()
            assert client.get("/health").status_code == 200
            assert time.monotonic() - started < 0.5


def test_listing_plans_reads_no_plan_document(tmp_path):
    with client_for(settings_for(tmp_path)) as client:
        for name in ("first", "second"):
            assert client.post("/plans", json=dict(hand_made_scenario_data(), name=name)).status_code == 201
        db = client.app.state.services.store._db
        columns_read = set()

        def authorizer(action, table, column, _database, _trigger):
            if action == sqlite3.SQLITE_READ:
                columns_read.add((table, column))
            return sqlite3.SQLITE_OK

        db.set_authorizer(authorizer)
        try:
            listing = client.get("/plans")
        finally:
            db.set_authorizer(None)
    assert listing.status_code == 200
    assert [summary["name"] for summary in listing.json()] == ["first", "second"]
    assert all(summary["recovered"] == 2 and summary["solver_status"] for summary in listing.json())
    assert ("plans", "name") in columns_read and ("plans", "document") not in columns_read
