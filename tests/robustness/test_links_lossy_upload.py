"""Issue 9, item 1: lossy uploads must work through real retries, not because two MISSION_CURRENTs in a row
happened to be lost. 30 simulated UAVs behind one endpoint, 25 % of datagrams dropped each way (seeded),
with the default timing the service uses.

What can still fail by chance: a vehicle none of whose six MISSION_COUNTs arrives (0.25^6 = 2.4e-4) fails
as a silent one would, since that is what it looks like; over 30 vehicles that is about 0.7 % of runs.
"""

import time

import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.mission_upload import UploadOptions, upload_missions
from tests.robustness.links_helpers import missions_for, simulator

pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(240)]

UAV_IDS = list(range(1, 31))


def test_an_upload_at_25_percent_loss_verifies_30_of_30_through_real_retries():
    missions = missions_for(UAV_IDS, seed=11)
    with simulator(UAV_IDS, drop_fraction=0.25, seed=25) as process:
        port = process.addresses()[0].port
        with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{port}",))) as connection:
            heard = connection.wait_for_vehicles(UAV_IDS, 20.0)
            assert set(heard) == set(UAV_IDS)
            started = time.monotonic()
            results = upload_missions(connection, missions, UploadOptions())
            elapsed_s = time.monotonic() - started
    failed = {sid: r.reason for sid, r in results.items() if not (r.ok and r.verified and r.started)}
    assert not failed
    # Read-back compared every item of every mission: what the vehicles hold is what was sent.
    assert all(r.items == len(missions[sid]) for sid, r in results.items())
    # The loss was real and was overcome by retries on both sides: our own resends after a deadline passed,
    # and the vehicles' re-requests of items lost on the way.
    resends = sum(r.resends for r in results.values())
    re_requests = sum(r.re_requests for r in results.values())
    assert resends >= 5 and re_requests >= 30, (resends, re_requests)
    print(
        f"\n25 % loss: 30/30 verified and started, {elapsed_s:.1f} s in all, "
        f"{resends} resends, {re_requests} re-requests, "
        f"{sum(r.attempts > 1 for r in results.values())} needed a second attempt"
    )
