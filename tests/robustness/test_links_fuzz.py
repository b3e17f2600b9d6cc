"""Issue 9, "Must show": 10^4 mutated MAVLink frames against the service's link (gcs VehicleLink, as the
service opens it, with RECOVERY_UAV_SYSTEM_IDS set), interleaved with the simulator's real traffic.

Shows: no crash (the reader thread lives and logs no failure), no phantom vehicle, the real UAVs' telemetry
never taken over by a spoofed frame and still right afterwards, and a mission transfer still works.
"""

import logging
import socket
import threading
import time
from collections import Counter

import numpy as np
import pytest

from gcs.services.fleet_link import VehicleLink
from links.mission_upload import UploadOptions
from tests.robustness.links_helpers import FRAME, MUTATIONS, missions_for, mutated_frame, service_settings, simulator

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(120)]

FRAME_COUNT = 10_000
ALLOWED_UAVS = (1, 2, 3)
MOTHER = 250
FLOWN = [1, 2, 3, 4]  # the simulator also flies 4, which is not a configured UAV
# Ids the fuzzer claims: the real vehicles' (from the wrong address), and ones the link must not admit.
SPOOFED_IDS = (*ALLOWED_UAVS, MOTHER)
FOREIGN_IDS = (4, 77, 0, 255, 254, 100)
BURST = 100  # frames sent back to back, then a short pause: the simulator's traffic interleaves
# Telemetry is "right" when it is where the simulator says the aircraft is: one GLOBAL_POSITION_INT period
# at 100 m/s is some tens of metres; a frame from the fuzzer would put it anywhere on Earth.
POSITION_TOLERANCE_M = 250.0


def _position_error_m(view, snapshot) -> float:
    east_m, north_m, _ = FRAME.to_local(view.lat_deg, view.lon_deg)
    return float(np.hypot(east_m - snapshot.state.east_m, north_m - snapshot.state.north_m))


def test_ten_thousand_mutated_frames_leave_the_service_link_intact(caplog):
    caplog.set_level(logging.WARNING, logger="links")
    rng = np.random.default_rng(9)
    kinds = [MUTATIONS[i % len(MUTATIONS)] for i in range(FRAME_COUNT)]
    frames = [mutated_frame(rng, kind, SPOOFED_IDS, FOREIGN_IDS) for kind in kinds]
    with simulator(FLOWN) as process:
        link = VehicleLink(
            service_settings(
                mavlink_urls=f"udpout:127.0.0.1:{process.addresses()[0].port}",
                uav_system_ids=",".join(map(str, ALLOWED_UAVS)),
            )
        ).open()
        try:
            connection = link.require_connection()
            assert set(connection.wait_for_vehicles([*ALLOWED_UAVS, MOTHER], 10.0)) == {*ALLOWED_UAVS, MOTHER}
            before = connection.statistics()[0]
            target = connection.local_addresses()[0]
            seen_ids: set[int] = set()
            worst_error_m = 0.0
            started = time.monotonic()
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fuzzer:
                fuzzer.bind(("127.0.0.1", 0))
                for index, frame in enumerate(frames):
                    fuzzer.sendto(frame, target)
                    if index % BURST == BURST - 1:
                        time.sleep(0.005)
                        views = link.vehicles()
                        seen_ids.update(views)
                        for sid in ALLOWED_UAVS:
                            worst_error_m = max(worst_error_m, _position_error_m(views[sid], process.snapshot(sid)))
            fuzz_s = time.monotonic() - started
            time.sleep(1.0)  # a second of real traffic after the last frame: telemetry must be current again
            after = connection.statistics()[0]
            views = link.vehicles()
            seen_ids.update(views)
            errors_after_m = {sid: _position_error_m(views[sid], process.snapshot(sid)) for sid in ALLOWED_UAVS}
            readers_alive = [t.is_alive() for t in threading.enumerate() if t.name.startswith("mavlink-read")]
            # Mission transfers still reach the real vehicles: their addresses were not moved.
            outcomes = link.upload(missions_for(ALLOWED_UAVS, seed=9), UploadOptions(start_item=0))
        finally:
            link.close()

    print(
        f"\nfuzz: {FRAME_COUNT} frames in {fuzz_s:.1f} s, {Counter(kinds).most_common(3)}..., "
        f"received {after.datagrams - before.datagrams} datagrams; dropped: bad data "
        f"{after.bad_data - before.bad_data}, foreign id {after.foreign_system - before.foreign_system}, "
        f"address conflicts {after.address_conflicts - before.address_conflicts}; "
        f"worst position error during {worst_error_m:.0f} m, after {max(errors_after_m.values()):.0f} m"
    )
    # 0 crashes: the reader thread lives and nothing failed inside the link.
    assert readers_alive == [True]
    failures = [r.getMessage() for r in caplog.records if "failed" in r.getMessage()]
    assert not failures
    # The frames arrived (loopback UDP may drop a few under load, not many) and each kind was refused.
    assert after.datagrams - before.datagrams >= 0.9 * FRAME_COUNT
    assert after.bad_data - before.bad_data > 3000  # bit flips, truncation, CRC, length, garbage
    assert after.foreign_system - before.foreign_system > 1000  # ids 4, 77, 0, 254, 100 (255 is ours)
    assert after.address_conflicts - before.address_conflicts > 500  # valid frames with the real ids
    # No phantom vehicle, ever.
    assert seen_ids == {*ALLOWED_UAVS, MOTHER}
    # Telemetry right throughout and afterwards.
    assert worst_error_m < POSITION_TOLERANCE_M
    assert max(errors_after_m.values()) < POSITION_TOLERANCE_M
    assert all(not views[sid].stale and views[sid].age_s < 1.0 for sid in (*ALLOWED_UAVS, MOTHER))
    assert all(outcomes[sid].ok and outcomes[sid].verified for sid in ALLOWED_UAVS), {
        sid: o.reason for sid, o in outcomes.items()
    }
