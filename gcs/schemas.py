"""The JSON formats users and other services exchange: scenario in, plan out (pydantic v2 models).

Conventions at this boundary: metres, seconds, compass headings in degrees (0 = north, 90 = east,
clockwise), times in seconds from the planning epoch. Every model forbids unknown fields, so a typo
is an error and not a silently ignored setting. Defaults are the paper's and equal the planner's
dataclass defaults (planner/problem.py; a test keeps them equal).

A segment is {"kind": "line", "length_m"} or {"kind": "arc", "length_m", "radius_m", "turn":
"left"|"right"}, in both formats. One model with a validator, rather than a tagged union, so that
error locations read "mother.route.segments[2].radius_m" with no union tag in the middle.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

from links.geodesy import DEFAULT_ORIGIN

# The geodetic origin used when a scenario gives none: the project-wide default of links.geodesy
# (0 deg N, 0 deg E, 0 m), so the ground side and the simulator agree. Planning happens in the local
# plane and does not depend on it; the MAVLink side needs it, so real operations should give one.
DEFAULT_ORIGIN_LAT_DEG = DEFAULT_ORIGIN.lat_deg
DEFAULT_ORIGIN_LON_DEG = DEFAULT_ORIGIN.lon_deg
DEFAULT_ORIGIN_ALT_M = DEFAULT_ORIGIN.alt_m

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Probability = Annotated[float, Field(ge=0, le=1)]
HeadingDeg = Annotated[float, Field(ge=-360, le=360, description="compass degrees, 0 = north, clockwise")]
SystemId = Annotated[int, Field(ge=1, le=255, description="MAVLink system id")]


def field_error(relative_field: str, message: str) -> PydanticCustomError:
    """An error whose message names a field below the validated model (e.g. 'uavs[3].id').

    Pydantic locates errors from model validators at the model itself; the relative field rides in
    the error context so scenario_io can print the full path.
    """
    return PydanticCustomError("invalid_field", message, {"field": relative_field})


class StrictModel(BaseModel):
    # allow_inf_nan=False: Python's json module reads NaN and Infinity, which are never valid here.
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class PoseModel(StrictModel):
    east_m: float
    north_m: float
    heading_deg: HeadingDeg


class SegmentModel(StrictModel):
    kind: Literal["line", "arc"]
    length_m: NonNegativeFloat
    radius_m: PositiveFloat | None = Field(default=None, description="arcs only")
    turn: Literal["left", "right"] | None = Field(default=None, description="arcs only")

    @model_validator(mode="after")
    def _check_kind_fields(self) -> SegmentModel:
        if self.kind == "arc":
            for name in ("radius_m", "turn"):
                if getattr(self, name) is None:
                    raise field_error(name, "an arc needs radius_m and turn ('left' or 'right')")
        else:
            for name in ("radius_m", "turn"):
                if getattr(self, name) is not None:
                    raise field_error(name, f"a line has no {name}; use kind 'arc' for a turn")
        return self


class RouteModel(StrictModel):
    """A path: a start pose, then segments flown one after the other."""

    start: PoseModel
    segments: list[SegmentModel]

    @property
    def length_m(self) -> float:
        return math.fsum(segment.length_m for segment in self.segments)


class MotherRouteModel(RouteModel):
    @model_validator(mode="after")
    def _check_not_empty(self) -> MotherRouteModel:
        if not self.length_m > 0:
            raise field_error("segments", "the route has zero length: give a segment longer than 0 m")
        return self


class OriginModel(StrictModel):
    """Geodetic position of the local plane's origin (east_m = north_m = 0), WGS84."""

    # The local frame (links.geodesy) refuses origins closer than 1 deg to a pole.
    lat_deg: Annotated[float, Field(ge=-89, le=89)] = DEFAULT_ORIGIN_LAT_DEG
    lon_deg: Annotated[float, Field(ge=-180, le=180)] = DEFAULT_ORIGIN_LON_DEG
    alt_m: float = Field(default=DEFAULT_ORIGIN_ALT_M, description="altitude above mean sea level")


class UavParametersModel(StrictModel):
    """What every UAV of the swarm shares."""

    speed_m_s: PositiveFloat = 100.0
    turn_radius_m: PositiveFloat = 2000.0


class MotherModel(StrictModel):
    speed_m_s: PositiveFloat = 150.0
    route: MotherRouteModel
    system_id: SystemId | None = None


class RecoveryModel(StrictModel):
    service_time_s: PositiveFloat = 60.0
    sample_spacing_m: PositiveFloat = 100.0
    alpha: NonNegativeFloat = 0.5
    beta: NonNegativeFloat = 0.5
    safe_separation_m: NonNegativeFloat = 500.0

    @model_validator(mode="after")
    def _check_weights(self) -> RecoveryModel:
        if self.alpha + self.beta <= 0:
            raise field_error("alpha", "alpha + beta must be positive")
        return self


class UavStateModel(StrictModel):
    """One UAV at the planning epoch."""

    id: int
    east_m: float
    north_m: float
    heading_deg: HeadingDeg
    system_id: SystemId | None = None


