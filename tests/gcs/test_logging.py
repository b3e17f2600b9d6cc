"""RECOVERY_LOG_FORMAT=json: each log line is one JSON object with time, level, logger, message and the
extras, read back with json.loads; from the formatter itself and from a real `recovery serve`."""

from __future__ import annotations

import datetime
import io
import json
import logging

import httpx
import pytest

from gcs.core.logs import JsonLinesFormatter, logging_config
from tests.robustness.service_helpers import ServiceProcess

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def json_log():
    """A logger of its own writing JSON lines to a buffer (the root logger and pytest's handlers untouched)."""
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.setFormatter(JsonLinesFormatter())
    logger = logging.getLogger("tests.json_lines")
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)
    logger.propagate = False
    yield logger, stream
    logger.removeHandler(handler)


def _lines(stream: io.StringIO) -> list[dict]:
    return [json.loads(line) for line in stream.getvalue().splitlines()]


def test_a_record_is_one_json_line_with_its_fields_and_extras(json_log):
    logger, stream = json_log
    before = datetime.datetime.now(datetime.UTC)
    logger.warning("plan %s took %.1f s\nsecond line", "ab12", 2.25, extra={"plan_id": "ab12", "uavs": [1, 2]})
    after = datetime.datetime.now(datetime.UTC)
    logger.info("an extra that is no JSON", extra={"when": object, "count": 3})
    assert len(stream.getvalue().splitlines()) == 2  # the newline in the message stays inside its line
    first, second = _lines(stream)
    assert first["level"] == "WARNING" and first["logger"] == "tests.json_lines"
    assert first["message"] == "plan ab12 took 2.2 s\nsecond line"
    assert first["plan_id"] == "ab12" and first["uavs"] == [1, 2]
    stamp = datetime.datetime.fromisoformat(first["time"])
    assert stamp.utcoffset() == datetime.timedelta(0)
    assert before - datetime.timedelta(milliseconds=1) <= stamp <= after
    assert second["count"] == 3 and second["when"] == repr(object)
    assert set(first) == {"time", "level", "logger", "message", "plan_id", "uavs"}  # no LogRecord internals


def test_an_exception_travels_as_its_traceback(json_log):
    logger, stream = json_log
    try:
        raise ZeroDivisionError("division by zero")
    except ZeroDivisionError:
        logger.exception("the plan failed")
    (line,) = _lines(stream)
    assert line["level"] == "ERROR" and line["message"] == "the plan failed"
    assert line["exception"].startswith("Traceback") and "ZeroDivisionError: division by zero" in line["exception"]


def test_the_config_routes_every_logger_through_one_handler_in_the_format_asked():
    text, json_lines = logging_config("text"), logging_config("json")
    assert json_lines["formatters"]["json"]["()"] is JsonLinesFormatter
    assert "%(name)s" in text["formatters"]["text"]["format"]
    for config in (text, json_lines):
        assert config["root"]["handlers"] == ["stderr"] and config["disable_existing_loggers"] is False
        assert config["loggers"]["uvicorn.access"] == {"handlers": [], "propagate": True}


def _json_line(line: str) -> dict:
    try:
        return json.loads(line)
    except json.JSONDecodeError:
        pytest.fail(f"not a JSON line in the service's log: {line!r}")


def test_recovery_serve_with_json_logs_writes_only_json_lines(tmp_path):
    log_path = tmp_path / "service.log"
    # Planner threads: with the process pool, multiprocessing's resource tracker (a process of its own, which
    # shares the service's stderr but not its logging) may print a plain-text warning about the pool's
    # semaphores as the service stops.
    service = ServiceProcess(
        log_path, tmp_path / "recovery.sqlite3", RECOVERY_LOG_FORMAT="json", RECOVERY_PLANNING_EXECUTOR="thread"
    )
    try:
        service.wait_ready()
        assert httpx.get(service.base_url + "/metrics", timeout=5).status_code == 200
    finally:
        service.stop()
    lines = [_json_line(line) for line in log_path.read_text().splitlines() if line.strip()]
    assert all({"time", "level", "logger", "message"} <= set(line) for line in lines)
    assert any(line["logger"] == "gcs.main" and line["message"].startswith("service ready") for line in lines)
    assert any(line["logger"] == "uvicorn.error" and "Uvicorn running" in line["message"] for line in lines)
    access = [line for line in lines if line["logger"] == "uvicorn.access"]
    assert {(line["method"], line["path"], line["status"]) for line in access} >= {
        ("GET", "/health", 200),
        ("GET", "/metrics", 200),
    }
