"""The planner's outputs: frozen value objects."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from planner.homotopy import Homotopy
from planner.path import Path, Pose


class SolverStatus(enum.StrEnum):
    OPTIMAL = "optimal"  # proven optimal (exact solver, or GA matched a proven bound)
    FEASIBLE = "feasible"  # a valid plan, optimality not proven
    INFEASIBLE = "infeasible"  # nobody can be recovered; the plan says why for each UAV


@dataclass(frozen=True, slots=True)
class TimeWindow:
    """A closed interval of recovery times (s from the epoch) sampled on the mother's route."""

    start_s: float
    end_s: float


@dataclass(frozen=True)
class UavPlan:
    uav_id: int
    recovered: bool
    windows: tuple[TimeWindow, ...]
    reason: str | None = None  # why not recovered; None when recovered
    recovery_time_s: float | None = None
    recovery_pose: Pose | None = None
    path: Path | None = None
    homotopy: Homotopy | None = None  # which construction made the path length
    base_word: str | None = None  # the Dubins word the path is built on


@dataclass(frozen=True, slots=True)
class SolverReport:
    method: str  # what produced the sequence: "exact", "ga", "ls" or "ils"
    status: SolverStatus
    runtime_s: float
    generations_run: int = 0
    upper_bound: float | None = None  # best proven upper bound on the objective, when known
    note: str = ""
    time_limited: bool = False  # solver.time_limit_s stopped the search before its own criteria
    objective: float | None = None  # J of the plan, so the gap can be stated here

    @property
    def gap(self) -> float | None:
        """upper_bound - J: how much better any plan could be (0 when proven optimal)."""
        if self.upper_bound is None or self.objective is None:
            return None
        return max(self.upper_bound - self.objective, 0.0)

    @property
    def relative_gap(self) -> float | None:
        """gap / upper_bound (0 when the bound is 0)."""
        gap, upper_bound = self.gap, self.upper_bound
        if gap is None or upper_bound is None:  # gap is None whenever upper_bound is
            return None
        return gap / upper_bound if upper_bound > 0 else 0.0


@dataclass(frozen=True)
class RecoveryPlan:
    objective: float  # J of Eq. 10, in [0, 1] (the paper's tables print 100 * J)
    recovered_count: int
    completion_time_s: float  # t_N: last recovery time plus the service time (0 if none)
    sequence: tuple[int, ...]  # UAV ids in recovery order (recovered ones only)
    solver: SolverReport
    min_separation_m: float  # closest approach between two airborne UAVs (inf if < 2 fly)
    min_separation_pair: tuple[int, int] | None
    # Every recovered UAV keeps the safe separation from every other airborne UAV. False only when no
    # candidate schedule could: the plan is then returned for inspection, and must not be flown as is.
    separation_ok: bool
    uavs: tuple[UavPlan, ...]

    def uav(self, uav_id: int) -> UavPlan:
        for uav_plan in self.uavs:
            if uav_plan.uav_id == uav_id:
                return uav_plan
        raise KeyError(f"no UAV {uav_id} in this plan")
