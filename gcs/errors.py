"""The service's error family: every error the service reports to a caller derives from `ServiceError`.

Each subclass names the HTTP status it means (`http_status`), so that the REST layer has one handler for the
whole family instead of a table of types; the CLI reports the same message. The message is written for the
person who has to act on it: what was refused, and what to change.
"""

from __future__ import annotations

from typing import ClassVar


class ServiceError(Exception):
    """An error reported to the service's caller; `http_status` is the status the REST API answers with."""

    http_status: ClassVar[int] = 500
