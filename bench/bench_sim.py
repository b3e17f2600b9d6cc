"""Benchmark of the SITL simulator: speedup reached with 31 aircraft and the telemetry rate sustained.

Runs `recovery sim` on a 30-UAV scenario (plus the mother: 31 aircraft) in a subprocess, as the service
would, with one pymavlink ground station listening on loopback, twice: flat out (--speedup 0) and at
the 50x target; then flat out on JSBSim (--dynamics jsbsim: 31 six-degree-of-freedom models at 120 Hz and
their autopilots), so the two real-time factors are measured in the same run. Prints the simulated/wall time
ratio the simulator reports, the same ratio seen on the wire (GLOBAL_POSITION_INT time_boot_ms against the wall
clock), and the telemetry messages per wall second received.
Usage: .venv/bin/python bench/bench_sim.py [--scenario FILE] [--wall-s 10] [--no-jsbsim]
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from links.mavlink_dialect import get_mavutil  # noqa: E402

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "examples" / "swarm30_straight.json"


def run_once(scenario: Path, speedup: float, wall_s: float, dynamics: str = "kinematic") -> dict[str, float]:
    command = [
        sys.executable,
        "-m",
        "gcs.cli",
        "sim",
        str(scenario),
        "--mavlink",
        "udpin:127.0.0.1:0",
        "--speedup",
        str(speedup),
        "--dynamics",
        dynamics,
    ]
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, text=True, start_new_session=True, cwd=Path(__file__).resolve().parents[1]
    )
    assert process.stdout is not None  # stdout=PIPE
    try:
        link = json.loads(process.stdout.readline())
        aircraft = len(link["system_ids"])
        connection = get_mavutil().mavlink_connection(
            f"udpout:127.0.0.1:{link['port']}", source_system=255, source_component=190
        )
        counts: collections.Counter[str] = collections.Counter()
        first_boot_ms: dict[int, tuple[float, int]] = {}
        last_boot_ms: dict[int, tuple[float, int]] = {}
        start = time.monotonic()
        last_beat = 0.0
        while time.monotonic() - start < wall_s:
            now = time.monotonic()
            if now - last_beat > 0.5:
                connection.mav.heartbeat_send(6, 8, 0, 0, 4)
                last_beat = now
            msg = connection.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            counts[msg.get_type()] += 1
            if msg.get_type() == "GLOBAL_POSITION_INT":
                entry = (time.monotonic(), msg.time_boot_ms)
                first_boot_ms.setdefault(msg.get_srcSystem(), entry)
                last_boot_ms[msg.get_srcSystem()] = entry
        measured_wall_s = time.monotonic() - start
        connection.close()
    finally:
        os.killpg(process.pid, signal.SIGINT)
        try:
            output, _ = process.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            output, _ = process.communicate()
    summary = json.loads(output.strip().splitlines()[-1])
    wire_ratios = [
        (last[1] - first_boot_ms[s][1]) / 1000 / (last[0] - first_boot_ms[s][0])
        for s, last in last_boot_ms.items()
        if last[0] > first_boot_ms[s][0]
    ]
    total = sum(counts.values())
    return {
        "aircraft": aircraft,
        "requested_speedup": speedup,
        "achieved_speedup": summary["achieved_speedup"],
        "wire_speedup": sum(wire_ratios) / len(wire_ratios) if wire_ratios else 0.0,
        "telemetry_msgs_per_wall_s": total / measured_wall_s,
        "position_msgs_per_aircraft_per_wall_s": counts["GLOBAL_POSITION_INT"] / measured_wall_s / aircraft,
        "heartbeats_per_aircraft_per_wall_s": counts["HEARTBEAT"] / measured_wall_s / aircraft,
        "malformed_seen_by_sim": summary["counters"]["garbage"] + summary["counters"]["bad_crc"],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO)
    parser.add_argument("--wall-s", type=float, default=10.0, help="wall seconds per run (default 10)")
    parser.add_argument("--no-jsbsim", action="store_true", help="skip the JSBSim run")
    args = parser.parse_args()
    print(f"scenario: {args.scenario.name}, {args.wall_s:.0f} wall s per run, cpu count {os.cpu_count()}")
    runs = [("kinematic", 0.0), ("kinematic", 50.0)] + ([] if args.no_jsbsim else [("jsbsim", 0.0)])
    for dynamics, speedup in runs:
        result = run_once(args.scenario, speedup, args.wall_s, dynamics)
        label = f"{dynamics} " + ("flat out" if speedup == 0 else f"{speedup:.0f}x target")
        print(
            f"{label:>22}: {result['aircraft']} aircraft, achieved speedup {result['achieved_speedup']:.1f}x "
            f"(on the wire {result['wire_speedup']:.1f}x), telemetry {result['telemetry_msgs_per_wall_s']:.0f} "
            f"msg/s ({result['position_msgs_per_aircraft_per_wall_s']:.1f} positions and "
            f"{result['heartbeats_per_aircraft_per_wall_s']:.1f} heartbeats per aircraft per s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
