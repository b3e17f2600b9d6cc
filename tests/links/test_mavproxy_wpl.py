"""A WPL 110 export loaded by MAVProxy (`wp load`) and uploaded by it to the simulator arrives intact."""

import subprocess
import sys
import time
from pathlib import Path as FilePath

import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from links.mission_files import write_wpl_text
from links.mission_items import same_on_the_wire
from links.mission_protocol import MissionClient
from planner.path import Path, Pose, Segment
from tests.links.sim_fixtures import ORIGIN, running_simulator

pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(90)]

MAVPROXY = FilePath(sys.executable).parent / "mavproxy.py"


@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy is not installed in this environment")
@pytest.mark.parametrize("profile", ["arc", "loiter"])
def test_mavproxy_loads_and_uploads_our_wpl(tmp_path, profile):
    frame = LocalFrame(GeodeticPoint(**ORIGIN))
    path = Path(
        Pose(0.0, 0.0, 0.5),
        (
            Segment.line(3000.0),
            Segment.arc(2000.0, 1.5),
            Segment.line(1000.0),
            Segment.arc(2500.0, -6.283185307179586),
            Segment.line(500.0),
        ),
    )
    items = encode_path(path, frame, EncodingOptions(profile=profile, speed_m_s=100.0, chord_tolerance_m=20.0)).items
    wpl = tmp_path / "mission.waypoints"
    wpl.write_text(write_wpl_text(items))
    with running_simulator(1) as process:
        port = process.addresses()[0].port
        mavproxy = subprocess.Popen(
            [
                sys.executable,
                str(MAVPROXY),
                f"--master=udpout:127.0.0.1:{port}",
                "--daemon",
                "--non-interactive",
                "--target-system=1",
                "--target-component=1",
                "--source-system=254",
                f"--cmd=wp load {wpl}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            cwd=tmp_path,
        )
        try:
            deadline = time.monotonic() + 40.0
            while time.monotonic() < deadline and process.snapshot(1).mission_count != len(items):
                time.sleep(0.2)
        finally:
            mavproxy.terminate()
            try:
                output = mavproxy.communicate(timeout=10)[0].decode(errors="replace")
            except subprocess.TimeoutExpired:
                mavproxy.kill()
                output = mavproxy.communicate()[0].decode(errors="replace")
        assert f"Loaded {len(items)} waypoints" in output, output[-2000:]
        with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{port}",))) as connection:
            held = MissionClient(connection, 1).download()
    assert len(held) == len(items)
    # Exact, although MAVProxy truncates WPL degrees to degE7 with int(): see links.mission_files.
    assert all(same_on_the_wire(sent, got) for sent, got in zip(items, held, strict=True))
