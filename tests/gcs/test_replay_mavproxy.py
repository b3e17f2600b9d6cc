"""`recovery replay` into MAVProxy (`mavproxy.py --master=udpin:...`), a real ground station: it detects the
replayed vehicle, and its own telemetry log, read back with links.tlog, holds every replayed frame byte for byte
at the replayed pace."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from gcs.cli import main
from links.mavlink_dialect import get_dialect
from links.tlog import TlogWriter, read_tlog
from tests.gcs.service_helpers import free_udp_port

D = get_dialect()
MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
START_US = 1_700_000_000_000_000
INTERVAL_US = 100_000


@pytest.mark.sitl
@pytest.mark.timeout(60)
@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy is not installed in this environment")
def test_mavproxy_takes_a_replayed_flight_and_logs_it_as_recorded(tmp_path, capsys):
    sender = D.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = []
    for i in range(20):
        message = (
            D.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)
            if i % 2 == 0
            else D.MAVLink_global_position_int_message(i * 100, 10**7 + i, 10**7, 10**5, 10**5, 0, 0, 0, 9000)
        )
        frames.append(bytes(message.pack(sender)))
    writer = TlogWriter(tmp_path, "flight", rotate_bytes=10**6, rotate_s=3600.0)
    writer.write((START_US + i * INTERVAL_US, frame) for i, frame in enumerate(frames))
    writer.close()

    port = free_udp_port()
    mavproxy = subprocess.Popen(
        [sys.executable, str(MAVPROXY), f"--master=udpin:127.0.0.1:{port}", "--daemon", "--non-interactive"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        cwd=tmp_path,  # where it writes its mav.tlog
    )
    output: list[str] = []
    listening = threading.Event()

    def read_output() -> None:
        for line in iter(mavproxy.stdout.readline, b""):
            output.append(line.decode(errors="replace"))
            if "Waiting for heartbeat" in output[-1]:
                listening.set()

    reader = threading.Thread(target=read_output, daemon=True)
    reader.start()
    try:
        assert listening.wait(30), "".join(output)
        code = main(["replay", str(writer.files[0]), "--mavlink", f"udpout:127.0.0.1:{port}", "--speedup", "2"])
        assert code == 0, capsys.readouterr().err
        time.sleep(0.5)
    finally:
        mavproxy.terminate()
        try:
            mavproxy.wait(timeout=10)
        except subprocess.TimeoutExpired:
            mavproxy.kill()
            mavproxy.wait(timeout=5)
        reader.join(5)
    assert any("Detected vehicle 1:1" in line for line in output), "".join(output)
    logged = [record for record in read_tlog(tmp_path / "mav.tlog") if record.source_system == 1]
    assert [record.frame for record in logged] == frames
    # Recorded 0.1 s apart, replayed at 2x: MAVProxy's clock saw them 0.05 s apart.
    gaps_s = [b.time_s - a.time_s for a, b in zip(logged, logged[1:], strict=False)]
    assert sum(gaps_s) / len(gaps_s) == pytest.approx(INTERVAL_US / 1e6 / 2, rel=0.2)
