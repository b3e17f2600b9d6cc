"""The planner's inputs: frozen value objects, validated on construction.

Defaults are the paper's (Liu et al. 2020, Tables 5 and section 5): UAVs at 100 m/s with a 2 km
minimum turn radius, mother at 150 m/s, 60 s service time, route sampled every 100 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from planner.errors import ProblemError
from planner.limits import PlannerLimits, WorkEstimate, check_work, estimate_work
from planner.path import Path, Pose

SOLVER_METHODS = ("auto", "ga", "exact")

# Limits of the local plane the planner is built for: a turn radius below a metre or coordinates beyond
# 10 000 km make the Dubins computation lose all precision.
MIN_TURN_RADIUS_M = 1.0
MAX_COORDINATE_M = 1.0e7
# Airspeeds outside this range are unit mistakes (km/h, km/s), not aircraft: below 1 m/s nothing flies, and
# 1000 m/s is Mach 3.
MIN_SPEED_M_S = 1.0
MAX_SPEED_M_S = 1000.0
# The order search's time limit: an hour is more than any plan should take to be useful.
MAX_TIME_LIMIT_S = 3600.0


def check_local_coordinates(field_name: str, *values_m: float) -> None:
    for value in values_m:
        if not (math.isfinite(value) and abs(value) <= MAX_COORDINATE_M):
            raise ProblemError(
                field_name, f"must be finite and within {MAX_COORDINATE_M:.0e} m of the origin, got {value!r}"
            )


def _require_positive(field_name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ProblemError(field_name, f"must be a positive finite number, got {value!r}")


def _require_non_negative(field_name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
        raise ProblemError(field_name, f"must be a non-negative finite number, got {value!r}")


@dataclass(frozen=True, slots=True)
class UavState:
    """One UAV at the planning epoch."""

    uav_id: int
    pose: Pose


@dataclass(frozen=True, slots=True)
class RecoveryParameters:
    uav_speed_m_s: float = 100.0
    uav_turn_radius_m: float = 2000.0
    mother_speed_m_s: float = 150.0
    service_time_s: float = 60.0
    sample_spacing_m: float = 100.0
    alpha: float = 0.5
    beta: float = 0.5
    # Horizontal separation every pair of airborne UAVs must keep (all are assumed at one altitude).
    safe_separation_m: float = 500.0

    def __post_init__(self) -> None:
        for name in ("uav_speed_m_s", "uav_turn_radius_m", "mother_speed_m_s", "service_time_s", "sample_spacing_m"):
            _require_positive(f"parameters.{name}", getattr(self, name))
        for name in ("alpha", "beta", "safe_separation_m"):
            _require_non_negative(f"parameters.{name}", getattr(self, name))
        for name in ("uav_speed_m_s", "mother_speed_m_s"):
            speed = getattr(self, name)
            if not MIN_SPEED_M_S <= speed <= MAX_SPEED_M_S:
                raise ProblemError(
                    f"parameters.{name}",
                    f"must be an airspeed between {MIN_SPEED_M_S:g} and {MAX_SPEED_M_S:g} m/s, got {speed!r}",
                )
        step_s = self.sample_spacing_m / self.mother_speed_m_s
        if step_s > self.service_time_s:
            raise ProblemError(
                "parameters.sample_spacing_m",
                f"{self.sample_spacing_m!r} m at the mother's {self.mother_speed_m_s!r} m/s puts route "
                f"samples {step_s:.3g} s apart, longer than the service time "
                f"({self.service_time_s!r} s): recovery times would be coarser than a recovery; use "
                f"at most {self.service_time_s * self.mother_speed_m_s:.0f} m",
            )
        if self.uav_turn_radius_m < MIN_TURN_RADIUS_M:
            raise ProblemError(
                "parameters.uav_turn_radius_m",
                f"must be at least {MIN_TURN_RADIUS_M} m, got {self.uav_turn_radius_m!r}",
            )
        if self.alpha + self.beta <= 0:
            raise ProblemError("parameters.alpha", "alpha + beta must be positive")


@dataclass(frozen=True, slots=True)
class SolverSettings:
    """How the recovery order is searched. Defaults are the paper's Table 5."""

    method: str = "auto"
    generations: int = 3000
    population: int = 100
    elite: int = 3
    crossover_probability: float = 0.95
    mutation_probability: float = 0.01
    seed: int = 0
    # 'auto' uses the exact subset DP up to this many UAVs (2^N * N work).
    exact_max_uavs: int = 20
    # The order search is anytime: it stops here with the best order so far (the plan says so). The exact DP
    # is not interrupted (0.5 s at 20 UAVs).
    time_limit_s: float = 5.0

    def __post_init__(self) -> None:
        if self.method not in SOLVER_METHODS:
            raise ProblemError("solver.method", f"must be one of {SOLVER_METHODS}, got {self.method!r}")
        for name in ("generations", "population"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ProblemError(f"solver.{name}", f"must be a positive integer, got {value!r}")
        if not isinstance(self.elite, int) or not 0 <= self.elite < self.population:
            raise ProblemError("solver.elite", f"must be an integer in [0, population), got {self.elite!r}")
        for name in ("crossover_probability", "mutation_probability"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
                raise ProblemError(f"solver.{name}", f"must be in [0, 1], got {value!r}")
        if not (isinstance(self.time_limit_s, int | float) and 0 < self.time_limit_s <= MAX_TIME_LIMIT_S):
            raise ProblemError(
                "solver.time_limit_s", f"must be in (0, {MAX_TIME_LIMIT_S:g}] s, got {self.time_limit_s!r}"
            )
        if not isinstance(self.exact_max_uavs, int) or not 0 <= self.exact_max_uavs <= 24:
            raise ProblemError("solver.exact_max_uavs", "must be an integer in [0, 24] (memory grows as 2^N)")


@dataclass(frozen=True)
class RecoveryProblem:
    """UAV poses at the epoch, the mother's route from her pose at the epoch, and parameters."""

    uavs: tuple[UavState, ...]
    mother_route: Path
    parameters: RecoveryParameters = field(default_factory=RecoveryParameters)
    solver: SolverSettings = field(default_factory=SolverSettings)
    limits: PlannerLimits = field(default_factory=PlannerLimits)
    # Times (s from the epoch) of recoveries the mother is committed to outside this problem (a replan keeps
    # the UAVs on final approach): no recovery here comes within the service time of one of them.
    committed_recovery_times_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "uavs", tuple(self.uavs))
        object.__setattr__(self, "committed_recovery_times_s", tuple(float(t) for t in self.committed_recovery_times_s))
        for index, committed_s in enumerate(self.committed_recovery_times_s):
            if not math.isfinite(committed_s):
                raise ProblemError(f"committed_recovery_times_s[{index}]", f"must be finite, got {committed_s!r}")
        if not self.uavs:
            raise ProblemError("uavs", "the swarm is empty: give at least one UAV")
        seen: set[int] = set()
        for index, uav in enumerate(self.uavs):
            check_local_coordinates(f"uavs[{index}].east_m", uav.pose.east_m)
            check_local_coordinates(f"uavs[{index}].north_m", uav.pose.north_m)
            if not math.isfinite(uav.pose.heading_rad):
                raise ProblemError(f"uavs[{index}].heading_rad", "must be finite")
            if uav.uav_id in seen:
                raise ProblemError(f"uavs[{index}].uav_id", f"duplicate UAV id {uav.uav_id}")
            seen.add(uav.uav_id)
        route = self.mother_route
        check_local_coordinates("mother.route.start", route.start.east_m, route.start.north_m)
        if not route.length_m > 0:
            raise ProblemError("mother.route", "the route has zero length: give at least one segment")
        check_work(self.work, self.limits)

    @property
    def work(self) -> WorkEstimate:
        params = self.parameters
        return estimate_work(
            len(self.uavs), self.mother_route.length_m, params.sample_spacing_m, params.mother_speed_m_s
        )

    @property
    def uav_ids(self) -> tuple[int, ...]:
        return tuple(uav.uav_id for uav in self.uavs)
