"""The bundled examples (the paper's Table 4 swarm on our two mother routes) against proven answers.

The exact subset DP certifies the optimum for N <= 20, so the GA's results are checked against it rather
than against numbers typed in. Slow: each paper-configured GA run is 3000 generations.
"""

import dataclasses
from pathlib import Path as FilePath

import pytest

from gcs.scenario_io import load_problem
from planner.exact import solve_exact
from planner.ga import GaSettings, run_ga
from planner.local_search import earliest_window_order, swap_hill_climb
from planner.result import SolverStatus
from planner.schedule import ScheduleRules
from planner.solve import plan_recovery
from planner.windows import compute_windows

EXAMPLES = FilePath(__file__).parents[1] / "examples"
SEEDS = range(5)


def _example(name: str):
    _, problem = load_problem(EXAMPLES / f"{name}.json")
    return problem


def _with(problem, **solver):
    return dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, **solver))


@pytest.mark.parametrize("name", ["swarm10_straight", "swarm10_maneuvering", "swarm20_straight", "swarm20_maneuvering"])
def test_auto_is_the_proven_optimum_for_small_swarms(name):
    problem = _example(name)
    plan = plan_recovery(problem)
    table = compute_windows(problem).table
    exact = solve_exact(ScheduleRules(table, problem.parameters.service_time_s))
    assert plan.solver.method == "exact"
    assert plan.solver.status is SolverStatus.OPTIMAL
    assert plan.objective == pytest.approx(exact.objective, abs=1e-12)


def test_figure11_notes_hold_on_our_routes():
    # The paper: with the straight route 4 of the first 10 UAVs have no window and 10 of 30 have none;
    # with the manoeuvring route every UAV is recovered for N = 10, 20, 30.
    assert sum(not w for w in (compute_windows(_example("swarm10_straight")).windows(i) for i in range(10))) == 4
    windows30 = compute_windows(_example("swarm30_straight"))
    assert sum(not windows30.windows(i) for i in range(30)) == 10
    for n in (10, 20):
        assert plan_recovery(_example(f"swarm{n}_maneuvering")).recovered_count == n


@pytest.mark.slow
@pytest.mark.parametrize("name", ["swarm10_straight", "swarm10_maneuvering", "swarm20_straight"])
def test_paper_ga_reaches_the_exact_optimum_on_every_seed(name):
    problem = _example(name)
    table = compute_windows(problem).table
    optimum = solve_exact(ScheduleRules(table, problem.parameters.service_time_s)).objective
    for seed in SEEDS:
        result = run_ga(ScheduleRules(table, problem.parameters.service_time_s), rng=seed, settings=GaSettings())
        assert result.best_outcome.objective == pytest.approx(optimum, abs=1e-12), f"seed {seed}"


@pytest.mark.slow
def test_paper_ga_on_the_manoeuvring_twenty_stays_close_to_the_optimum():
    # Here the paper-configured GA does not reach the proven optimum (J*100 = 87.50) on every seed:
    # measured 6 of 10 seeds, the others within 1.4 of it. The paper's own Table 6 has a spread of 0.35
    # at N = 20 (manoeuvring). This is why 'auto' uses the exact solver up to 20 UAVs. The GA must never
    # beat the proven optimum, and stays close to it on average.
    problem = _example("swarm20_maneuvering")
    table = compute_windows(problem).table
    optimum = solve_exact(ScheduleRules(table, problem.parameters.service_time_s)).objective
    gaps = []
    for seed in SEEDS:
        found = run_ga(ScheduleRules(table, problem.parameters.service_time_s), rng=seed).best_outcome.objective
        assert found <= optimum + 1e-12, f"seed {seed} beats the proven optimum"
        gaps.append(optimum - found)
    assert max(gaps) < 0.02
    assert sum(gaps) / len(gaps) < 0.006


@pytest.mark.slow
@pytest.mark.parametrize("name", ["swarm30_straight", "swarm30_maneuvering"])
def test_default_beats_the_plain_swap_climb_on_thirty(name):
    problem = _example(name)
    table = compute_windows(problem).table
    tau = problem.parameters.service_time_s
    baseline = swap_hill_climb(ScheduleRules(table, tau), earliest_window_order(table)).objective
    for seed in range(3):
        plan = plan_recovery(_with(problem, seed=seed))
        assert plan.solver.method in ("ls", "ils")
        assert plan.objective >= baseline - 1e-12
        # Both examples are proven optimal against the closing bound.
        assert plan.solver.status is SolverStatus.OPTIMAL and plan.solver.gap == 0.0
