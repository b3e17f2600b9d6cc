import itertools
import math
import tracemalloc
from pathlib import Path as FilePath

import numpy as np
import pytest

from gcs.scenario_io import load_problem, to_problem
from gcs.synthetic import SyntheticSwarm, synthetic_scenario
from planner import rendezvous
from planner.ga import GaSettings, run_ga
from planner.local_search import earliest_window_order
from planner.rendezvous import VARIANTS, RendezvousPlanner
from planner.schedule import ScheduleRules
from planner.separation import BoxIndex, closest_approach, holding_course, time_grid, track_along_path
from planner.windows import compute_windows
from tests.planner.separation_reference import all_pairs, pair_grid_closest, planned_flights

EXAMPLE = FilePath(__file__).parents[2] / "examples" / "swarm30_maneuvering.json"


def brute_force_min_separation(problem, schedule, paths, every_pair: bool = False) -> float:
    """Every pair with a recovered UAV (every pair at all with every_pair), sampled every 0.1 s (and at
    each recovery instant): no screening, no caches, and a grid five times finer than the planner's."""
    speed = problem.parameters.uav_speed_m_s
    recovery_times = schedule.recovery_time_s[np.isfinite(schedule.recovery_time_s)]
    grid = time_grid(float(recovery_times.max()) + 1.0, 0.1, including_s=recovery_times)
    tracks = []
    for index, uav in enumerate(problem.uavs):
        if schedule.recovered[index]:
            tracks.append(track_along_path(uav.uav_id, paths[index].path, speed, schedule.recovery_time_s[index], grid))
        else:
            tracks.append(holding_course(uav.uav_id, uav.pose, speed, grid))
    distances = [
        closest_approach(tracks[i], tracks[j], grid).distance_m
        for i, j in itertools.combinations(range(len(tracks)), 2)
        if every_pair or schedule.recovered[i] or schedule.recovered[j]
    ]
    return min(distances, default=math.inf)


@pytest.mark.slow
def test_deconflicted_paths_are_safe_by_brute_force_and_keep_their_schedule():
    _, problem = load_problem(EXAMPLE)
    windows = compute_windows(problem)
    tau = problem.parameters.service_time_s
    result = run_ga(ScheduleRules(windows.table, tau), settings=GaSettings(generations=200), rng=3)
    planner = RendezvousPlanner(problem, windows.samples)
    safe = unsafe = resolved = 0
    for row in result.final_population[:12]:
        schedule = ScheduleRules(windows.table, tau).evaluate(row)
        planned = planner.plan(schedule.recovery_sample_index)
        brute = brute_force_min_separation(problem, schedule, planned.paths)
        # Linear motion between 0.5 s samples on 2 km turns is within a metre of the 0.1 s reference.
        assert planned.separation.min_distance_m == pytest.approx(brute, abs=1.0)
        # The horizon of this reference ends a second after the last recovery: the holding UAVs fly on.
        overall = brute_force_min_separation(problem, schedule, planned.paths, every_pair=True)
        assert planned.overall_min_distance_m <= overall + 1.0
        if planned.separation.is_safe:
            safe += 1
            assert brute >= problem.parameters.safe_separation_m - 1.0
            resolved += any(shaped.variant != VARIANTS[0] for shaped in planned.paths.values())
        else:
            unsafe += 1
            assert brute < problem.parameters.safe_separation_m
        # Whatever the variant, each path still has its schedule's length and end.
        for index, shaped in planned.paths.items():
            assert shaped.path.length_m == pytest.approx(
                problem.parameters.uav_speed_m_s * schedule.recovery_time_s[index], abs=1e-3
            )
            goal = windows.samples.pose(int(schedule.recovery_sample_index[index]))
            assert shaped.path.end.distance_to_m(goal) < 1e-3
    # With the construction options and tighter loops among the variants, all twelve are made safe (with
    # the six side and position variants alone, some were not); the unsafe branch is exercised by the
    # straight-route schedules below.
    assert safe == 12 and unsafe == 0
    # Some of these schedules were only made safe by moving a bump or loop (a non-default variant).
    assert resolved > 0


