"""links' errors are one family (LinksError) and keep the builtin bases callers already catch."""

import pytest

from links.connection import MavlinkConnectionError
from links.errors import LinksError
from links.geodesy import GeodesyError, LocalFrame
from links.mission_encoding import EncodingError
from links.mission_files import MissionFileError, read_wpl_text
from links.mission_protocol import MissionProtocolError
from links.mother_route import MotherRouteError
from links.plan_paths import PlanFileError
from links.telemetry import TelemetryError, TelemetryRegistry


@pytest.mark.parametrize(
    ("error_type", "builtin"),
    [
        (MavlinkConnectionError, RuntimeError),
        (GeodesyError, ValueError),
        (EncodingError, ValueError),
        (MissionFileError, ValueError),
        (MissionProtocolError, RuntimeError),
        (MotherRouteError, RuntimeError),
        (PlanFileError, ValueError),
        (TelemetryError, LookupError),
    ],
)
def test_every_links_error_is_a_links_error_and_keeps_its_builtin_base(error_type, builtin):
    assert issubclass(error_type, LinksError) and issubclass(error_type, builtin)


def test_raised_errors_are_caught_by_either_base():
    with pytest.raises(LinksError, match="latitude"):
        LocalFrame().to_local(95.0, 0.0)
    with pytest.raises(ValueError, match="QGC WPL 110"):
        read_wpl_text("not a mission")
    with pytest.raises(LookupError, match="vehicle 7 has not been heard"):
        TelemetryRegistry().get(7)
    with pytest.raises(LinksError, match="vehicle 3: upload: no answer"):
        raise MissionProtocolError(3, "upload", "no answer")
