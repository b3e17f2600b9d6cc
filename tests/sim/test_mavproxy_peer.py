"""MAVProxy as the ground station: `wp load FILE`, then `wp save FILE` in the same session, over UDP.

MAVProxy runs as a subprocess in its own session, bounded by timeouts and killed by its PID (group).
Its --cmd commands run before it has seen the vehicle, which is fine for `wp load` (the vehicle drives
the upload and re-requests) but not for `wp save` (a MISSION_COUNT arriving while MAVProxy still
waits for the first heartbeat is dropped, and MAVProxy does not retry it): so `wp save` is typed on
its stdin once the upload is done, as a user would.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from sim import mission_items as mi
from tests.sim.helpers import lines_arcs_loiter_mission, wait_until

pytestmark = pytest.mark.sitl

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


def wpl_text(items) -> str:
    """A QGC WPL 110 file in MAVProxy's own number format (6 decimals), so the text must round-trip."""
    lines = ["QGC WPL 110"]
    for item in items:
        frame = mi.FRAME_GLOBAL_RELATIVE_ALT if item.frame == mi.FRAME_GLOBAL_RELATIVE_ALT_INT else item.frame
        lat, lon = (round(item.lat_deg, 6), round(item.lon_deg, 6)) if item.frame != mi.FRAME_MISSION else (0, 0)
        numbers = (item.param1, item.param2, item.param3, item.param4, lat, lon, item.z)
        lines.append(
            "\t".join(
                [
                    f"{item.seq:d}",
                    f"{item.current:d}",
                    f"{frame:d}",
                    f"{item.command:d}",
                    *(f"{value:f}" for value in numbers),
                    f"{item.autocontinue:d}",
                ]
            )
        )
    return "\n".join(lines) + "\n"


@contextlib.contextmanager
def mavproxy(port: int, workdir: Path, commands: str):
    process = subprocess.Popen(
        [
            str(MAVPROXY),
            f"--master=udpout:127.0.0.1:{port}",
            "--target-system=1",
            "--target-component=1",
            "--default-modules=wp",
            f"--state-basedir={workdir}",
            f"--logfile={workdir / 'mavproxy.tlog'}",
            f"--cmd={commands}",
        ],
        cwd=workdir,
        stdin=subprocess.PIPE,
        stdout=(workdir / "mavproxy.log").open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
        text=True,
    )
    try:
        yield process
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(5)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(5)


@pytest.mark.slow
@pytest.mark.skipif(not MAVPROXY.exists() and shutil.which("mavproxy.py") is None, reason="MAVProxy not installed")
def test_mavproxy_wp_load_then_wp_save_round_trip(start_sim, tmp_path):
    sim = start_sim(port_per_vehicle_base=0)
    items = lines_arcs_loiter_mission()
    source, saved = tmp_path / "mission.txt", tmp_path / "saved.txt"
    source.write_text(wpl_text(items))
    with mavproxy(sim.port_of(1), tmp_path, f"wp load {source}") as process:
        assert wait_until(lambda: sim.snapshot(1).mission_count == len(items), 30.0), (
            tmp_path / "mavproxy.log"
        ).read_text()
        process.stdin.write(f"wp save {saved}\n")
        process.stdin.flush()
        assert wait_until(lambda: saved.exists() and saved.read_text().count("\n") == len(items) + 1, 30.0), (
            tmp_path / "mavproxy.log"
        ).read_text()
    assert saved.read_text() == source.read_text()
    # And what the vehicle stores, item by item, is what the file says.
    gcs = start_sim.gcs(sim.port_of(1))
    stored = gcs.download(1)
    for original, kept in zip(items, stored, strict=True):
        assert (kept.seq, kept.command, kept.current, kept.autocontinue) == (
            original.seq,
            original.command,
            original.current,
            original.autocontinue,
        )
        assert (kept.param1, kept.param2, kept.param3, kept.param4, kept.z) == pytest.approx(
            (original.param1, original.param2, original.param3, original.param4, original.z)
        )
        assert abs(kept.x - original.x) <= 10 and abs(kept.y - original.y) <= 10  # the file has 6 decimals