class SolverModel(StrictModel):
    """How the recovery order is searched. 'auto': the exact DP up to exact_max_uavs, else local search proven
    against a bound where it can be. 'ga': the paper's GA with its Table 5 defaults."""

    method: Literal["ga", "exact", "auto"] = "auto"
    generations: Annotated[int, Field(ge=1)] = 3000
    population: Annotated[int, Field(ge=2)] = 100
    elite: Annotated[int, Field(ge=0)] = 3
    crossover_probability: Probability = 0.95
    mutation_probability: Probability = 0.01
    seed: int = 0
    exact_max_uavs: Annotated[int, Field(ge=0, le=24)] = 20
    time_limit_s: Annotated[float, Field(gt=0, le=3600, description="the order search stops here with the best "
                                         "order found so far (it is anytime)")] = 5.0

    @model_validator(mode="after")
    def _check_elite(self) -> SolverModel:
        if self.elite >= self.population:
            raise field_error("elite", f"must be below population ({self.population}), got {self.elite}")
        return self


class ScenarioModel(StrictModel):
    """Everything the planner needs: the swarm at the epoch, the mother's route, parameters."""

    name: str = ""
    description: str = ""
    origin: OriginModel = Field(default_factory=OriginModel)
    uav: UavParametersModel = Field(default_factory=UavParametersModel)
    mother: MotherModel
    recovery: RecoveryModel = Field(default_factory=RecoveryModel)
    uavs: list[UavStateModel]
    solver: SolverModel = Field(default_factory=SolverModel)

    @model_validator(mode="after")
    def _check_swarm(self) -> ScenarioModel:
        if not self.uavs:
            raise field_error("uavs", "the swarm is empty: give at least one UAV")
        first_index_of_id: dict[int, int] = {}
        for index, uav in enumerate(self.uavs):
            if uav.id in first_index_of_id:
                raise field_error(
                    f"uavs[{index}].id",
                    f"duplicate UAV id {uav.id} (also uavs[{first_index_of_id[uav.id]}].id)",
                )
            first_index_of_id[uav.id] = index
        if self.solver.method == "exact" and len(self.uavs) > self.solver.exact_max_uavs:
            # The subset DP needs 2^N * N memory: refuse here rather than exhaust the machine.
            raise field_error("solver.method", f"'exact' is limited to solver.exact_max_uavs = "
                              f"{self.solver.exact_max_uavs} UAVs and this swarm has {len(self.uavs)}: use 'auto' "
                              f"or 'ga', or raise solver.exact_max_uavs (at most 24)")
        used_system_ids: dict[int, str] = {}
        owners = [(f"uavs[{i}].system_id", u.system_id) for i, u in enumerate(self.uavs)]
        owners.append(("mother.system_id", self.mother.system_id))
        for owner, system_id in owners:
            if system_id is None:
                continue
            if system_id in used_system_ids:
                other = used_system_ids[system_id]
                raise field_error(owner, f"system id {system_id} is also used by {other}")
            used_system_ids[system_id] = owner
        return self


# ---------------------------------------------------------------- plan


class PathModel(StrictModel):
    """A UAV's planned path: the route format plus its length and how it was made.

    Its length is V * recovery_time_s (the sum of the segment lengths, repeated for readers).
    """

    start: PoseModel
    segments: list[SegmentModel]
    length_m: NonNegativeFloat
    homotopy: str | None = Field(
        default=None, description="the construction that made the length: 'dubins', '1', '2', '3'"
    )
    base_word: str | None = Field(default=None, description="the Dubins word the path stretches, e.g. 'LSR'")


class UavPlanModel(StrictModel):
    id: int
    system_id: SystemId | None = None
    recovered: bool
    reason: str | None = Field(default=None, description="why the UAV is not recovered; null when it is")
    windows_s: list[tuple[float, float]] = Field(description="recovery time windows [start_s, end_s]")
    start: PoseModel = Field(description="the UAV's pose at the planning epoch")
    recovery_time_s: float | None = None
    recovery_pose: PoseModel | None = None
    path: PathModel | None = None


class SolverReportModel(StrictModel):
    method: str
    status: Literal["optimal", "feasible", "infeasible"]
    runtime_s: NonNegativeFloat
    generations_run: int = 0
    upper_bound: float | None = Field(default=None, description="proven bound on the objective, if known")
    gap: float | None = Field(default=None, description="upper_bound - objective: 0 when proven optimal")
    relative_gap: float | None = Field(default=None, description="gap / upper_bound")
    time_limited: bool = Field(default=False, description="solver.time_limit_s stopped the search with the best "
                                                          "order found so far")
    note: str = ""


class PlanModel(StrictModel):
    """The recovery plan, with the scenario parameters needed to fly it, so the file stands alone."""

    name: str = ""
    objective: float = Field(description="J of the paper's Eq. 10, in [0, 1] (its tables print 100 * J)")
    recovered: int = Field(ge=0, description="number of UAVs recovered")
    uav_count: int = Field(ge=1)
    completion_time_s: NonNegativeFloat
    sequence: list[int] = Field(description="UAV ids in recovery order (recovered UAVs only)")
    solver: SolverReportModel
    min_separation_m: NonNegativeFloat | None = Field(
        description="closest approach between two airborne UAVs; null when fewer than two fly (infinite)"
    )
    min_separation_pair: tuple[int, int] | None = None
    separation_ok: bool | None = Field(
        default=None,
        description="every recovered UAV keeps recovery.safe_separation_m from every other airborne UAV; "
                    "false: no schedule could, do not fly this plan as is (null: not recorded)")
    uavs: list[UavPlanModel]
    origin: OriginModel
    uav: UavParametersModel
    mother: MotherModel
    recovery: RecoveryModel
