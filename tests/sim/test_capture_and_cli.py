"""Recovery in the running simulator (captures seen on the wire and in the event log), and `recovery sim`."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from links.mavlink_dialect import get_dialect
from sim.recovery import capture_report, load_event_log
from tests.sim.helpers import scenario_document

pytestmark = pytest.mark.sitl
d = get_dialect()
REPO = Path(__file__).resolve().parents[2]


def test_mother_overtakes_a_uav_on_its_course_and_captures_it(start_sim, tmp_path):
    # Mother at (0, -3000) heading east at 30 m/s; UAV 1 600 m ahead on the same line at 20 m/s: the gap
    # closes at 10 m/s, so the UAV enters the 100 m capture radius at t = 50 s with zero heading error.
    # UAV 2 flies the same way 200 m to the north: closest approach 200 m, a near miss.
    document = scenario_document(uavs=((1, 600.0, -3000.0, 90.0), (2, 600.0, -2800.0, 90.0)), service_time_s=30.0)
    log = tmp_path / "events.json"
    sim = start_sim(document, speedup=40.0, event_log_path=str(log))
    gcs = start_sim.gcs(sim.port_of(1))
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and len(sim.events()) < 2:
        time.sleep(0.05)
    events = {event.uav_id: event for event in sim.events()}
    capture, near_miss = events[1], events[2]
    assert capture.kind == "capture"
    assert capture.time_s == pytest.approx(50.0, abs=0.15)
    assert capture.miss_distance_m == pytest.approx(100.0, abs=1.5) and capture.heading_error_deg < 0.01
    # At the closest approach (t = 60 s) the mother is still busy with UAV 1 (service time 30 s).
    assert near_miss.kind == "near_miss" and near_miss.reason == "outside capture radius, mother busy"
    assert near_miss.miss_distance_m == pytest.approx(200.0, abs=1.0)
    assert [e.kind for e in load_event_log(log)] == [e.kind for e in sim.events()]
    # The report names the mother and the capture's own instant (vehicle UTC: the fixture starts at 1.7e9 s), and
    # comes again with the next heartbeats (one per wall second), so that one lost frame loses no capture.
    expected = capture_report(sim.mother_system_id, 1_700_000_000.0 + capture.time_s)
    assert expected == f"Captured by mother 250 at {1_700_000_000.0 + capture.time_s:.3f}"
    reports = []
    deadline = time.monotonic() + 4.0
    while time.monotonic() < deadline and len(reports) < 3:
        report = gcs.wait("STATUSTEXT", src=1, condition=lambda m: "Captured" in m.text, timeout_s=2.0)
        if report is not None:
            reports.append(report.text)
    assert reports == [expected] * 3
    heartbeat = gcs.wait("HEARTBEAT", src=1, condition=lambda m: m.system_status == d.MAV_STATE_STANDBY)
    assert heartbeat is not None and not heartbeat.base_mode & d.MAV_MODE_FLAG_SAFETY_ARMED
    captured, mother = sim.snapshot(1), sim.snapshot(sim.mother_system_id)
    assert captured.captured and captured.state.speed_m_s == 0.0
    assert abs(captured.state.east_m - mother.state.east_m) < 40.0  # rides on the mother (snapshot skew)


def test_recovery_sim_command_runs_and_reports(tmp_path):
    scenario = tmp_path / "scenario.json"
    scenario.write_text(json.dumps(scenario_document(uavs=((1, 0.0, 0.0, 0.0), (2, 100.0, 0.0, 90.0)))))
    log = tmp_path / "events.json"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "sim",
            str(scenario),
            "--port-per-vehicle",
            "0",
            "--speedup",
            "0",
            "--duration-s",
            "120",
            "--event-log",
            str(log),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    links, summary = lines[:-1], lines[-1]
    assert [link["system_ids"] for link in links] == [[1], [2], [250]]
    assert all(link["port"] > 0 and link["host"] == "127.0.0.1" for link in links)
    assert summary["sim_time_s"] == pytest.approx(120.0)
    assert summary["achieved_speedup"] > 1.0
    assert json.loads(log.read_text())["rules"]["capture_radius_m"] == 100.0


def test_recovery_sim_command_rejects_a_bad_scenario_with_the_field_named(tmp_path):
    document = scenario_document()
    document["uav"]["turn_radius_m"] = "wide"  # a missing one takes the format's default (2000 m)
    scenario = tmp_path / "bad.json"
    scenario.write_text(json.dumps(document))
    result = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "sim", str(scenario), "--duration-s", "1"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "uav.turn_radius_m" in result.stderr and "Traceback" not in result.stderr
