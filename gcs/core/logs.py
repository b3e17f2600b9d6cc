"""How `recovery serve` logs: plain text (the default) or JSON lines (RECOVERY_LOG_FORMAT=json).

`logging_config(log_format)` is a logging.config.dictConfig for uvicorn's `log_config`, so the server's own
loggers (uvicorn.error, uvicorn.access) and the service's (gcs.*, links.*) all write to stderr through one
root handler, in one format. Nothing is configured at import: `recovery serve` passes it to uvicorn.

A JSON line holds `time` (UTC, ISO 8601, milliseconds), `level`, `logger` and `message`, the traceback as
`exception` when there is one, and every extra the call gave (`log.info("...", extra={"plan_id": ...})`),
as JSON where it can be and as its repr where it cannot. uvicorn's access lines also carry `client`,
`method`, `path` and `status`.
"""

from __future__ import annotations

import datetime
import json
import logging
from typing import Any, Literal

LogFormat = Literal["text", "json"]

# The attributes every LogRecord has: anything else on a record came from `extra=`.
_RECORD_ATTRIBUTES = frozenset(vars(logging.LogRecord("", logging.INFO, "", 0, "", None, None))) | {
    "message",
    "asctime",
    "color_message",  # uvicorn's coloured copy of the message
    "taskName",  # Python 3.12+
}
TEXT_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def _json_value(value: object) -> object:
    try:
        json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)
    return value


class JsonLinesFormatter(logging.Formatter):
    """One JSON object per record, on one line (newlines in messages and tracebacks are escaped by JSON)."""

    def format(self, record: logging.LogRecord) -> str:
        document: dict[str, Any] = {
            "time": datetime.datetime.fromtimestamp(record.created, datetime.UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname,
            "logger": record.name,
            "message": record.getMessage(),
        }
        if record.name == "uvicorn.access" and isinstance(record.args, tuple) and len(record.args) == 5:
            client, method, path, _http_version, status = record.args
            document |= {"client": client, "method": method, "path": path, "status": status}
        for name, value in vars(record).items():
            if name not in _RECORD_ATTRIBUTES and name not in document:
                document[name] = _json_value(value)
        if record.exc_info:
            document["exception"] = self.formatException(record.exc_info)
        if record.stack_info:
            document["stack"] = self.formatStack(record.stack_info)
        return json.dumps(document, ensure_ascii=False)


def logging_config(log_format: LogFormat, level: str = "INFO") -> dict[str, Any]:
    """A dictConfig sending every logger's records at `level` and above to stderr, as text or JSON lines.

    Parameters
    ----------
    log_format
        ``"text"``: ``time LEVEL logger: message``; ``"json"``: JsonLinesFormatter.
    level
        The root logger's level, e.g. ``"INFO"``.

    Returns
    -------
    dict
        For ``logging.config.dictConfig``, or uvicorn's ``log_config``.

    Examples
    --------
    >>> logging_config("json")["handlers"]["stderr"]["formatter"]
    'json'
    """
    formatters: dict[str, dict[str, Any]] = {
        "text": {"format": TEXT_FORMAT},
        "json": {"()": JsonLinesFormatter},
    }
    # uvicorn's loggers hand their records to the root handler, so that they share its format.
    uvicorn_loggers = {
        name: {"handlers": [], "propagate": True} for name in ("uvicorn", "uvicorn.error", "uvicorn.access")
    }
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "formatters": {log_format: formatters[log_format]},
        "handlers": {
            "stderr": {"class": "logging.StreamHandler", "formatter": log_format, "stream": "ext://sys.stderr"}
        },
        "loggers": uvicorn_loggers,
        "root": {"handlers": ["stderr"], "level": level},
    }
