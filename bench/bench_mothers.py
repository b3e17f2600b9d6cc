"""Several mothers: do two (or three) mothers pay off, and does a 1000-UAV swarm with three plan in time and memory?

Each scenario comes from gcs.synthetic (a zig-zag route of lines and arcs 1.6 x N x tau x V_m long, UAVs 20-150
km beside its first 70 %, random headings, at least 2 km apart). Mother k of M flies the same corridor from
k/M of the way along that 70 % (planner.route.route_ahead): a second aircraft already further along. Every
mother has the paper's speed and service time.

Per scenario, in its own process (so that the peak RSS, from wait4, is that plan's alone): planner.fleet_solve's
plan of all the mothers together, then the peer, in the same process and run, each mother planning the swarm
alone (planner.solve.plan_recovery). Printed side by side: recovered, t_N, J, status, gap, separation, wall time;
and whether together they recover more UAVs than the better of them alone, or as many sooner.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path as FilePath
from typing import Any

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.scenario_io import to_problem  # noqa: E402
from gcs.synthetic import SyntheticSwarm, synthetic_scenario  # noqa: E402
from planner.fleet_problem import FleetProblem, Mother  # noqa: E402
from planner.fleet_solve import plan_fleet  # noqa: E402
from planner.route import route_ahead  # noqa: E402
from planner.solve import plan_recovery  # noqa: E402

# (UAVs, mothers, seed); the peer (each mother alone) is planned for every row.
CASES = ((60, 2, 0), (60, 2, 1), (200, 2, 0), (200, 2, 1), (1000, 3, 0))
TARGET_1000 = (60.0, 2048.0)  # s, MB


def fleet_problem(uav_count: int, mother_count: int, seed: int) -> FleetProblem:
    single = to_problem(synthetic_scenario(SyntheticSwarm(uav_count, seed)))
    route = single.mother_route
    mothers = tuple(
        Mother(101 + k, route if k == 0 else route_ahead(route, 0.7 * route.length_m * k / mother_count))
        for k in range(mother_count)
    )
    return FleetProblem(single.uavs, mothers, single.parameters, single.solver, single.limits)


def run_one(uav_count: int, mother_count: int, seed: int) -> dict[str, Any]:
    """In the child: the fleet plan (its wall time and the peak RSS so far), then each mother alone."""
    problem = fleet_problem(uav_count, mother_count, seed)
    started = time.perf_counter()
    plan = plan_fleet(problem)
    wall_s = time.perf_counter() - started
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    alone = []
    for index in range(mother_count):
        started = time.perf_counter()
        single = plan_recovery(problem.mother_problem(index))
        alone.append(
            {
                "system_id": problem.mothers[index].system_id,
                "recovered": single.recovered_count,
                "completion_s": single.completion_time_s,
                "objective": single.objective,
                "status": single.solver.status.value,
                "separation_ok": single.separation_ok,
                "wall_s": time.perf_counter() - started,
            }
        )
    return {
        "wall_s": wall_s,
        "peak_mb": peak_mb,
        "samples": problem.work.route_samples,
        "recovered": plan.recovered_count,
        "completion_s": plan.completion_time_s,
        "objective": plan.objective,
        "upper_bound": plan.solver.upper_bound,
        "relative_gap": plan.solver.relative_gap,
        "status": plan.solver.status.value,
        "method": plan.solver.method,
        "separation_ok": plan.separation_ok,
        "min_separation_m": plan.min_separation_m,
        "min_mother_separation_m": plan.min_mother_separation_m,
        "route_warnings": len(plan.route_warnings),
        "per_mother": [(m.recovered_count, m.completion_time_s) for m in plan.mothers],
        "alone": alone,
    }


def spawn(uav_count: int, mother_count: int, seed: int) -> tuple[dict[str, Any] | None, float, str]:
    """run_one in a child process: its result, its own peak RSS (wait4), and its error if it failed."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        child = subprocess.Popen(
            [sys.executable, __file__, "--one", str(uav_count), str(mother_count), str(seed)],
            cwd=ROOT,
            stdout=out,
            stderr=err,
            text=True,
        )
        _, status, usage = os.wait4(child.pid, 0)
        child.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    rss_mb = usage.ru_maxrss / 1024
    if child.returncode != 0:
        return None, rss_mb, (stderr.strip().splitlines() or ["failed"])[-1]
    return json.loads(stdout.strip().splitlines()[-1]), rss_mb, ""


