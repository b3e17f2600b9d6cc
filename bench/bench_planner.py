"""Planner benchmarks: (a) time windows, (d) a whole plan. (b) the GA next to DEAP and (c) the exact
solver are in bench/bench_scheduling.py; `make bench` runs both.

(a) compares the vectorised windows with a plain per-pair Python loop over the same scalar Dubins
formulas and the same coverage rule, on the same 30 UAVs and a route of 3001 samples, in this run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path as FilePath

import numpy as np

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.path import Path, Pose, Segment  # noqa: E402
from planner.problem import RecoveryProblem, UavState  # noqa: E402
from planner.route import RouteSamples  # noqa: E402
from planner.windows import compute_windows  # noqa: E402

TWO_PI = 2.0 * math.pi
# (east_m, north_m, heading_rad): a pose as the scalar loop passes it.
ScalarPose = tuple[float, float, float]


def _scalar_mod(angle: float) -> float:
    wrapped = angle % TWO_PI
    return 0.0 if wrapped > TWO_PI - 1e-9 else wrapped


def scalar_dubins_words(start: ScalarPose, goal: ScalarPose, radius: float) -> list[tuple[float, float]]:
    """(length, straight length) per word: the same normalised formulas, one pair at a time."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dx, dy) / radius
    theta = math.atan2(dy, dx)
    a, b = start[2] - theta, goal[2] - theta
    sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    c_ab = math.cos(a - b)
    out = []
    p_sq = 2 + d * d - 2 * c_ab + 2 * d * (sa - sb)
    if p_sq > -1e-9:
        tmp = math.atan2(cb - ca, d + sa - sb)
        p = math.sqrt(max(p_sq, 0.0))
        out.append(((_scalar_mod(tmp - a) + p + _scalar_mod(b - tmp)) * radius, p * radius))
    p_sq = 2 + d * d - 2 * c_ab + 2 * d * (sb - sa)
    if p_sq > -1e-9:
        tmp = math.atan2(ca - cb, d - sa + sb)
        p = math.sqrt(max(p_sq, 0.0))
        out.append(((_scalar_mod(a - tmp) + p + _scalar_mod(tmp - b)) * radius, p * radius))
    p_sq = -2 + d * d + 2 * c_ab + 2 * d * (sa + sb)
    if p_sq > -1e-9:
        p = math.sqrt(max(p_sq, 0.0))
        tmp = math.atan2(-ca - cb, d + sa + sb) + math.atan2(2.0, p)
        out.append(((_scalar_mod(tmp - a) + p + _scalar_mod(tmp - b)) * radius, p * radius))
    p_sq = -2 + d * d + 2 * c_ab - 2 * d * (sa + sb)
    if p_sq > -1e-9:
        p = math.sqrt(max(p_sq, 0.0))
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out.append(((_scalar_mod(a - tmp) + p + _scalar_mod(b - tmp)) * radius, p * radius))
    for sign in (1.0, -1.0):  # RLR, LRL
        cos_p = (6 - d * d + 2 * c_ab + 2 * d * sign * (sa - sb)) / 8
        if abs(cos_p) <= 1 + 1e-12:
            p = _scalar_mod(TWO_PI - math.acos(min(1.0, max(-1.0, cos_p))))
            if sign > 0:
                t = _scalar_mod(a - math.atan2(ca - cb, d - sa + sb) + p / 2)
                q = _scalar_mod(a - b - t + p)
            else:
                t = _scalar_mod(-a + math.atan2(cb - ca, d + sa - sb) + p / 2)
                q = _scalar_mod(b - a - t + p)
            out.append(((t + p + q) * radius, 0.0))
    return out


def scalar_covered(extra: float, line: float, radius: float) -> bool:
    if extra < 0:
        return False
    bump_max = (math.pi / 2 - 1) * line if line >= 4 * radius else 4 * radius * math.asin(line / (4 * radius)) - line
    return extra <= bump_max or extra >= TWO_PI * radius or (line >= 4 * radius and extra >= (TWO_PI - 4) * radius)


