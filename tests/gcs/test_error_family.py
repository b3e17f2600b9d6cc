"""The ServiceError family: every error the service reports says its own HTTP status, and the REST layer's one
handler answers with that status and the error's own message and detail."""

from __future__ import annotations

import importlib
import pkgutil

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

import gcs
from gcs.errors import ServiceError, error_kind
from gcs.main import _install_error_handlers


def _service_error_types() -> list[type[ServiceError]]:
    for module in pkgutil.walk_packages(gcs.__path__, "gcs."):
        importlib.import_module(module.name)
    found: list[type[ServiceError]] = []
    pending = list(ServiceError.__subclasses__())
    while pending:
        error_type = pending.pop()
        found.append(error_type)
        pending.extend(error_type.__subclasses__())
    # Only the service's own: the tests below define local subclasses that must not count.
    return sorted({t for t in found if t.__module__.startswith("gcs.")}, key=lambda t: t.__qualname__)


def test_every_service_error_names_a_status_of_its_own():
    types = _service_error_types()
    assert len(types) >= 10, [t.__name__ for t in types]
    for error_type in types:
        declared = [klass for klass in error_type.__mro__ if "http_status" in vars(klass)]
        assert declared[0] is not ServiceError, f"{error_type.__name__} does not say which HTTP status it means"
        assert 400 <= error_type.http_status < 600


def test_error_kind_is_snake_case_without_the_suffix():
    class PlanNotFoundError(ServiceError):
        pass

    assert error_kind(PlanNotFoundError("x")) == "plan_not_found"
    assert PlanNotFoundError("x").kind == "plan_not_found"


@pytest.mark.parametrize("status", [404, 409, 422, 502, 503, 504])
def test_the_one_handler_answers_with_the_errors_status_message_and_detail(status):
    class SampleError(ServiceError):
        http_status = status

        def message(self) -> str:
            return f"told: {self}"

        def detail(self) -> object:
            return {"kind": self.kind, "extra": [1, 2]}

    app = FastAPI()
    _install_error_handlers(app)

    @app.get("/boom")
    def boom():
        raise SampleError("the vehicle is busy")

    answer = TestClient(app).get("/boom")
    assert answer.status_code == status
    assert answer.json() == {"error": "told: the vehicle is busy", "detail": {"kind": "sample", "extra": [1, 2]}}
