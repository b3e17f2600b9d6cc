"""Several mother aircraft recovering one swarm: the inputs, as frozen value objects validated on construction.

A FleetProblem is the single-mother RecoveryProblem with a tuple of mothers instead of one route. Each mother has
her own system id and route, and may have her own speed and service time (default: the problem's parameters).
Everything per mother (windows, the service-time rule, the work caps) is the single-mother planner's, applied to
`mother_problem(m)`: the RecoveryProblem of the whole swarm with that mother alone. So a FleetProblem with one
mother is exactly a RecoveryProblem, and planner.fleet_solve plans it with plan_recovery.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from planner.errors import ProblemError
from planner.limits import PlannerLimits, WorkEstimate, WorkLimitError, check_work, combine_work
from planner.path import Path
from planner.problem import RecoveryParameters, RecoveryProblem, SolverSettings, UavState

# More mothers than this is not one recovery: the exact solver, the bound and the moves between mothers are
# built for a handful, and a plan's separation check grows with every mother's route.
MAX_MOTHERS = 8


@dataclass(frozen=True)
class Mother:
    """One mother aircraft: her system id, her route from her pose at the epoch, and what is hers alone.

    speed_m_s and service_time_s default (None) to the problem's parameters. committed_recovery_times_s are her
    recoveries outside this problem (a replan keeps the UAVs on final approach), as in RecoveryProblem.
    """

    system_id: int
    route: Path
    speed_m_s: float | None = None
    service_time_s: float | None = None
    committed_recovery_times_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "committed_recovery_times_s", tuple(float(t) for t in self.committed_recovery_times_s))


@dataclass(frozen=True)
class FleetProblem:
    """UAV poses at the epoch, the mothers (M >= 1), and the parameters shared by all of them.

    Examples
    --------
    >>> from planner.path import Path, Pose, Segment
    >>> route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(200_000.0),))
    >>> other = Path(Pose(0.0, 60_000.0, 0.0), (Segment.line(200_000.0),))
    >>> problem = FleetProblem((UavState(1, Pose(30_000.0, 0.0, 0.0)),), (Mother(11, route), Mother(12, other, 140.0)))
    >>> problem.mother_count, problem.mother_problem(1).parameters.mother_speed_m_s
    (2, 140.0)
    """

    uavs: tuple[UavState, ...]
    mothers: tuple[Mother, ...]
    parameters: RecoveryParameters = field(default_factory=RecoveryParameters)
    solver: SolverSettings = field(default_factory=SolverSettings)
    limits: PlannerLimits = field(default_factory=PlannerLimits)
    # Each mother's own problem (mother_problem), built and validated on construction.
    _mother_problems: tuple[RecoveryProblem, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "uavs", tuple(self.uavs))
        object.__setattr__(self, "mothers", tuple(self.mothers))
        if not self.mothers:
            raise ProblemError("mothers", "no mother aircraft: give at least one")
        if len(self.mothers) > MAX_MOTHERS:
            raise ProblemError(
                "mothers", f"{len(self.mothers)} mothers is more than the {MAX_MOTHERS} one plan may hold: split them"
            )
        seen: set[int] = set()
        for index, mother in enumerate(self.mothers):
            if not isinstance(mother, Mother):
                raise ProblemError(f"mothers[{index}]", f"must be a Mother, got {type(mother).__name__}")
            if not isinstance(mother.system_id, int) or isinstance(mother.system_id, bool) or mother.system_id < 0:
                raise ProblemError(
                    f"mothers[{index}].system_id", f"must be a non-negative integer, got {mother.system_id!r}"
                )
            if not isinstance(mother.route, Path):
                raise ProblemError(f"mothers[{index}].route", f"must be a Path, got {type(mother.route).__name__}")
            if mother.system_id in seen:
                raise ProblemError(f"mothers[{index}].system_id", f"duplicate mother system id {mother.system_id}")
            seen.add(mother.system_id)
        # Each mother's own problem validates the swarm, her route, her speed and service time and her work caps.
        problems = tuple(self._build_mother_problem(index) for index in range(len(self.mothers)))
        object.__setattr__(self, "_mother_problems", problems)
        check_work(self.work, self.limits)

    def _build_mother_problem(self, index: int) -> RecoveryProblem:
        mother = self.mothers[index]
        try:
            parameters = dataclasses.replace(
                self.parameters,
                mother_speed_m_s=self.parameters.mother_speed_m_s if mother.speed_m_s is None else mother.speed_m_s,
                service_time_s=(
                    self.parameters.service_time_s if mother.service_time_s is None else mother.service_time_s
                ),
            )
            return RecoveryProblem(
                self.uavs, mother.route, parameters, self.solver, self.limits, mother.committed_recovery_times_s
            )
        except ProblemError as error:
            raise _mother_error(index, mother, error) from error

    @property
    def mother_count(self) -> int:
        return len(self.mothers)

    @property
    def uav_ids(self) -> tuple[int, ...]:
        return tuple(uav.uav_id for uav in self.uavs)

    @property
    def mother_ids(self) -> tuple[int, ...]:
        return tuple(mother.system_id for mother in self.mothers)

    def mother_problem(self, index: int) -> RecoveryProblem:
        """The whole swarm with mother `index` alone: her route, speed, service time and committed recoveries."""
        return self._mother_problems[index]

    def service_time_s(self, index: int) -> float:
        return self.mother_problem(index).parameters.service_time_s

    def mother_speed_m_s(self, index: int) -> float:
        return self.mother_problem(index).parameters.mother_speed_m_s

    @property
    def work(self) -> WorkEstimate:
        return combine_work([self.mother_problem(m).work for m in range(self.mother_count)])

    @staticmethod
    def of_single(problem: RecoveryProblem, system_id: int = 0) -> FleetProblem:
        """The single-mother problem as a fleet of one (planned identically, by plan_recovery)."""
        mother = Mother(system_id, problem.mother_route, committed_recovery_times_s=problem.committed_recovery_times_s)
        return FleetProblem(problem.uavs, (mother,), problem.parameters, problem.solver, problem.limits)


_MOTHER_FIELDS = {
    "parameters.mother_speed_m_s": "speed_m_s",
    "parameters.service_time_s": "service_time_s",
    "mother.route": "route",
    "committed_recovery_times_s": "committed_recovery_times_s",
}


def _mother_error(index: int, mother: Mother, error: ProblemError) -> ProblemError:
    """A mother's sub-problem error named as the fleet's: her own fields under mothers[i]; shared ones (the
    sample spacing, the swarm's work) keep their name and say which mother they failed with."""
    field_name, message = error.field, error.message
    for own, renamed in _MOTHER_FIELDS.items():
        if field_name == own or field_name.startswith((own + ".", own + "[")):
            field_name = f"mothers[{index}].{renamed}{field_name[len(own) :]}"
            break
    else:
        # The swarm's own faults (an empty swarm, a duplicate id) are no mother's; the rest failed with hers.
        if isinstance(error, WorkLimitError) or not field_name.startswith("uavs"):
            message = f"with mothers[{index}] (system id {mother.system_id}): {message}"
    if isinstance(error, WorkLimitError):
        return WorkLimitError(field_name, message, error.limit)
    return ProblemError(field_name, message)
