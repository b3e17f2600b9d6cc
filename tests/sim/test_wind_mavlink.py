"""Wind on the wire: what the simulator reports over MAVLink (to a pymavlink ground station) is what it flies.

UAV 1 starts at the origin heading north at 20 m/s airspeed and, without a mission, holds its heading; a 5 m/s wind
from the west drifts it east. GLOBAL_POSITION_INT: vx (north) 20 m/s and vy (east) 5 m/s, the ground velocity; hdg
0, the heading; the position drifts east at 5 m/s. VFR_HUD: airspeed 20, groundspeed sqrt(20^2 + 5^2), heading 0.
"""

from __future__ import annotations

import math

import pytest

from tests.sim.helpers import local_position, scenario_document

pytestmark = pytest.mark.sitl


@pytest.mark.timeout(30)
def test_global_position_and_vfr_hud_report_ground_velocity_airspeed_and_ground_speed(start_sim):
    document = scenario_document()
    document["wind"] = {"speed_m_s": 5.0, "from_deg": 270.0}
    sim = start_sim(document, speedup=10.0)
    gcs = start_sim.gcs(sim.port_of(1))
    first = gcs.wait("GLOBAL_POSITION_INT", src=1, timeout_s=5.0)
    assert first is not None
    later = gcs.wait(
        "GLOBAL_POSITION_INT", src=1, timeout_s=5.0, condition=lambda m: m.time_boot_ms > first.time_boot_ms + 10_000
    )
    assert later is not None
    assert (later.vx, later.vy, later.hdg) == (2000, 500, 0)
    elapsed_s = (later.time_boot_ms - first.time_boot_ms) / 1000.0
    start, end = local_position(first.lat / 1e7, first.lon / 1e7), local_position(later.lat / 1e7, later.lon / 1e7)
    assert (end.east_m - start.east_m) / elapsed_s == pytest.approx(5.0, abs=0.05)  # degE7 is about 1 cm
    assert (end.north_m - start.north_m) / elapsed_s == pytest.approx(20.0, abs=0.05)
    hud = gcs.wait("VFR_HUD", src=1, timeout_s=5.0)
    assert hud is not None
    assert hud.airspeed == pytest.approx(20.0) and hud.groundspeed == pytest.approx(math.hypot(20.0, 5.0))
    assert hud.heading == 0
    attitude = gcs.wait("ATTITUDE", src=1, timeout_s=5.0)
    assert attitude is not None and attitude.yaw == pytest.approx(0.0, abs=1e-6)  # the nose, not the course
