"""Scaling benchmark: the whole `recovery plan` on seeded synthetic swarms of 30 to 1000 UAVs.

Each scenario comes from gcs.synthetic (a zig-zag route of lines and arcs, UAVs 20-150 km beside its first
70 %, random headings, the route 1.6 x N x tau x V_m long). Each plan runs as its own `recovery plan` process,
so the wall time includes start-up and the peak RSS is that process's alone (wait4). Printed per N: wall time,
peak RSS, J, the proven bound, the gap, recovered, status, the separation, and the planner's own memory
estimate (planner.limits) beside the measured peak.

The peer, in the same run: the paper's GA (`solver.method: ga`, Table 5 settings) on the same scenario, where
it finishes in reasonable time (N <= 100).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.scenario_io import to_problem  # noqa: E402
from gcs.synthetic import SyntheticSwarm, synthetic_scenario  # noqa: E402

SIZES = (30, 100, 200, 500, 1000)
PEER_MAX_UAVS = 100


@dataclass(frozen=True)
class Run:
    wall_s: float
    peak_rss_mb: float
    plan: dict[str, Any] | None  # the plan's JSON; None when `recovery plan` failed
    error: str


def run_plan(scenario_file: FilePath, plan_file: FilePath) -> Run:
    """`recovery plan` in a child process; its wall time and its own peak RSS."""
    started = time.perf_counter()
    child = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "plan", str(scenario_file), "-o", str(plan_file)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    _, status, usage = os.wait4(child.pid, 0)
    wall_s = time.perf_counter() - started
    stderr = child.stderr.read() if child.stderr else ""
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        return Run(wall_s, usage.ru_maxrss / 1024, None, stderr.strip().splitlines()[-1] if stderr else "")
    return Run(wall_s, usage.ru_maxrss / 1024, json.loads(plan_file.read_text()), "")


def describe(run: Run, uav_count: int) -> str:
    if run.plan is None:
        return f"failed: {run.error}"
    plan, solver = run.plan, run.plan["solver"]
    gap = solver["relative_gap"]
    separation = "safe" if plan["separation_ok"] else "NOT SAFE"
    closest = plan["min_separation_m"]
    return (
        f"{run.wall_s:7.1f} s {run.peak_rss_mb:7.0f} MB  J = {plan['objective']:.6f}  bound = "
        f"{solver['upper_bound']:.6f}  gap = {100 * gap:.3f} %  recovered {plan['recovered']}/{uav_count}  "
        f"{solver['status']} ({solver['method']}), {separation}"
        + (f", closest {closest:.0f} m" if closest is not None else "")
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"(s) whole `recovery plan` per synthetic swarm (gcs.synthetic, seed {args.seed}), one process each")
    with tempfile.TemporaryDirectory() as folder:
        for uav_count in args.sizes:
            scenario = synthetic_scenario(SyntheticSwarm(uav_count, args.seed))
            problem = to_problem(scenario)
            estimate = problem.work
            scenario_file = FilePath(folder) / f"swarm{uav_count}.json"
            scenario_file.write_text(scenario.model_dump_json())
            run = run_plan(scenario_file, FilePath(folder) / f"plan{uav_count}.json")
            print(
                f"  N = {uav_count:4d}, K = {estimate.route_samples:6d} samples, route "
                f"{estimate.route_duration_s * problem.parameters.mother_speed_m_s / 1000:6.0f} km, estimated "
                f"{estimate.memory_bytes / 2**20:5.0f} MB: {describe(run, uav_count)}"
            )
            if uav_count <= PEER_MAX_UAVS:
                peer = scenario.model_copy(update={"solver": scenario.solver.model_copy(update={"method": "ga"})})
                peer_file = FilePath(folder) / f"swarm{uav_count}_ga.json"
                peer_file.write_text(peer.model_dump_json())
                peer_run = run_plan(peer_file, FilePath(folder) / f"plan{uav_count}_ga.json")
                print(f"      peer, the paper's GA on the same swarm: {describe(peer_run, uav_count)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