def _ga_schedules(name: str, wanted) -> tuple:
    """The first schedules of a GA population on an example, then of seeded random orders, that pass each
    test in wanted (a function of the schedule and its plan), in that order."""
    _, problem = load_problem(EXAMPLE.with_name(f"{name}.json"))
    windows = compute_windows(problem)
    tau = problem.parameters.service_time_s
    result = run_ga(ScheduleRules(windows.table, tau), settings=GaSettings(generations=200), rng=3)
    planner = RendezvousPlanner(problem, windows.samples)
    chosen = [None] * len(wanted)
    rng = np.random.default_rng(0)
    random_orders = [rng.permutation(len(problem.uavs)) for _ in range(600)]
    for row in [*result.final_population, *random_orders]:
        schedule = ScheduleRules(windows.table, tau).evaluate(row)
        planned = planner.plan(schedule.recovery_sample_index)
        for k, test in enumerate(wanted):
            if chosen[k] is None and test(problem, schedule, planned):
                chosen[k] = schedule.recovery_sample_index
        if all(c is not None for c in chosen):
            break
    assert all(c is not None for c in chosen)
    return problem, windows.samples, chosen


def _moved(planned) -> int:
    return sum(shaped.variant != VARIANTS[0] for shaped in planned.paths.values())


def _closest_pair_unrecovered(problem, schedule, planned) -> bool:
    i, j = _uav_pair(problem, planned.overall_closest)
    return not (schedule.recovered[i] or schedule.recovered[j])


@pytest.fixture(scope="module")
def example_schedules():
    """Schedules that exercise the planner: on the straight route (ten UAVs without a window hold their
    course) one made safe by moving UAVs whose closest pair is two unrecovered UAVs; on the manoeuvring
    route an unsafe one (3 random orders in 600 are, with every variant tried) and a safe one that needs five
    variant moves (last)."""
    straight = _ga_schedules(
        "swarm30_straight",
        [lambda problem, s, p: p.separation.is_safe and _moved(p) > 0 and _closest_pair_unrecovered(problem, s, p)],
    )
    maneuvering = _ga_schedules(
        "swarm30_maneuvering",
        [lambda problem, s, p: not p.separation.is_safe, lambda problem, s, p: p.separation.is_safe and _moved(p) >= 5],
    )
    return [(straight[0], straight[1], straight[2][0])] + [
        (maneuvering[0], maneuvering[1], schedule) for schedule in maneuvering[2]
    ]


def _uav_pair(problem, approach) -> tuple[int, int]:
    index = {uav.uav_id: i for i, uav in enumerate(problem.uavs)}
    return index[approach.uav_a], index[approach.uav_b]


def test_plans_agree_with_an_all_pairs_brute_force_on_the_planners_own_grid(example_schedules):
    for problem, samples, recovery_sample in example_schedules:
        safe_m = problem.parameters.safe_separation_m
        planned = RendezvousPlanner(problem, samples).plan(recovery_sample)
        flights = planned_flights(problem, samples, recovery_sample, planned.paths)
        recovered = recovery_sample >= 0
        relevant = all_pairs(flights, eligible=recovered)
        everyone = all_pairs(flights)
        conflicts = {_uav_pair(problem, c): c.distance_m for c in planned.separation.conflicts}
        assert conflicts.keys() == {pair for pair, d in relevant.items() if d < safe_m}
        assert all(conflicts[pair] == pytest.approx(relevant[pair], abs=1e-6) for pair in conflicts)
        assert planned.separation.min_distance_m == pytest.approx(min(relevant.values()), abs=1e-6)
        assert planned.overall_min_distance_m == pytest.approx(min(everyone.values()), abs=1e-6)
        closest = planned.overall_closest
        assert everyone[_uav_pair(problem, closest)] == pytest.approx(closest.distance_m, abs=1e-6)
        assert planned.separation.is_safe == (not conflicts)


def _outcome(planner, recovery_sample):
    planned = planner.plan(recovery_sample)
    return (
        {i: s.variant for i, s in planned.paths.items()},
        planned.separation.conflicts,
        planned.separation.min_distance_m,
        planned.overall_closest,
    )


def test_incremental_index_and_small_caches_change_no_decision(example_schedules, monkeypatch):
    for problem, samples, recovery_sample in example_schedules:
        reference = RendezvousPlanner(problem, samples)
        expected = _outcome(reference, recovery_sample)
        # Asked again, from the caches: the same answer.
        assert _outcome(reference, recovery_sample) == expected
        # Rebuilding the index after every move, and caches that evict all the time: the same answer too.
        with monkeypatch.context() as patch:
            patch.setattr(rendezvous, "MAX_MOVED_BESIDE_INDEX", 1)
            patch.setattr(rendezvous, "MIN_CACHED_KEYS", 8)
            patch.setattr(rendezvous, "CACHED_KEYS_PER_UAV", 0)
            patch.setattr(rendezvous, "CACHED_PAIRS", 4)
            small = RendezvousPlanner(problem, samples)
            assert _outcome(small, recovery_sample) == expected
            assert _outcome(small, recovery_sample) == expected
            assert len(small._tracks) <= 8 and len(small._approaches) <= 4


