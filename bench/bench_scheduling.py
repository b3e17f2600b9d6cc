"""Scheduling benchmarks, all in one run on the same tables:

(b) the paper-configured GA (Table 5: Ng=3000, Np=100, Ne=3, Pc=0.95, Pm=0.01) on N=30, next to DEAP
    running the same operators and configuration (OX1 = tools.cxOrdered, exchange mutation =
    tools.mutShuffleIndexes(indpb=Pm), roulette = tools.selRoulette, Ne elites) on the same fitness
    (the scalar planner.schedule.evaluate_sequence); then the default order search (planner.order_search)
    and the plain first-improvement swap climb on the same tables.
(c) the exact subset DP at N=20, and the GA's and the order search's gaps to it.
(e) whether the GA adds anything to the order search: the GA followed by descents from its best
    individuals, next to the order search, on random, adversarial and realistic tables of 25-80 UAVs.

Tables: examples/swarm30_*.json through the lead's planner.windows when available, and a synthetic
table with multi-region windows (K=3000, fixed seed) in any case; (e) makes its own.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from collections.abc import Callable
from pathlib import Path as FilePath
from typing import ParamSpec, TypeVar

import numpy as np

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.exact import solve_exact  # noqa: E402
from planner.feasibility import FeasibilityTable  # noqa: E402
from planner.ga import GaSettings, run_ga  # noqa: E402
from planner.local_search import descend, earliest_window_order, swap_hill_climb  # noqa: E402
from planner.order_search import search_order  # noqa: E402
from planner.schedule import ScheduleRules  # noqa: E402
from tests.planner.tables import late_window_table, random_table, realistic_table  # noqa: E402

TAU_S, ALPHA, BETA = 60.0, 0.5, 0.5
PAPER = GaSettings()  # Table 5
QUALITY_SEEDS = range(1, 7)
QUALITY_GENERATIONS = 150
DEAP_BUDGET_S = 45.0  # keeps the DEAP run under a minute; the probe underestimates a little

P = ParamSpec("P")
R = TypeVar("R")


def rules(table: FeasibilityTable, tau_s: float = TAU_S) -> ScheduleRules:
    """New rules for each timed call: their transitions and batch evaluator are built lazily, on first use,
    so each measurement includes building them, as it did when the solvers took the loose quadruple."""
    return ScheduleRules(table, tau_s, ALPHA, BETA)


def synthetic_table() -> FeasibilityTable:
    """Windows like stage 1 makes them (see tests/planner/tables.py): 30 UAVs, 3000 samples, a fixed seed."""
    return realistic_table(np.random.default_rng(2020), 30, 3000)


def example_table(name: str) -> FeasibilityTable | None:
    try:
        from gcs.scenario_io import load_problem  # noqa: PLC0415 - optional: the lead's loader
        from planner.windows import compute_windows  # noqa: PLC0415
    except ImportError:
        return None
    path = ROOT / "examples" / f"{name}.json"
    if not path.exists():
        return None
    _, problem = load_problem(path)
    return compute_windows(problem).table


def describe(table: FeasibilityTable) -> str:
    regions = np.diff(table.run_offsets)
    return (
        f"N={table.uav_count}, K={table.sample_count}, empty windows {int((regions == 0).sum())}, "
        f"multi-region {int((regions > 1).sum())}"
    )


# ---- DEAP, the same GA ---------------------------------------------------------------------------------


def deap_ga(table: FeasibilityTable, settings: GaSettings, seed: int) -> tuple[float, float, float]:
    """The same algorithm with DEAP's operators; only changed individuals are re-evaluated.

    Returns (wall seconds, best J, wall seconds spent in the fitness)."""
    from deap import base, creator, tools  # noqa: PLC0415 - bench-only dependency

    if not hasattr(creator, "RecoveryFitness"):
        creator.create("RecoveryFitness", base.Fitness, weights=(1.0,))
        creator.create("RecoveryOrder", list, fitness=creator.RecoveryFitness)
    random.seed(seed)
    n = table.uav_count
    fitness_time = [0.0]
    # Built once: ScheduleRules checks its table when made, and the old evaluate_sequence call made no such check.
    schedule_rules = rules(table)

    def evaluate(individual: list[int]) -> tuple[float]:
        started = time.perf_counter()
        value = schedule_rules.evaluate(individual).objective
        fitness_time[0] += time.perf_counter() - started
        return (value,)

    toolbox = base.Toolbox()
    toolbox.register("indices", random.sample, range(n), n)
    toolbox.register("individual", tools.initIterate, creator.RecoveryOrder, toolbox.indices)
    toolbox.register("population", tools.initRepeat, list, toolbox.individual)
    toolbox.register("mate", tools.cxOrdered)
    toolbox.register("mutate", tools.mutShuffleIndexes, indpb=settings.mutation_probability)
    toolbox.register("select", tools.selRoulette)

    started = time.perf_counter()
    population = toolbox.population(n=settings.population)
    for individual in population:
        individual.fitness.values = evaluate(individual)
    child_count = settings.population - settings.elite
    for _ in range(settings.generations - 1):
        elites = [toolbox.clone(ind) for ind in tools.selBest(population, settings.elite)]
        offspring = [toolbox.clone(ind) for ind in toolbox.select(population, child_count + child_count % 2)]
        for first, second in zip(offspring[::2], offspring[1::2], strict=True):
            if random.random() < settings.crossover_probability:
                toolbox.mate(first, second)
                del first.fitness.values, second.fitness.values
        for child in offspring[:child_count]:
            before = list(child)
            toolbox.mutate(child)
            if child != before and child.fitness.valid:
                del child.fitness.values
        offspring = offspring[:child_count]
        for child in offspring:
            if not child.fitness.valid:
                child.fitness.values = evaluate(child)
        population = elites + offspring
    elapsed = time.perf_counter() - started
    best = tools.selBest(population, 1)[0]
    best_objective: float = best.fitness.values[0]
    return elapsed, best_objective, fitness_time[0]


# ---- the benches ---------------------------------------------------------------------------------------


def timed(function: Callable[P, R], *args: P.args, **kwargs: P.kwargs) -> tuple[R, float, float]:
    """(what function returns, wall seconds, CPU seconds of this process)."""
    started_wall, started_cpu = time.perf_counter(), time.process_time()
    value = function(*args, **kwargs)
    return value, time.perf_counter() - started_wall, time.process_time() - started_cpu


def bench_ga(tables: dict[str, FeasibilityTable], deap_table_name: str, seed: int) -> None:
    print("(b) paper GA (Ng=3000, Np=100, Ne=3, Pc=0.95, Pm=0.01), vectorised numpy")
    for name, table in tables.items():
        result, wall_s, cpu_s = timed(run_ga, rules(table), PAPER, seed)
        found, found_s, _ = timed(search_order, rules(table), seed, 10.0)
        baseline = swap_hill_climb(rules(table), earliest_window_order(table))
        print(f"    {name} ({describe(table)}):")
        print(
            f"      GA {result.generations_run} generations: {wall_s:.2f} s wall ({cpu_s:.2f} s CPU), "
            f"J*100 = {result.best_outcome.objective * 100:.3f}, recovered "
            f"{result.best_outcome.recovered_count}/{table.uav_count}"
        )
        print(
            f"      order search (the default above N=20): {found_s:.3f} s, J*100 = "
            f"{found.best.objective * 100:.3f}, {found.status} against the closing bound "
            f"{found.upper_bound * 100:.3f} (by {found.method}); first-improvement swap climb from "
            f"earliest-window order alone: J*100 = {baseline.objective * 100:.3f}"
        )

    table = tables[deap_table_name]
    probe = GaSettings(generations=5)
    probe_s, _, _ = deap_ga(table, probe, seed)
    per_generation_s = probe_s / probe.generations
    generations = PAPER.generations
    if per_generation_s * generations > DEAP_BUDGET_S:
        generations = max(10, int(DEAP_BUDGET_S / per_generation_s))
    settings = GaSettings(generations=generations)
    note = (
        ""
        if generations == PAPER.generations
        else (
            f" -- DEAP would take ~{per_generation_s * PAPER.generations:.0f} s for 3000 generations, so BOTH "
            f"run {generations} generations here"
        )
    )
    print(f"    DEAP vs numpy, same operators and settings, {deap_table_name}, {generations} generations{note}:")
    deap_s, deap_objective, deap_fitness_s = deap_ga(table, settings, seed)
    ours, ours_s, ours_cpu_s = timed(run_ga, rules(table), settings, seed)
    print(
        f"      DEAP  : {deap_s:.2f} s (of which scalar fitness {deap_fitness_s:.2f} s), "
        f"J*100 = {deap_objective * 100:.3f}"
    )
    print(f"      numpy : {ours_s:.3f} s ({ours_cpu_s:.3f} s CPU), J*100 = {ours.best_outcome.objective * 100:.3f}")
    print(
        f"      speed ratio DEAP/numpy: {deap_s / ours_s:.0f}x "
        f"(DEAP operators alone, fitness excluded: {(deap_s - deap_fitness_s) / ours_s:.0f}x)"
    )
    # One run of a GA says little about its quality: compare the mean over seeds, same generations.
    short = GaSettings(generations=QUALITY_GENERATIONS)
    deap_objectives = [deap_ga(table, short, s)[1] for s in QUALITY_SEEDS]
    shared = rules(table)
    ours_objectives = [run_ga(shared, short, s).best_outcome.objective for s in QUALITY_SEEDS]
    print(
        f"      quality over seeds {list(QUALITY_SEEDS)} at {QUALITY_GENERATIONS} generations: "
        f"DEAP mean J*100 = {np.mean(deap_objectives) * 100:.3f} (min {min(deap_objectives) * 100:.3f}), "
        f"numpy mean J*100 = {np.mean(ours_objectives) * 100:.3f} (min {min(ours_objectives) * 100:.3f})"
    )


def bench_exact(tables: dict[str, FeasibilityTable], seed: int) -> None:
    print("(c) exact subset DP at N=20 (first 20 UAVs of each table)")
    for name, table in tables.items():
        sub = table.rows(range(20))
        result, wall_s, cpu_s = timed(solve_exact, rules(sub))
        ga, ga_s, _ = timed(run_ga, rules(sub), PAPER, seed, upper_bound=result.upper_bound)
        found, found_s, _ = timed(search_order, rules(sub), seed, 10.0)
        print(
            f"    {name}: {wall_s:.2f} s wall ({cpu_s:.2f} s CPU), status {result.status}, "
            f"J*100 = {result.objective * 100:.3f} (upper bound {result.upper_bound * 100:.3f}); "
            f"paper GA J*100 = {ga.best_outcome.objective * 100:.3f} after {ga.generations_run} generations "
            f"({ga_s:.2f} s, gap {(result.objective - ga.best_outcome.objective) * 100:.3f}); "
            f"order search J*100 = {found.best.objective * 100:.3f} ({found_s:.2f} s)"
        )


def bench_ga_in_auto(seed: int) -> None:
    """Does the paper's GA, followed by descents from its best distinct individuals, find better orders than
    the order search? Side by side on random, adversarial and realistic tables of 25-80 UAVs."""
    print("(e) the order search against the GA followed by descents from its 5 best distinct individuals")
    wins = {"search": 0, "ga": 0, "tie": 0}
    for index in range(12):
        rng = np.random.default_rng(seed * 1000 + index)
        kind = index % 3
        n = int(rng.integers(25, 80))
        table = (
            random_table(rng, n, sample_count=400)
            if kind == 0
            else late_window_table(rng, n, 300)
            if kind == 1
            else realistic_table(rng, n, 6000)
        )
        tau = TAU_S if kind == 2 else 4.0
        found, found_s, _ = timed(search_order, rules(table, tau), seed, 30.0)

        def ga_then_descents(table: FeasibilityTable = table, tau: float = tau) -> float:
            ga = run_ga(rules(table, tau), PAPER, seed)
            starts = [ga.best_sequence]
            for row in ga.final_population:
                if tuple(int(u) for u in row) not in starts and len(starts) < 5:
                    starts.append(tuple(int(u) for u in row))
            return max(descend(rules(table, tau), start).objective for start in starts)

        ga_best, ga_s, _ = timed(ga_then_descents)
        verdict = (
            "tie"
            if abs(ga_best - found.best.objective) < 1e-12
            else "search"
            if found.best.objective > ga_best
            else "ga"
        )
        wins[verdict] += 1
        print(
            f"    {('random', 'adversarial', 'realistic')[kind]:>11} N={n:2d}: order search J*100 = "
            f"{found.best.objective * 100:.3f} in {found_s:.2f} s ({found.status}, closing bound "
            f"{found.upper_bound * 100:.3f}); GA + descents J*100 = "
            f"{ga_best * 100:.3f} in {ga_s:.2f} s"
        )
    print(f"    better: order search {wins['search']}, GA + descents {wins['ga']}, equal {wins['tie']}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    tables = {"synthetic K=3000": synthetic_table()}
    for name in ("swarm30_straight", "swarm30_maneuvering"):
        table = example_table(name)
        if table is None:
            print(f"    (examples/{name}.json or planner.windows unavailable: skipped)")
        else:
            tables[f"examples/{name}"] = table
    deap_table = "examples/swarm30_maneuvering" if "examples/swarm30_maneuvering" in tables else "synthetic K=3000"
    bench_ga(tables, deap_table, args.seed)
    bench_exact(tables, args.seed)
    bench_ga_in_auto(args.seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
