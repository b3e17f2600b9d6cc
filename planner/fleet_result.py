"""The plan of a swarm's recovery by several mothers: frozen value objects.

A FleetPlan says who recovers each UAV (the mother's index in the problem and her system id), when, where and on
which path; each mother's sequence and completion; J, the solver's status, bound and gap; and the separation
achieved between the UAVs, between the UAVs and the mothers they do not join, and between the mothers' routes.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.homotopy import Homotopy
from planner.path import Path, Pose
from planner.result import SolverReport, TimeWindow


@dataclass(frozen=True)
class FleetUavPlan:
    uav_id: int
    recovered: bool
    windows: tuple[tuple[TimeWindow, ...], ...]  # on each mother's route, in the problem's mother order
    mother_index: int | None = None  # the mother recovering it (index into FleetProblem.mothers); None if none
    mother_id: int | None = None  # her system id
    reason: str | None = None  # why not recovered; None when recovered
    recovery_time_s: float | None = None
    recovery_pose: Pose | None = None  # on her route
    path: Path | None = None
    homotopy: Homotopy | None = None  # which construction made the path length
    base_word: str | None = None  # the Dubins word the path is built on


@dataclass(frozen=True)
class MotherPlan:
    """One mother's part of the plan."""

    index: int  # in FleetProblem.mothers
    system_id: int
    sequence: tuple[int, ...]  # the UAV ids she recovers, in recovery order
    recovery_times_s: tuple[float, ...]  # parallel to sequence
    completion_time_s: float  # her last recovery plus her service time (0 if she recovers nobody)
    service_time_s: float
    speed_m_s: float

    @property
    def recovered_count(self) -> int:
        return len(self.sequence)


@dataclass(frozen=True, slots=True)
class MotherApproach:
    """A UAV's closest approach to a mother it does not join (mother_index into FleetProblem.mothers)."""

    uav_id: int
    mother_index: int
    mother_id: int
    distance_m: float
    time_s: float


@dataclass(frozen=True, slots=True)
class RouteProximity:
    """Two mothers whose routes, flown as planned, come within the safe separation of each other."""

    mother_a: int  # indices into FleetProblem.mothers, a < b
    mother_b: int
    mother_a_id: int
    mother_b_id: int
    distance_m: float
    time_s: float


@dataclass(frozen=True)
class FleetPlan:
    objective: float  # J of the fleet (planner.fleet_schedule), in [0, 1]; with one mother the paper's Eq. 10
    recovered_count: int
    completion_time_s: float  # t_N: the latest completion over the mothers (0 if nobody is recovered)
    mothers: tuple[MotherPlan, ...]
    solver: SolverReport  # method, status (optimal / feasible / infeasible), proven upper bound, gap
    min_separation_m: float  # closest approach between two airborne UAVs (inf if fewer than 2 fly)
    min_separation_pair: tuple[int, int] | None
    # Every recovered UAV keeps the safe separation from every other airborne UAV and from every mother it does
    # not join. False only when no candidate schedule could: the plan is then for inspection, not to be flown.
    separation_ok: bool
    mother_conflicts: tuple[MotherApproach, ...]  # recovered UAVs too close to a mother they do not join
    min_mother_separation_m: float  # closest approach of any UAV to a mother it does not join (inf if none)
    route_warnings: tuple[RouteProximity, ...]  # pairs of mothers whose routes come within the safe separation
    uavs: tuple[FleetUavPlan, ...]

    def uav(self, uav_id: int) -> FleetUavPlan:
        for uav_plan in self.uavs:
            if uav_plan.uav_id == uav_id:
                return uav_plan
        raise KeyError(f"no UAV {uav_id} in this plan")

    def mother(self, system_id: int) -> MotherPlan:
        for mother_plan in self.mothers:
            if mother_plan.system_id == system_id:
                return mother_plan
        raise KeyError(f"no mother with system id {system_id} in this plan")
