"""The link, transfer, upload and route errors are ServiceErrors carrying the HTTP status the API answers
with, and stay RuntimeErrors for the code that catches those."""

import pytest

from gcs.errors import ServiceError
from gcs.services.fleet_link import LinkUnavailableError, MissionTransferError
from gcs.services.mother_route import RouteUnavailableError
from gcs.services.uploads import UploadConflictError


@pytest.mark.parametrize(
    ("error_type", "http_status"),
    [
        (LinkUnavailableError, 503),
        (MissionTransferError, 502),
        (UploadConflictError, 409),
        (RouteUnavailableError, 502),
    ],
)
def test_each_error_carries_its_status(error_type, http_status):
    assert issubclass(error_type, ServiceError) and issubclass(error_type, RuntimeError)
    assert error_type.http_status == http_status
    assert error_type("why").http_status == http_status
