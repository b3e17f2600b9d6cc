"""The JSON formats users and other services exchange: scenario in, plan out (pydantic v2 models).

Conventions at this boundary: metres, seconds, compass headings in degrees (0 = north, 90 = east,
clockwise), times in seconds from the planning epoch. Every model forbids unknown fields, so a typo
is an error and not a silently ignored setting. Defaults are the paper's and equal the planner's
dataclass defaults (planner/problem.py; a test keeps them equal).

A segment is {"kind": "line", "length_m"} or {"kind": "arc", "length_m", "radius_m", "turn":
"left"|"right"}, in both formats. One model with a validator, rather than a tagged union, so that
error locations read "mother.route.segments[2].radius_m" with no union tag in the middle.

Several mother aircraft: a scenario gives `mothers: [{system_id, speed_m_s, route, service_time_s?,
committed_recovery_times_s?}, ...]` instead of `mother` (the simulator reads the same shape, sim/scenario.py, so
one file feeds both); `mother` alone is one mother, as it always was. Its plan then says, for each recovered
UAV, which mother recovers it (`mother_system_id`), and per mother her sequence, recovery times and completion
(`mothers`). The fields only a plan for `mothers` has are left out of the JSON of a plan for `mother`, so that one
is written as before, byte for byte.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ModelWrapValidatorHandler,
    SerializerFunctionWrapHandler,
    StrictInt,
    ValidationError,
    model_serializer,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from links.geodesy import DEFAULT_ORIGIN
from planner.fleet_problem import MAX_MOTHERS
from planner.homotopy import Homotopy
from planner.problem import MAX_COORDINATE_M, MAX_SPEED_M_S, MAX_TIME_LIMIT_S, MIN_SPEED_M_S, MIN_TURN_RADIUS_M

# The geodetic origin used when a scenario gives none: the project-wide default of links.geodesy
# (0 deg N, 0 deg E, 0 m), so the ground side and the simulator agree. Planning happens in the local
# plane and does not depend on it; the MAVLink side needs it, so real operations should give one.
DEFAULT_ORIGIN_LAT_DEG = DEFAULT_ORIGIN.lat_deg
DEFAULT_ORIGIN_LON_DEG = DEFAULT_ORIGIN.lon_deg
DEFAULT_ORIGIN_ALT_M = DEFAULT_ORIGIN.alt_m

MAX_UAV_ID = 2**31 - 1
MAX_SEGMENT_M = 4.0e7
# numpy's SeedSequence takes any non-negative integer (a negative one was a 500); int64 keeps seeds exact
# for JSON readers that hold integers in 64 bits.
MAX_SEED = 2**63 - 1
# Committed recovery times are seconds from the epoch; ten days either way is beyond any route.
MAX_TIME_S = 864_000.0

# A model dumped to JSON data (model_dump(mode="json")), or a JSON object read back: field names to any JSON value.
# What crosses to planner workers and what the store keeps; pydantic validates it on the way back.
JsonObject = dict[str, Any]

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Probability = Annotated[float, Field(ge=0, le=1)]
SegmentKind = Literal["line", "arc"]
TurnDirection = Literal["left", "right"]
HeadingDeg = Annotated[float, Field(ge=-360, le=360, description="compass degrees, 0 = north, clockwise")]
# Strict: true, "7" and 7.0 are not system ids. MAVLink system ids are one byte, and 0 means "everyone".
SystemId = Annotated[StrictInt, Field(ge=1, le=255, description="MAVLink system id, an integer from 1 to 255")]
# One of several mothers: 0 is MAVLink's broadcast address and 255 the ground station's by convention (as
# sim/scenario.py requires of them).
MotherSystemId = Annotated[
    StrictInt, Field(ge=1, le=254, description="the mother's MAVLink system id, an integer from 1 to 254")
]
# A UAV's id names it in plans and requests; it is its system id unless system_id is given. int32, so every
# JSON reader holds it exactly.
UavId = Annotated[
    StrictInt,
    Field(
        ge=1,
        le=MAX_UAV_ID,
        description="UAV id, an integer from 1 to 2147483647; "
        "also its MAVLink system id (1 to 255) unless system_id is given",
    ),
]
# The planner's local plane (planner.problem.MAX_COORDINATE_M): beyond 10 000 km the Dubins computations
# lose all precision, and the MAVLink side's local plane is far smaller (links.geodesy, 500 km).
CoordinateM = Annotated[
    float,
    Field(
        ge=-MAX_COORDINATE_M,
        le=MAX_COORDINATE_M,
        description="metres in the local plane, within 10 000 km of the origin",
    ),
]


def _airspeed(speed_m_s: float) -> float:
    if not MIN_SPEED_M_S <= speed_m_s <= MAX_SPEED_M_S:
        raise PydanticCustomError(
            "airspeed",
            f"must be an airspeed from {MIN_SPEED_M_S:g} to {MAX_SPEED_M_S:g} "
            "m/s: a value outside is a unit mistake (km/h? km/s?), not an aircraft",
        )
    return speed_m_s


def _turn_radius(radius_m: float) -> float:
    if radius_m < MIN_TURN_RADIUS_M:
        raise PydanticCustomError(
            "turn_radius",
            f"must be at least {MIN_TURN_RADIUS_M:g} m: below that the path computations lose their precision",
        )
    return radius_m


# Airspeeds outside 1-1000 m/s are unit mistakes (km/h, km/s), not aircraft; the planner refuses them too.
# gt=0 first, so that a zero or negative speed reads as such.
AirspeedMS = Annotated[
    float,
    Field(
        gt=0,
        description="airspeed in m/s, from 1 to 1000 (Mach 3)",
        json_schema_extra={"minimum": MIN_SPEED_M_S, "maximum": MAX_SPEED_M_S},
    ),
    AfterValidator(_airspeed),
]
TurnRadiusM = Annotated[
    float,
    Field(
        gt=0, le=MAX_COORDINATE_M, description="metres, at least 1", json_schema_extra={"minimum": MIN_TURN_RADIUS_M}
    ),
    AfterValidator(_turn_radius),
]
# A segment longer than the Earth's circumference is a unit mistake, not a route.
SegmentLengthM = Annotated[float, Field(ge=0, le=MAX_SEGMENT_M, description="metres, at most 40 000 km")]


def field_error(relative_field: str, message: str) -> PydanticCustomError:
    """An error whose message names a field below the validated model (e.g. 'uavs[3].id').

    Pydantic locates errors from model validators at the model itself; the relative field rides in
    the error context so scenario_io can print the full path.
    """
    return PydanticCustomError("invalid_field", message, {"field": relative_field})


class StrictModel(BaseModel):
    # allow_inf_nan=False: Python's json module reads NaN and Infinity, which are never valid here.
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def _without(data: Any, names: Iterable[str]) -> Any:
    """The serialized model `data` (a dict) without the fields `names`."""
    if isinstance(data, dict):
        for name in names:
            data.pop(name, None)
    return data


class PoseModel(StrictModel):
    east_m: float
    north_m: float
    heading_deg: HeadingDeg


class LocalPoseModel(PoseModel):
    """A pose given as input (a route's start): within the planner's local plane."""

    # A PoseModel (a path's start, made in Python) is accepted, and checked, field by field.
    model_config = ConfigDict(from_attributes=True)

    east_m: CoordinateM
    north_m: CoordinateM


def _segment_json_schema(schema: dict[str, Any]) -> None:
    """Publish a segment as what it is, a line or an arc, each with exactly its fields (the model itself is one
    class with a validator, so that errors name 'segments[2].radius_m' rather than a union tag)."""
    properties = schema.pop("properties")
    schema.pop("required", None)
    schema.pop("additionalProperties", None)
    schema.pop("type", None)
    radius = next(option for option in properties["radius_m"]["anyOf"] if option.get("type") == "number")
    nothing = {"type": "null"}
    schema["oneOf"] = [
        {
            "type": "object",
            "additionalProperties": False,
            "required": ["kind", "length_m"],
            "properties": {
                "kind": {"const": "line"},
                "length_m": properties["length_m"],
                "radius_m": nothing,
                "turn": nothing,
            },
        },
        {
            "type": "object",
            "additionalProperties": False,
            "required": ["kind", "length_m", "radius_m", "turn"],
            "properties": {
                "kind": {"const": "arc"},
                "length_m": properties["length_m"],
                "radius_m": radius,
                "turn": {"enum": ["left", "right"]},
            },
        },
    ]


class SegmentModel(StrictModel):
    model_config = ConfigDict(json_schema_extra=_segment_json_schema)

    kind: SegmentKind
    length_m: NonNegativeFloat
    radius_m: PositiveFloat | None = Field(default=None, description="arcs only")
    turn: TurnDirection | None = Field(default=None, description="arcs only")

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


class RouteSegmentModel(SegmentModel):
    """A segment given as input (a route's): at most 40 000 km long."""

    model_config = ConfigDict(from_attributes=True, json_schema_extra=_segment_json_schema)

    length_m: SegmentLengthM


class RouteModel(StrictModel):
    """A path: a start pose, then segments flown one after the other."""

    start: LocalPoseModel
    segments: list[RouteSegmentModel]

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
    alt_m: float = Field(
        default=DEFAULT_ORIGIN_ALT_M, ge=-500, le=20000, description="altitude above mean sea level, -500 to 20000 m"
    )


class UavParametersModel(StrictModel):
    """What every UAV of the swarm shares."""

    speed_m_s: AirspeedMS = 100.0
    turn_radius_m: TurnRadiusM = 2000.0


class MotherModel(StrictModel):
    speed_m_s: AirspeedMS = 150.0
    route: MotherRouteModel
    system_id: SystemId | None = None


ServiceTimeS = Annotated[float, Field(gt=0, le=86400, description="seconds, at most a day")]
# Recoveries a mother is committed to outside a scenario, in s from its epoch (a live replan's).
CommittedTimesS = list[Annotated[float, Field(ge=-MAX_TIME_S, le=MAX_TIME_S)]]
MAX_COMMITTED_RECOVERIES = 10_000


class FleetMotherModel(StrictModel):
    """One of several mother aircraft (a scenario's `mothers`), in the shape the simulator reads too."""

    system_id: MotherSystemId
    speed_m_s: AirspeedMS = 150.0
    route: MotherRouteModel
    service_time_s: ServiceTimeS | None = Field(default=None, description="hers; default recovery.service_time_s")
    committed_recovery_times_s: CommittedTimesS = Field(
        default_factory=list,
        max_length=MAX_COMMITTED_RECOVERIES,
        description="s from the epoch: recoveries she is committed to outside this scenario (a live replan keeps "
        "the UAVs on final approach to her); none of hers here comes within her service time of one of them",
    )

    @model_serializer(mode="wrap")
    def _no_null_service_time(self, handler: SerializerFunctionWrapHandler) -> Any:
        # Left out rather than null: the simulator reads a null service time as a mistake. No committed
        # recoveries are left out too, so that a scenario without them is written as before.
        data = handler(self)
        empty = ["service_time_s"] if self.service_time_s is None else []
        if not self.committed_recovery_times_s:
            empty.append("committed_recovery_times_s")
        return _without(data, empty)


class RecoveryModel(StrictModel):
    """J = alpha f1/N + beta tau f1/t_N (Eq. 10). Both ratios are in [0, 1] (t_N, the completion time, is at
    least f1 service times), so J is in [0, 1] exactly when alpha + beta <= 1."""

    service_time_s: ServiceTimeS = 60.0
    sample_spacing_m: Annotated[float, Field(gt=0, le=MAX_SEGMENT_M)] = 100.0
    alpha: Annotated[float, Field(ge=0, le=1, description="weight of the recovered fraction; alpha + beta <= 1")] = 0.5
    beta: Annotated[float, Field(ge=0, le=1, description="weight of the recovery rate; alpha + beta <= 1")] = 0.5
    safe_separation_m: Annotated[float, Field(ge=0, le=1e6, description="metres, at most 1000 km")] = 500.0

    @model_validator(mode="after")
    def _check_weights(self) -> RecoveryModel:
        if self.alpha + self.beta <= 0:
            raise field_error("alpha", "alpha + beta must be positive")
        # A tolerance of a few ulps, so that weights written as 0.7 and 0.3 pass.
        if self.alpha + self.beta > 1 + 1e-9:
            raise field_error(
                "alpha",
                f"alpha + beta must be at most 1, so that J stays in [0, 1]; got {self.alpha:g} + {self.beta:g}",
            )
        return self


class UavStateModel(StrictModel):
    """One UAV at the planning epoch."""

    id: UavId
    east_m: CoordinateM
    north_m: CoordinateM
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
    seed: Annotated[int, Field(ge=0, le=MAX_SEED, description="a non-negative integer below 2^63")] = 0
    exact_max_uavs: Annotated[int, Field(ge=0, le=24)] = 20
    time_limit_s: Annotated[
        float,
        Field(
            gt=0,
            le=MAX_TIME_LIMIT_S,
            description="the order search stops here with the best order found so far (it is anytime)",
        ),
    ] = 5.0

    @model_validator(mode="after")
    def _check_elite(self) -> SolverModel:
        if self.elite >= self.population:
            raise field_error("elite", f"must be below population ({self.population}), got {self.elite}")
        return self


def _duplicate_uav_id(uavs: Any) -> PydanticCustomError | None:
    """The error for the first repeated UAV id in a list of UAV entries (raw or validated), if any."""
    if not isinstance(uavs, list):
        return None
    first_index_of_id: dict[Any, int] = {}
    for index, uav in enumerate(uavs):
        uav_id = uav.get("id") if isinstance(uav, dict) else None
        if not isinstance(uav_id, int) or isinstance(uav_id, bool):
            continue
        if uav_id in first_index_of_id:
            return field_error(
                f"uavs[{index}].id", f"duplicate UAV id {uav_id} (also uavs[{first_index_of_id[uav_id]}].id)"
            )
        first_index_of_id[uav_id] = index
    return None


def _mother_blocks_error(document: Any) -> PydanticCustomError | None:
    """The error for a raw scenario with both `mother` and `mothers`, or with neither, if so."""
    if not isinstance(document, dict):
        return None
    if "mother" in document and "mothers" in document:
        return field_error(
            "mothers", "give either `mother` (one mother aircraft) or `mothers` (a list of them), not both"
        )
    if document.get("mother") is None and document.get("mothers") is None:
        return field_error(
            "mother", "required field is missing: give `mother` (one mother aircraft) or `mothers` (a list of them)"
        )
    return None


class ScenarioModel(StrictModel):
    """Everything the planner needs: the swarm at the epoch, the mother's route (or the mothers'), parameters."""

    name: Annotated[str, Field(max_length=200)] = ""
    description: Annotated[str, Field(max_length=10_000)] = ""
    origin: OriginModel = Field(default_factory=OriginModel)
    uav: UavParametersModel = Field(default_factory=UavParametersModel)
    mother: MotherModel | None = Field(default=None, description="the mother aircraft; or give `mothers`")
    mothers: list[FleetMotherModel] | None = Field(
        default=None,
        min_length=1,
        max_length=MAX_MOTHERS,
        description=f"several mother aircraft (at most {MAX_MOTHERS}) sharing the recovery, instead of `mother`",
    )
    recovery: RecoveryModel = Field(default_factory=RecoveryModel)
    uavs: list[UavStateModel]
    solver: SolverModel = Field(default_factory=SolverModel)
    committed_recovery_times_s: CommittedTimesS = Field(
        default_factory=list,
        max_length=MAX_COMMITTED_RECOVERIES,
        description="s from the epoch: recoveries the mother is committed to outside this scenario (a replan keeps "
        "the UAVs on final approach); no recovery here comes within the service time of one of them",
    )
    # Faults for the simulator to inject (sim.faults, checked by `recovery sim`); the planner plans without them.
    events: list[dict[str, Any]] | None = Field(
        default=None, max_length=10_000, description="simulator fault events (recovery sim); ignored by the planner"
    )
    # The air mass the simulator flies in (sim.scenario checks it, `recovery sim`); the planner plans in calm air.
    wind: dict[str, Any] | None = Field(
        default=None, description="steady wind and gusts for the simulator (recovery sim); ignored by the planner"
    )

    @model_validator(mode="wrap")
    @classmethod
    def _duplicates_reported_with_other_errors(
        cls, data: Any, handler: ModelWrapValidatorHandler[ScenarioModel]
    ) -> ScenarioModel:
        """A duplicate UAV id, and a missing (or doubled) mother block, are named beside the other errors, not only
        once they are fixed: the after validator below runs only on a document that is otherwise valid."""
        mother_blocks = _mother_blocks_error(data)
        try:
            scenario = handler(data)
        except ValidationError as error:
            duplicate = _duplicate_uav_id(data.get("uavs") if isinstance(data, dict) else None)
            found = [issue for issue in (mother_blocks, duplicate) if issue is not None]
            if not found:
                raise
            kept: list[InitErrorDetails] = [
                {
                    "type": PydanticCustomError(
                        d["type"], d["msg"].replace("{", "{{").replace("}", "}}"), d.get("ctx")
                    ),
                    "loc": d["loc"],
                    "input": d["input"],
                }
                for d in error.errors()
            ]
            kept.extend({"type": issue, "loc": (), "input": data} for issue in found)
            raise ValidationError.from_exception_data(error.title, kept) from None
        if mother_blocks is not None:
            raise mother_blocks
        return scenario

    @model_serializer(mode="wrap")
    def _only_the_mother_blocks_given(self, handler: SerializerFunctionWrapHandler) -> Any:
        # `mother` or `mothers`, never the other as null: the simulator refuses a document naming both.
        return _without(handler(self), [name for name in ("mother", "mothers") if getattr(self, name) is None])

    @model_validator(mode="after")
    def _check_swarm(self) -> ScenarioModel:
        if not self.uavs:
            raise field_error("uavs", "the swarm is empty: give at least one UAV")
        duplicate = _duplicate_uav_id([uav.model_dump() for uav in self.uavs])
        if duplicate is not None:
            raise duplicate
        if self.solver.method == "exact" and len(self.uavs) > self.solver.exact_max_uavs:
            # The subset DP needs 2^N * N memory: refuse here rather than exhaust the machine.
            raise field_error(
                "solver.method",
                f"'exact' is limited to solver.exact_max_uavs = "
                f"{self.solver.exact_max_uavs} UAVs and this swarm has {len(self.uavs)}: use 'auto' "
                f"or 'ga', or raise solver.exact_max_uavs (at most 24)",
            )
        used_system_ids: dict[int, str] = {}
        owners = [(f"uavs[{i}].system_id", u.system_id) for i, u in enumerate(self.uavs)]
        if self.mother is not None:
            owners.append(("mother.system_id", self.mother.system_id))
        for owner, system_id in owners:
            if system_id is None:
                continue
            if system_id in used_system_ids:
                other = used_system_ids[system_id]
                raise field_error(owner, f"system id {system_id} is also used by {other}")
            used_system_ids[system_id] = owner
        if self.mothers is not None:
            self._check_mothers(self.mothers)
        return self

    def _check_mothers(self, mothers: list[FleetMotherModel]) -> None:
        # A UAV's MAVLink system id is its id when it gives none (gcs.convert.system_id_of), and the simulator
        # flies every UAV as its id: a mother may have neither, or the vehicles could not be told apart.
        uav_system_ids: dict[int, str] = {}
        for index, uav in enumerate(self.uavs):
            if uav.system_id is not None:
                uav_system_ids.setdefault(uav.system_id, f"uavs[{index}].system_id")
            uav_system_ids.setdefault(uav.id, f"uavs[{index}].id")
        mother_fields: dict[int, str] = {}
        for index, mother in enumerate(mothers):
            field = f"mothers[{index}].system_id"
            if mother.system_id in mother_fields:
                raise field_error(
                    field,
                    f"system id {mother.system_id} is also {mother_fields[mother.system_id]}: each mother needs her "
                    "own",
                )
            if mother.system_id in uav_system_ids:
                raise field_error(
                    field, f"system id {mother.system_id} is also used by {uav_system_ids[mother.system_id]}"
                )
            mother_fields[mother.system_id] = field
        if self.committed_recovery_times_s:
            raise field_error(
                "committed_recovery_times_s",
                "recoveries committed outside the scenario are the single `mother` block's (a live replan's); "
                "with `mothers` give each mother hers, as mothers[i].committed_recovery_times_s",
            )


# ---------------------------------------------------------------- plan


class PathModel(StrictModel):
    """A UAV's planned path: the route format plus its length and how it was made.

    Its length is V * recovery_time_s (the sum of the segment lengths, repeated for readers).
    """

    start: PoseModel
    segments: list[SegmentModel]
    length_m: NonNegativeFloat
    homotopy: Homotopy | None = Field(
        default=None, description="the construction that made the length: 'dubins' (none needed), '1', '2', '3'"
    )
    base_word: str | None = Field(default=None, description="the Dubins word the path stretches, e.g. 'LSR'")


def _given_only(model: BaseModel, data: Any, names: Iterable[str]) -> Any:
    """The serialized `data` of `model` without those of `names` that were not given (set) when it was made."""
    return _without(data, [name for name in names if name not in model.model_fields_set])


TimeWindow = tuple[float, float]


class UavPlanModel(StrictModel):
    # Only a plan for several mothers (scenario `mothers`) has these: left out of the others' JSON.
    SEVERAL_MOTHERS_FIELDS: ClassVar[tuple[str, ...]] = ("mother_system_id", "windows_by_mother_s")

    id: int
    system_id: SystemId | None = None
    mother_system_id: int | None = Field(
        default=None, description="several mothers: the system id of the mother recovering it; null if none does"
    )
    recovered: bool
    reason: str | None = Field(default=None, description="why the UAV is not recovered; null when it is")
    windows_s: list[TimeWindow] = Field(
        description="recovery time windows [start_s, end_s]; with several mothers those on its mother's route "
        "(not recovered: on every mother's route, in time order)"
    )
    windows_by_mother_s: list[list[TimeWindow]] | None = Field(
        default=None, description="several mothers: its windows on each mother's route, in the order of `mothers`"
    )
    start: PoseModel = Field(description="the UAV's pose at the planning epoch")
    recovery_time_s: float | None = None
    recovery_pose: PoseModel | None = None
    path: PathModel | None = None

    @model_serializer(mode="wrap")
    def _several_mothers_fields_when_given(self, handler: SerializerFunctionWrapHandler) -> Any:
        return _given_only(self, handler(self), self.SEVERAL_MOTHERS_FIELDS)


# planner.result.SolverStatus's values (mypy checks gcs.convert's use of them against these).
SolverStatusName = Literal["optimal", "feasible", "infeasible"]


class SolverReportModel(StrictModel):
    method: str
    status: SolverStatusName
    runtime_s: NonNegativeFloat
    generations_run: int = 0
    upper_bound: float | None = Field(default=None, description="proven bound on the objective, if known")
    gap: float | None = Field(default=None, description="upper_bound - objective: 0 when proven optimal")
    relative_gap: float | None = Field(default=None, description="gap / upper_bound")
    time_limited: bool = Field(
        default=False, description="solver.time_limit_s stopped the search with the best order found so far"
    )
    note: str = ""


class PlanMotherModel(FleetMotherModel):
    """One mother's part of a plan for several: her scenario entry (service time filled in), then her recoveries."""

    service_time_s: ServiceTimeS
    recovered: int = Field(ge=0, description="number of UAVs she recovers")
    sequence: list[int] = Field(description="the UAV ids she recovers, in recovery order")
    recovery_times_s: list[float] = Field(description="their recovery times, parallel to sequence")
    completion_time_s: NonNegativeFloat = Field(description="her last recovery plus her service time; 0 if none")


class MotherApproachModel(StrictModel):
    """A recovered UAV's closest approach to a mother it does not join, within the safe separation."""

    uav_id: int
    mother_system_id: int
    distance_m: NonNegativeFloat
    time_s: float


class RouteProximityModel(StrictModel):
    """Two mothers whose routes, flown as planned, come within the safe separation of each other."""

    mother_system_ids: tuple[int, int]
    distance_m: NonNegativeFloat
    time_s: float


class PlanModel(StrictModel):
    """The recovery plan, with the scenario parameters needed to fly it, so the file stands alone.

    A plan for `mothers` has `mothers` (with their routes and recoveries) and no `mother`, and the fields of
    SEVERAL_MOTHERS_FIELDS; a plan for `mother` has none of them, in its JSON as in the format before them."""

    SEVERAL_MOTHERS_FIELDS: ClassVar[tuple[str, ...]] = (
        "mother_conflicts",
        "min_mother_separation_m",
        "route_warnings",
        "mothers",
    )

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
        "false: no schedule could, do not fly this plan as is (null: not recorded)",
    )
    mother_conflicts: list[MotherApproachModel] | None = Field(
        default=None, description="several mothers: recovered UAVs within the safe separation of a mother not theirs"
    )
    min_mother_separation_m: NonNegativeFloat | None = Field(
        default=None,
        description="several mothers: closest approach of a UAV to a mother it does not join (null: infinite)",
    )
    route_warnings: list[RouteProximityModel] | None = Field(
        default=None, description="several mothers: pairs of mothers whose routes come within the safe separation"
    )
    uavs: list[UavPlanModel]
    origin: OriginModel
    uav: UavParametersModel
    mother: MotherModel | None = Field(default=None, description="the mother (a plan for one); absent with `mothers`")
    mothers: list[PlanMotherModel] | None = Field(
        default=None, description="several mothers: each with her route, her sequence and her completion"
    )
    recovery: RecoveryModel

    @model_validator(mode="after")
    def _check_mother_blocks(self) -> PlanModel:
        if (self.mother is None) == (self.mothers is None):
            raise field_error("mothers", "a plan has either `mother` (one mother) or `mothers`, not both or neither")
        return self

    @model_serializer(mode="wrap")
    def _several_mothers_fields_when_given(self, handler: SerializerFunctionWrapHandler) -> Any:
        return _given_only(self, handler(self), ("mother", *self.SEVERAL_MOTHERS_FIELDS))

    @property
    def mothers_listed(self) -> bool:
        """Planned for `mothers` (even a list of one): each UAV names its mother."""
        return self.mothers is not None
