"""Upload time for 30 simulated UAVs over one loopback endpoint, without and with packet loss.

    .venv/bin/python bench/bench_upload.py [--uavs 30] [--loss 0.0 0.2] [--profile arc] [--seed 1]

Each UAV gets a recovery-like path (a Dubins turn, a long line, a homotopy-2 style full circle, a line),
encoded in the chosen profile; the upload includes read-back verification, set-current and AUTO.
Loss is the simulator's seeded shim, applied to every datagram in both directions.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from typing import Any

from links.connection import ConnectionSettings, MavlinkConnection
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import PROFILES, EncodingOptions, MissionProfile, encode_path
from links.mission_items import MissionItem
from links.mission_upload import UploadOptions, upload_missions
from planner.path import Path, Pose, Segment
from sim.config import SimConfig
from sim.lossy_link import LossSettings
from sim.scenario import parse_scenario
from sim.simulator import SimulatorProcess

ORIGIN = {"lat_deg": 47.4, "lon_deg": 8.5, "alt_m": 488.0}


def _scenario(uav_count: int) -> dict[str, Any]:
    uavs = [
        {"id": i + 1, "east_m": 5000.0 * (i % 6), "north_m": 5000.0 * (i // 6), "heading_deg": 45.0}
        for i in range(uav_count)
    ]
    route = {
        "start": {"east_m": -20000.0, "north_m": -10000.0, "heading_deg": 90.0},
        "segments": [{"kind": "line", "length_m": 80000.0}],
    }
    return {
        "uav": {"speed_m_s": 100.0, "turn_radius_m": 2000.0},
        "mother": {"speed_m_s": 150.0, "route": route},
        "recovery": {"service_time_s": 60.0},
        "uavs": uavs,
        "origin": ORIGIN,
    }


def _missions(uav_count: int, profile: str, frame: LocalFrame) -> dict[int, tuple[MissionItem, ...]]:
    missions = {}
    for index in range(uav_count):
        start = Pose(5000.0 * (index % 6), 5000.0 * (index // 6), math.radians(45.0))
        path = Path(
            start,
            (
                Segment.arc(2000.0, -1.2),
                Segment.line(30000.0),
                Segment.arc(2500.0, 2 * math.pi),
                Segment.line(20000.0),
                Segment.arc(2000.0, 0.8),
            ),
        )
        options = EncodingOptions(profile=MissionProfile(profile), speed_m_s=100.0)
        missions[index + 1] = encode_path(path, frame, options).items
    return missions


def run_once(uav_count: int, drop_fraction: float, profile: str, seed: int) -> dict[str, Any]:
    frame = LocalFrame(GeodeticPoint(**ORIGIN))
    missions = _missions(uav_count, profile, frame)
    config = SimConfig(
        parse_scenario(_scenario(uav_count)),
        link_urls=("udpin:127.0.0.1:0",),
        loss=LossSettings(drop_fraction=drop_fraction, seed=seed),
    )
    with SimulatorProcess(config) as process:
        port = process.addresses()[0].port
        with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{port}",))) as connection:
            heard = connection.wait_for_vehicles(missions, 10.0)
            started = time.monotonic()
            results = upload_missions(connection, missions, UploadOptions())
            elapsed_s = time.monotonic() - started
    durations = [r.duration_s for r in results.values()]
    return {
        "drop_fraction": drop_fraction,
        "vehicles": uav_count,
        "heard": len(heard),
        "items_per_mission": len(next(iter(missions.values()))),
        "ok": sum(r.ok for r in results.values()),
        "total_s": elapsed_s,
        "median_vehicle_s": statistics.median(durations),
        "max_vehicle_s": max(durations),
        "attempts_over_1": sum(r.attempts > 1 for r in results.values()),
        "retries": sum(r.resends + r.re_requests for r in results.values()),
        "failures": [r.reason for r in results.values() if not r.ok],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=30)
    parser.add_argument("--loss", type=float, nargs="+", default=[0.0, 0.2])
    parser.add_argument("--profile", choices=PROFILES, default="arc")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    print(
        f"{'loss':>5} {'uavs':>4} {'items':>5} {'ok':>3} {'total_s':>8} {'median_s':>8} {'max_s':>6} "
        f"{'retried':>7} {'retries':>7}"
    )
    for drop_fraction in args.loss:
        row = run_once(args.uavs, drop_fraction, args.profile, args.seed)
        print(
            f"{row['drop_fraction']:>5.2f} {row['vehicles']:>4} {row['items_per_mission']:>5} {row['ok']:>3} "
            f"{row['total_s']:>8.2f} {row['median_vehicle_s']:>8.2f} {row['max_vehicle_s']:>6.2f} "
            f"{row['attempts_over_1']:>7} {row['retries']:>7}",
            flush=True,
        )
        for reason in row["failures"]:
            print(f"      failed: {reason}", flush=True)


if __name__ == "__main__":
    main()