def test_a_moved_uav_is_seen_by_every_other_as_it_flies_now(example_schedules):
    # White box: the schedule's index plus the moved UAVs beside it find what a fresh index of the
    # current paths finds, through moves past the rebuild threshold.
    problem, samples, recovery_sample = example_schedules[-1]
    planner = RendezvousPlanner(problem, samples)
    recovered = np.flatnonzero(recovery_sample >= 0)
    schedule = planner._schedule({i: (i, int(recovery_sample[i]), 0) for i in range(len(problem.uavs))})
    rng = np.random.default_rng(5)
    safe_m = problem.parameters.safe_separation_m
    for step in range(rendezvous.MAX_MOVED_BESIDE_INDEX + 8):
        uav = int(rng.choice(recovered))
        existing = [v for v in range(len(VARIANTS)) if planner.variant_exists((uav, int(recovery_sample[uav]), v))]
        key = (uav, int(recovery_sample[uav]), int(rng.choice(existing)))
        schedule.move(uav, key, planner._track(key))
        fresh = BoxIndex(schedule.boxes, safe_m)
        for other in rng.choice(len(problem.uavs), 6, replace=False):
            ignore = np.zeros(len(problem.uavs), dtype=bool)
            ignore[other] = True
            expected = sorted(zip(*(x.tolist() for x in fresh.against(schedule.boxes[other], ignore)), strict=True))
            found = sorted(zip(*(x.tolist() for x in schedule.near(int(other), schedule.boxes[other])), strict=True))
            assert found == expected, step


def test_is_safe_is_the_plans_verdict(example_schedules):
    problem, samples, _ = example_schedules[1]
    planner = RendezvousPlanner(problem, samples)
    safe, unsafe = example_schedules[2][2], example_schedules[1][2]
    assert planner.is_safe(safe) and not planner.is_safe(unsafe)
    quick = planner.plan(unsafe, report=False)
    assert math.isnan(quick.separation.min_distance_m) and quick.separation.conflicts


def test_a_lone_uav_has_no_separation_to_keep():
    _, problem = load_problem(EXAMPLE)
    problem = type(problem)(problem.uavs[:1], problem.mother_route, problem.parameters, problem.solver)
    windows = compute_windows(problem)
    schedule = ScheduleRules(windows.table, problem.parameters.service_time_s).evaluate((0,))
    planned = RendezvousPlanner(problem, windows.samples).plan(schedule.recovery_sample_index)
    assert planned.separation.is_safe and planned.separation.min_distance_m == math.inf
    assert planned.overall_min_distance_m == math.inf and planned.overall_closest is None


def earliest_window_schedule(uav_count: int, seed: int = 0):
    problem = to_problem(synthetic_scenario(SyntheticSwarm(uav_count, seed)))
    windows = compute_windows(problem)
    rules = ScheduleRules(windows.table, problem.parameters.service_time_s)
    outcome = rules.evaluate(earliest_window_order(windows.table))
    return problem, windows.samples, outcome.recovery_sample_index


@pytest.mark.slow
def test_two_hundred_uavs_plan_in_modest_memory():
    # The all-pairs check this replaced held arrays of 614 MB each here (pairs x 5 s samples over 19 000 s)
    # and died at 16 GB.
    problem, samples, recovery_sample = earliest_window_schedule(200)
    assert samples.times_s[-1] > 15000.0
    planner = RendezvousPlanner(problem, samples)
    tracemalloc.start()
    try:
        planned = planner.plan(recovery_sample)
        peak_bytes = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak_bytes < 1.5e9
    assert len(planned.paths) == int(np.count_nonzero(recovery_sample >= 0))
    # What it reports is what the flights do.
    flights = planned_flights(problem, samples, recovery_sample, planned.paths)
    for conflict in planned.separation.conflicts:
        i, j = _uav_pair(problem, conflict)
        assert pair_grid_closest(flights[i], flights[j])[0] == pytest.approx(conflict.distance_m, abs=1e-6)
    i, j = _uav_pair(problem, planned.overall_closest)
    assert pair_grid_closest(flights[i], flights[j])[0] == pytest.approx(planned.overall_min_distance_m, abs=1e-6)
    assert planned.overall_min_distance_m <= planned.separation.min_distance_m
