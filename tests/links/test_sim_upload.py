"""30 UAVs of the project's simulator receive their missions concurrently over one loopback endpoint."""

import threading
import time
from dataclasses import dataclass

import numpy as np
import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, decode_mission, encode_path
from links.mission_protocol import MissionClient, MissionProtocolError, ProtocolTiming
from links.mission_upload import UploadMonitor, UploadOptions, upload_missions
from links.telemetry import RoleConfig, TelemetryRegistry
from planner.path import Path, Pose
from tests.links.path_fixtures import random_path
from tests.links.sim_fixtures import MOTHER_SYSTEM_ID, ORIGIN, running_simulator

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(180)]

FRAME = LocalFrame(GeodeticPoint(ORIGIN["lat_deg"], ORIGIN["lon_deg"], ORIGIN["alt_m"]))
UAV_IDS = list(range(1, 31))


def _missions(seed: int):
    rng = np.random.default_rng(seed)
    missions = {}
    for system_id in UAV_IDS:
        shape = random_path(rng, segment_count=5)
        # Start each path near its UAV's grid position (the encoder does not care, the simulator flies it).
        index = system_id - 1
        path = Path(Pose(5000.0 * (index % 6), 5000.0 * (index // 6), shape.start.heading_rad), shape.segments)
        missions[system_id] = encode_path(path, FRAME, EncodingOptions(speed_m_s=100.0)).items
    return missions


def _upload(process, missions, options=None):
    options = options or UploadOptions()
    port = process.addresses()[0].port
    with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{port}",))) as connection:
        registry = TelemetryRegistry(RoleConfig(MOTHER_SYSTEM_ID)).attach(connection)
        connection.wait_for_vehicles(UAV_IDS, 10.0)
        monitor = UploadMonitor(sorted(missions), {sid: len(items) for sid, items in missions.items()})
        observed = []
        finished = threading.Event()

        def watch():  # what an operator's progress display would see while the upload runs
            while not finished.wait(0.005):
                observed.extend(monitor.snapshot().values())

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        started = time.monotonic()
        results = upload_missions(connection, missions, options, monitor)
        elapsed = time.monotonic() - started
        finished.set()
        watcher.join(2.0)

        time.sleep(1.5)  # a few heartbeats after the switch to AUTO
        modes = {sid: registry.get(sid).mode for sid in UAV_IDS if sid in registry.vehicles()}
        # The read-back uses the upload's own timing: on a lossy link that means its extra retries.
        held = {sid: _download(MissionClient(connection, sid, timing=options.timing)) for sid in (1, 30)}
    return UploadRun(results, elapsed, modes, monitor, observed, held)


def _download(client: MissionClient, attempts: int = 3):
    """The vehicle's mission, resuming a broken-off download as the upload's read-back does: on a lossy link
    one item exchange of six tries fails now and then (0.36^6 = 0.2 % at 20 % loss each way)."""
    partial: list = []
    for attempt in range(1, attempts + 1):
        try:
            return client.download(partial=partial)
        except MissionProtocolError:
            if attempt == attempts:
                raise


@dataclass(frozen=True)
class UploadRun:
    results: dict
    elapsed_s: float
    modes: dict
    monitor: UploadMonitor
    observed: list  # progress snapshots taken while the upload ran
    held: dict  # missions downloaded afterwards from UAVs 1 and 30


def test_thirty_uavs_receive_their_missions_concurrently():
    missions = _missions(1)
    with running_simulator(30) as process:
        run = _upload(process, missions)
    results, elapsed, modes, monitor, held = run.results, run.elapsed_s, run.modes, run.monitor, run.held
    failed = {sid: r.reason for sid, r in results.items() if not r.ok}
    assert not failed
    assert all(r.verified and r.started for r in results.values())
    assert all(mode == "AUTO" for mode in modes.values()) and len(modes) == 30
    assert all(p.step == "done" for p in monitor.snapshot().values())
    # Progress was visible during the run: vehicles part-way through their upload and their read-back.
    assert any(p.step == "upload" and 0 < p.items_done < p.items_total for p in run.observed)
    assert any(p.step == "verify" for p in run.observed)
    # The simulator holds what was sent, and it decodes back to the planned path.
    for sid in (1, 30):
        assert (
            decode_mission(held[sid], FRAME).path.end.distance_to_m(decode_mission(missions[sid], FRAME).path.end)
            < 1e-6
        )
    assert elapsed < 20.0


@pytest.mark.slow
def test_twenty_percent_loss_still_completes_and_verifies():
    missions = _missions(2)
    # Each exchange (request and answer) survives 20 % loss each way with p = 0.64. With the spec's 5
    # retries a command then fails 0.36^6 = 0.2 % of the time, and two commands on each of 30 vehicles make
    # a run fail about one time in eight, although nothing is wrong. A lossy link gets a bigger budget.
    options = UploadOptions(timing=ProtocolTiming(retries=10))
    with running_simulator(30, drop_fraction=0.2, seed=7) as process:
        results = _upload(process, missions, options).results
    failed = {sid: r.reason for sid, r in results.items() if not r.ok}
    assert not failed
    assert all(r.verified for r in results.values())
    assert sum(r.re_requests + r.resends for r in results.values()) > 10


def test_one_silent_vehicle_fails_alone_within_the_retry_budget():
    missions = _missions(3)
    silent_id = 31  # the simulator has UAVs 1..30 only: 31 never answers
    missions[silent_id] = missions[1]
    options = UploadOptions()
    with running_simulator(30) as process:
        results = _upload(process, missions, options).results
    assert all(results[sid].ok for sid in UAV_IDS), {sid: results[sid].reason for sid in UAV_IDS}
    silent = results[silent_id]
    assert not silent.ok and silent.step == "upload" and "no answer to MISSION_COUNT" in silent.reason
    assert silent.duration_s <= options.silent_vehicle_budget_s + 0.5
    assert silent.duration_s >= options.timing.silent_vehicle_budget_s
