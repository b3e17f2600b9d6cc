import itertools
import math
from pathlib import Path as FilePath

import numpy as np
import pytest

from gcs.scenario_io import load_problem
from planner.ga import GaSettings, run_ga
from planner.rendezvous import VARIANTS, RendezvousPlanner
from planner.schedule import evaluate_sequence
from planner.separation import closest_approach, holding_course, time_grid, track_along_path
from planner.windows import compute_windows

EXAMPLE = FilePath(__file__).parents[2] / "examples" / "swarm30_maneuvering.json"


def brute_force_min_separation(problem, schedule, paths) -> float:
    """Every pair with a recovered UAV, sampled every 0.1 s (and at each recovery instant): no screening,
    no caches, and a grid ten times finer than the planner's."""
    speed = problem.parameters.uav_speed_m_s
    recovery_times = schedule.recovery_time_s[np.isfinite(schedule.recovery_time_s)]
    grid = time_grid(float(recovery_times.max()) + 1.0, 0.1, including_s=recovery_times)
    tracks = []
    for index, uav in enumerate(problem.uavs):
        if schedule.recovered[index]:
            tracks.append(track_along_path(uav.uav_id, paths[index].path, speed, schedule.recovery_time_s[index], grid))
        else:
            tracks.append(holding_course(uav.uav_id, uav.pose, speed, grid))
    distances = [closest_approach(tracks[i], tracks[j], grid).distance_m
                 for i, j in itertools.combinations(range(len(tracks)), 2)
                 if schedule.recovered[i] or schedule.recovered[j]]
    return min(distances, default=math.inf)


@pytest.mark.slow
def test_deconflicted_paths_are_safe_by_brute_force_and_keep_their_schedule():
    _, problem = load_problem(EXAMPLE)
    windows = compute_windows(problem)
    tau = problem.parameters.service_time_s
    result = run_ga(windows.table, tau, settings=GaSettings(generations=200), rng=3)
    planner = RendezvousPlanner(problem, windows.samples)
    safe = unsafe = resolved = 0
    for row in result.final_population[:12]:
        schedule = evaluate_sequence(windows.table, row, tau)
        planned = planner.plan(schedule.recovery_sample_index)
        brute = brute_force_min_separation(problem, schedule, planned.paths)
        if planned.separation.is_safe:
            safe += 1
            # Linear motion between 1 s samples on 2 km turns is within a metre of the 0.1 s reference.
            assert planned.separation.min_distance_m == pytest.approx(brute, abs=1.0)
            assert brute >= problem.parameters.safe_separation_m - 1.0
            resolved += any(shaped.variant != VARIANTS[0] for shaped in planned.paths.values())
        else:
            unsafe += 1
            assert brute < problem.parameters.safe_separation_m
        # Whatever the variant, each path still has its schedule's length and end.
        for index, shaped in planned.paths.items():
            assert shaped.path.length_m == pytest.approx(problem.parameters.uav_speed_m_s
                                                         * schedule.recovery_time_s[index], abs=1e-3)
            goal = windows.samples.pose(int(schedule.recovery_sample_index[index]))
            assert shaped.path.end.distance_to_m(goal) < 1e-3
    assert safe > 0
    # Some of these schedules were only made safe by moving a bump or loop (a non-default variant).
    assert resolved > 0