def verdict(result: dict[str, Any]) -> str:
    best = max(result["alone"], key=lambda a: (a["recovered"], -a["completion_s"]))
    if result["recovered"] > best["recovered"]:
        return f"pays off: {result['recovered']} recovered against {best['recovered']} by the better alone"
    if result["recovered"] == best["recovered"] and result["completion_s"] < best["completion_s"]:
        saved = 100 * (1 - result["completion_s"] / best["completion_s"])
        return (
            f"pays off: the same {result['recovered']} recovered by {result['completion_s']:.0f} s against "
            f"{best['completion_s']:.0f} s by the better alone ({saved:.0f} % sooner)"
        )
    return "does NOT pay off"


def describe(uav_count: int, mother_count: int, seed: int, result: dict[str, Any]) -> str:
    gap = result["relative_gap"]
    lines = [
        f"N = {uav_count}, M = {mother_count}, seed {seed} ({result['samples']} route samples in all)",
        (
            f"  together: {result['wall_s']:6.1f} s {result['peak_mb']:6.0f} MB  recovered {result['recovered']:4d}"
            f"/{uav_count}  t_N = {result['completion_s']:7.0f} s  J = {result['objective']:.5f}  bound = "
            f"{result['upper_bound']:.5f}  gap = {100 * (gap or 0.0):.3f} %  {result['status']} ({result['method']}), "
            f"{'safe' if result['separation_ok'] else 'NOT SAFE'}, closest UAVs {result['min_separation_m']:.0f} m, "
            f"closest to another mother {result['min_mother_separation_m']:.0f} m, route warnings "
            f"{result['route_warnings']}"
        ),
        "            per mother: "
        + ", ".join(f"{count} by {completion:.0f} s" for count, completion in result["per_mother"]),
    ]
    for alone in result["alone"]:
        lines.append(
            f"  mother {alone['system_id']} alone: {alone['wall_s']:5.1f} s  recovered {alone['recovered']:4d}/"
            f"{uav_count}  t_N = {alone['completion_s']:7.0f} s  J = {alone['objective']:.5f}  {alone['status']}, "
            f"{'safe' if alone['separation_ok'] else 'NOT SAFE'}"
        )
    lines.append(f"  -> {verdict(result)}")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--one", type=int, nargs=3, metavar=("N", "M", "SEED"), help=argparse.SUPPRESS)
    parser.add_argument("--cases", type=str, nargs="+", help="N,M,SEED triples (default: the standard set)")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(*args.one)))
        return 0
    cases = [tuple(int(x) for x in case.split(",")) for case in args.cases] if args.cases else CASES
    failed = False
    for uav_count, mother_count, seed in cases:
        result, rss_mb, error = spawn(uav_count, mother_count, seed)
        if result is None:
            print(f"N = {uav_count}, M = {mother_count}, seed {seed}: failed: {error}")
            failed = True
            continue
        print(describe(uav_count, mother_count, seed, result))
        print(f"  child process peak RSS (all plans): {rss_mb:.0f} MB")
        if uav_count == 1000:
            within = result["wall_s"] <= TARGET_1000[0] and result["peak_mb"] <= TARGET_1000[1]
            print(
                f"  target {TARGET_1000[0]:.0f} s and {TARGET_1000[1]:.0f} MB for the fleet plan: "
                + ("met" if within else "MISSED")
            )
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
