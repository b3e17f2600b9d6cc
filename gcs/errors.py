"""The service's error family: every error the service reports to a caller derives from `ServiceError`.

Each subclass names the HTTP status it means (`http_status`) and, where a caller needs more than the message,
the JSON detail it carries (`detail`), so that the REST layer has one handler for the whole family instead of
a table of types. The message is written for the person who has to act on it: what was refused, and what to
change.
"""

from __future__ import annotations

import re
from typing import ClassVar


class ServiceError(Exception):
    """An error reported to the service's caller; `http_status` is the status the REST API answers with."""

    http_status: ClassVar[int] = 500

    @property
    def kind(self) -> str:
        """The detail's machine-readable kind: PlanNotFoundError -> 'plan_not_found'."""
        return error_kind(self)

    def message(self) -> str:
        """The REST answer's `error` text; subclasses that owe the caller more than their own text override it."""
        return str(self)

    def detail(self) -> object:
        """The JSON `detail` of the REST answer; subclasses with more to say override it."""
        return {"kind": self.kind}


def error_kind(error: BaseException) -> str:
    """PlanNotFoundError -> 'plan_not_found': a machine-readable name for any error type."""
    name = type(error).__name__.removesuffix("Error")
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()