def scalar_windows(problem: RecoveryProblem, samples: RouteSamples) -> np.ndarray:
    params = problem.parameters
    feasible = np.zeros((len(problem.uavs), len(samples)), dtype=bool)
    for i, uav in enumerate(problem.uavs):
        start = (uav.pose.east_m, uav.pose.north_m, uav.pose.heading_rad)
        for k in range(len(samples)):
            goal = (samples.east_m[k], samples.north_m[k], samples.heading_rad[k])
            available = params.uav_speed_m_s * samples.times_s[k]
            feasible[i, k] = any(
                scalar_covered(available - length, line, params.uav_turn_radius_m)
                for length, line in scalar_dubins_words(start, goal, params.uav_turn_radius_m)
            )
    return feasible


def table4_problem(uav_count: int) -> RecoveryProblem:
    tables = json.loads((ROOT / "tests/reference/paper_tables.json").read_text())
    rows = tables["table4_swarm"][:uav_count]
    uavs = tuple(
        UavState(
            row["id"], Pose(row["x_km"] * 1000, row["y_km"] * 1000, math.radians(row["heading_deg_ccw_from_east"]))
        )
        for row in rows
    )
    # 300 km route = 3001 samples at 100 m: lines and arcs across the 200 km x 200 km area.
    route = Path(
        Pose(0.0, 100000.0, 0.0), (Segment.line(100000.0), Segment.arc(10000.0, math.pi / 2), Segment.line(184292.0))
    )
    return RecoveryProblem(uavs, route)


def best_of(function: Callable[[], object], repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def bench_windows() -> None:
    problem = table4_problem(30)
    windows = compute_windows(problem)
    vectorised_s = best_of(lambda: compute_windows(problem), 20)
    start = time.perf_counter()
    scalar = scalar_windows(problem, windows.samples)
    scalar_s = time.perf_counter() - start
    agree = np.array_equal(scalar, windows.table.dense_mask())
    print(
        f"(a) windows, 30 UAVs x {len(windows.samples)} samples: "
        f"vectorised {vectorised_s * 1e3:.1f} ms (best of 20), "
        f"scalar per-pair loop {scalar_s * 1e3:.0f} ms, ratio {scalar_s / vectorised_s:.0f}x, "
        f"tables identical: {agree}"
    )


def bench_plan() -> None:
    from planner.solve import plan_recovery  # noqa: PLC0415 - only the plan bench needs the solvers

    for name in [f"swarm{n}_{route}" for n in (10, 20, 30) for route in ("straight", "maneuvering")]:
        example = ROOT / "examples" / f"{name}.json"
        if not example.exists():
            print(f"(d) {name}: example missing, skipped")
            continue
        from gcs.scenario_io import load_problem  # noqa: PLC0415

        _, problem = load_problem(example)
        # The default, then (at N = 30) the paper's GA alone, 3000 generations with the death penalty.
        for method in ("auto", "ga") if len(problem.uavs) == 30 else ("auto",):
            variant = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, method=method))
            start = time.perf_counter()
            plan = plan_recovery(variant)
            elapsed = time.perf_counter() - start
            no_window = sum(not uav.windows for uav in plan.uavs)
            print(
                f"(d) whole plan {name}, method {method}: {elapsed:.2f} s, no window {no_window}, recovered "
                f"{plan.recovered_count}/{len(problem.uavs)}, J*100 = {plan.objective * 100:.2f}, solver "
                f"{plan.solver.method} ({plan.solver.status}, {plan.solver.generations_run} generations), "
                f"min separation {plan.min_separation_m:.0f} m"
            )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--skip-plan", action="store_true")
    args = parser.parse_args()
    bench_windows()
    if not args.skip_plan:
        bench_plan()
    return 0


if __name__ == "__main__":
    sys.exit(main())
