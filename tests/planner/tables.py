"""Feasibility tables for the stage-2 tests and the scheduling benchmark: random, adversarial, realistic
(like stage 1 makes them) and a hand-worked one."""

from __future__ import annotations

import numpy as np

from planner.feasibility import FeasibilityTable


def random_table(
    rng: np.random.Generator,
    uav_count: int,
    sample_count: int = 120,
    spacing_s: float = 0.7,
    max_regions: int = 3,
    start_s: float = 0.0,
) -> FeasibilityTable:
    """Windows of 0..max_regions regions each (so some are empty), at a non-integer sample spacing."""
    times = start_s + np.arange(sample_count) * spacing_s
    feasible = np.zeros((uav_count, sample_count), dtype=bool)
    for uav in range(uav_count):
        for _ in range(int(rng.integers(0, max_regions + 1))):
            first = int(rng.integers(0, sample_count))
            feasible[uav, first : first + int(rng.integers(1, max(2, sample_count // 3)))] = True
    return FeasibilityTable.from_mask(times, feasible)


def late_window_table(rng: np.random.Generator, uav_count: int, sample_count: int = 80) -> FeasibilityTable:
    """Early short windows, windows that open only very late, and two-region windows: the mix that
    makes the subset with the best DP value non-closed (a late UAV cannot be left out early)."""
    times = np.arange(sample_count) * 1.0
    feasible = np.zeros((uav_count, sample_count), dtype=bool)
    for uav in range(uav_count):
        kind = int(rng.integers(0, 3))
        if kind == 0:
            first = int(rng.integers(0, sample_count // 4))
            feasible[uav, first : first + int(rng.integers(1, 8))] = True
        elif kind == 1:
            first = int(rng.integers(sample_count // 2, sample_count))
            feasible[uav, first : first + int(rng.integers(1, 4))] = True
        else:
            for _ in range(2):
                first = int(rng.integers(0, sample_count))
                feasible[uav, first : first + int(rng.integers(1, 10))] = True
    return FeasibilityTable.from_mask(times, feasible)


def realistic_table(
    rng: np.random.Generator, uav_count: int, sample_count: int = 3000, spacing_s: float = 100.0 / 150.0
) -> FeasibilityTable:
    """Like stage 1 produces: each window opens somewhere along the route and has 1-3 long regions
    separated by gaps (the homotopy coverage gap), sampled every 100 m at 150 m/s."""
    times = np.arange(sample_count) * spacing_s
    feasible = np.zeros((uav_count, sample_count), dtype=bool)
    for uav in range(uav_count):
        first = int(rng.integers(0, sample_count * 2 // 3))
        for _ in range(int(rng.integers(1, 4))):
            length = int(rng.integers(50, 900))
            feasible[uav, first : first + length] = True
            first += length + int(rng.integers(30, 400))
    return FeasibilityTable.from_mask(times, feasible)


def worked_table() -> FeasibilityTable:
    """Samples every 10 s from 0 to 70 s. UAV 0: 10-20 s; UAV 1: 0 s and 60 s (two regions); UAV 2: 30 s.
    With tau = 15 s the answers below are worked by hand."""
    feasible = np.zeros((3, 8), dtype=bool)
    feasible[0, [1, 2]] = True
    feasible[1, [0, 6]] = True
    feasible[2, 3] = True
    return FeasibilityTable.from_mask(np.arange(8) * 10.0, feasible)


WORKED_TAU_S = 15.0
