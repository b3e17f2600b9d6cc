"""A study spec (JSON) read into a validated Study, and expanded into its runs in a stable order.

The format (file names are relative to the spec file):

    {"name": "table6",
     "scenarios": [{"name": "swarm10_straight", "file": "swarm10_straight.json"},
                   {"name": "gen50", "generated": {"uav_count": 50, "seeds": {"start": 0, "count": 10}}},
                   {"name": "m10_jitter", "perturbed": {"file": "swarm10_maneuvering.json", "position_sigma_m": 500,
                                                        "heading_sigma_deg": 5, "seeds": {"start": 0, "count": 20}}}],
     "methods": [{"name": "ga", "solver": {"method": "ga"}}, {"name": "auto", "solver": {"method": "auto"}}],
     "seeds": {"start": 0, "count": 100},
     "batch_target_s": 5.0}

A method's `solver` is a scenario's solver block (gcs.schemas.SolverModel, the paper's Table 5 by default): it
replaces the scenario file's own, and each run's solver seed is one of `seeds`. A generated or perturbed family
expands to instances "<name>#<instance seed>"; a file is one instance, named by its `name`.

Every mistake is one InvalidStudySpecError listing "field: message" lines, as scenarios' are, with the scenario
files' own problems under the field that names the file ("scenarios[2].perturbed.file: ...").
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Annotated, Any

from pydantic import Field, ValidationError, model_validator

from gcs.scenario_io import (
    DocumentError,
    FieldIssue,
    InvalidScenarioError,
    load_scenario,
    read_json_file,
    validation_issues,
)
from gcs.schemas import MAX_SEED, ScenarioModel, SolverModel, StrictModel, field_error
from gcs.study.scenarios import (
    FileInstance,
    GeneratedInstance,
    PerturbedInstance,
    ScenarioInstance,
    scenario_uav_count,
)

# A spec is a few kilobytes; this leaves room and refuses a huge file before it is read.
MAX_SPEC_BYTES = 2**20
# The planner's default cap on N (planner.limits), and gcs.synthetic's reach.
MAX_GENERATED_UAVS = 2000
# A study beyond a million runs is a typo in a count, not an experiment this command should start.
MAX_RUNS = 1_000_000
# Far beyond any jitter that keeps a scenario's geometry (its swarm spans a few hundred km).
MAX_POSITION_SIGMA_M = 1_000_000.0

Name = Annotated[
    str,
    Field(
        min_length=1,
        max_length=100,
        pattern=r"^[^#,\s]([^#,]*[^#,\s])?$",
        description="no '#' (it separates a family's name from its instance seed) and no ',' (results.csv)",
    ),
]


class SeedRangeModel(StrictModel):
    """Seeds start, start + 1, ..., start + count - 1."""

    start: Annotated[int, Field(ge=0, le=MAX_SEED)] = 0
    count: Annotated[int, Field(ge=1, le=MAX_RUNS, description="at least one seed")]

    @model_validator(mode="after")
    def _last_seed_in_range(self) -> SeedRangeModel:
        if self.start + self.count - 1 > MAX_SEED:
            raise field_error("count", f"the last seed, start + count - 1, must be at most {MAX_SEED}")
        return self

    def values(self) -> range:
        return range(self.start, self.start + self.count)


class GeneratedFamilyModel(StrictModel):
    """Swarms of gcs.synthetic (the planner's scaling generator), one per instance seed."""

    uav_count: Annotated[int, Field(ge=1, le=MAX_GENERATED_UAVS)]
    seeds: SeedRangeModel


class PerturbedFamilyModel(StrictModel):
    """A scenario file with its UAVs' positions and headings jittered (gcs.study.scenarios.perturb_scenario)."""

    file: Annotated[str, Field(min_length=1)]
    position_sigma_m: Annotated[float, Field(ge=0, le=MAX_POSITION_SIGMA_M)]
    heading_sigma_deg: Annotated[float, Field(ge=0, le=360)]
    seeds: SeedRangeModel


class ScenarioFamilyModel(StrictModel):
    """One of `file`, `generated` or `perturbed`."""

    name: Name
    file: Annotated[str, Field(min_length=1)] | None = None
    generated: GeneratedFamilyModel | None = None
    perturbed: PerturbedFamilyModel | None = None

    @model_validator(mode="after")
    def _exactly_one_source(self) -> ScenarioFamilyModel:
        given = [kind for kind in ("file", "generated", "perturbed") if getattr(self, kind) is not None]
        if len(given) != 1:
            found = " and ".join(given) if given else "none"
            raise field_error("file", f"give exactly one of `file`, `generated` or `perturbed` (got {found})")
        return self


class MethodModel(StrictModel):
    name: Name
    solver: SolverModel = Field(default_factory=SolverModel)

    @model_validator(mode="after")
    def _seed_from_the_study(self) -> MethodModel:
        if "seed" in self.solver.model_fields_set:
            raise field_error("solver.seed", "each run's seed comes from the study's `seeds`: leave it out here")
        return self


class StudySpecModel(StrictModel):
    name: Annotated[str, Field(max_length=200)] = ""
    scenarios: Annotated[list[ScenarioFamilyModel], Field(min_length=1)]
    methods: Annotated[list[MethodModel], Field(min_length=1)]
    seeds: SeedRangeModel
    batch_target_s: Annotated[
        float, Field(gt=0, le=3600, description="aim for tasks of about this long (gcs.study.batching)")
    ] = 5.0

    @model_validator(mode="after")
    def _unique_names(self) -> StudySpecModel:
        for kind, names in (
            ("scenarios", [family.name for family in self.scenarios]),
            ("methods", [method.name for method in self.methods]),
        ):
            first_index: dict[str, int] = {}
            for index, name in enumerate(names):
                if name in first_index:
                    raise field_error(
                        f"{kind}[{index}].name", f"duplicate name {name!r} (also {kind}[{first_index[name]}])"
                    )
                first_index[name] = index
        return self


class InvalidStudySpecError(DocumentError):
    """A study spec that cannot be run, each issue naming its field (e.g. "seeds.count: ...")."""

    def __init__(self, source: str, issues: list[FieldIssue]):
        super().__init__(source, issues, "study spec")


@dataclass(frozen=True, slots=True, order=True)
class RunKey:
    """What identifies a run: the unit of resume and of "every row once"."""

    scenario: str
    method: str
    seed: int


@dataclass(frozen=True, slots=True)
class Method:
    name: str
    solver: SolverModel


@dataclass(frozen=True, slots=True)
class Run:
    """One plan of the study: a scenario instance, a method, and the solver seed."""

    instance: ScenarioInstance
    method: Method
    seed: int

    @property
    def key(self) -> RunKey:
        return RunKey(self.instance.name, self.method.name, self.seed)

    @property
    def cost_group(self) -> tuple[str, str]:
        """Runs that cost about the same: one family (one N) and one method (gcs.study.batching)."""
        return (self.instance.family, self.method.name)

    def solver(self) -> SolverModel:
        return self.method.solver.model_copy(update={"seed": self.seed})


@dataclass(frozen=True, slots=True)
class Study:
    """A validated spec with its scenario files read: what gcs.study.runner runs."""

    name: str
    source: str
    digest: str  # the spec and its scenario files' content (spec_digest); a study directory holds one
    batch_target_s: float
    instances: tuple[ScenarioInstance, ...]
    methods: tuple[Method, ...]
    seeds: tuple[int, ...]

    def runs(self) -> Iterator[Run]:
        """Every run, in the study's stable order: scenario instances in the spec's order (a family's by
        instance seed), then methods in the spec's order, then seeds ascending. results.csv keeps it."""
        for instance in self.instances:
            for method in self.methods:
                for seed in self.seeds:
                    yield Run(instance, method, seed)

    @property
    def run_count(self) -> int:
        return len(self.instances) * len(self.methods) * len(self.seeds)


def load_study(path: str | FilePath) -> Study:
    """Read, validate and resolve a study spec.

    Parameters
    ----------
    path
        The spec file (JSON, the format of this module's docstring); scenario files are relative to it.

    Returns
    -------
    Study
        The scenario instances (files read and validated), methods and seeds, and the spec's digest.

    Raises
    ------
    InvalidStudySpecError
        Every problem found, one "field: message" per line: the spec's own (unknown method, seeds.count 0,
        duplicate names) and its scenario files' (missing, invalid), the latter under the field naming the file.

    Examples
    --------
    >>> import json, pathlib, tempfile
    >>> spec = {"scenarios": [{"name": "gen8", "generated": {"uav_count": 8, "seeds": {"count": 2}}}],
    ...         "methods": [{"name": "auto", "solver": {"method": "auto"}}], "seeds": {"count": 3}}
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     spec_path = pathlib.Path(folder, "spec.json")
    ...     _ = spec_path.write_text(json.dumps(spec))
    ...     study = load_study(spec_path)
    >>> study.run_count, [run.key.scenario for run in study.runs()][:4]
    (6, ['gen8#0', 'gen8#0', 'gen8#0', 'gen8#1'])
    """
    source = str(path)
    try:
        document = read_json_file(path, "study spec", MAX_SPEC_BYTES)
    except DocumentError as error:
        raise InvalidStudySpecError(error.source, list(error.issues)) from None
    model = parse_spec(document, source)
    folder = FilePath(path).parent
    scenarios, issues = _read_scenario_files(model, folder)
    issues += _method_issues(model, scenarios)
    run_count = _instance_count(model) * len(model.methods) * model.seeds.count
    if run_count > MAX_RUNS:
        issues.append(FieldIssue("seeds.count", f"the study would have {run_count} runs; at most {MAX_RUNS}"))
    if issues:
        raise InvalidStudySpecError(source, issues)
    return Study(
        name=model.name,
        source=source,
        digest=spec_digest(model, scenarios),
        batch_target_s=model.batch_target_s,
        instances=tuple(_instances(model, scenarios)),
        methods=tuple(Method(method.name, method.solver) for method in model.methods),
        seeds=tuple(model.seeds.values()),
    )


def parse_spec(document: Any, source: str = "<study spec>") -> StudySpecModel:
    """Validate decoded JSON as a spec (no files read): InvalidStudySpecError naming each field."""
    if not isinstance(document, dict):
        raise InvalidStudySpecError(source, [FieldIssue("", "the study spec must be a JSON object")])
    try:
        return StudySpecModel.model_validate(document)
    except ValidationError as error:
        raise InvalidStudySpecError(source, validation_issues(error)) from None


def _file_field(index: int, family: ScenarioFamilyModel) -> tuple[str, str]:
    """The spec field naming a family's scenario file, and the file name."""
    if family.perturbed is not None:
        return f"scenarios[{index}].perturbed.file", family.perturbed.file
    assert family.file is not None
    return f"scenarios[{index}].file", family.file


def _read_scenario_files(model: StudySpecModel, folder: FilePath) -> tuple[dict[str, ScenarioModel], list[FieldIssue]]:
    """Each file or perturbed family's scenario, by family name; a file's problems under its field."""
    scenarios: dict[str, ScenarioModel] = {}
    issues: list[FieldIssue] = []
    for index, family in enumerate(model.scenarios):
        if family.generated is not None:
            continue
        field, file_name = _file_field(index, family)
        try:
            scenarios[family.name] = load_scenario(folder / file_name)
        except InvalidScenarioError as error:
            issues += [FieldIssue(field, f"{file_name}: {issue}") for issue in error.issues]
    return scenarios, issues


def _family_uav_count(family: ScenarioFamilyModel, scenarios: dict[str, ScenarioModel]) -> int | None:
    if family.generated is not None:
        return family.generated.uav_count
    scenario = scenarios.get(family.name)
    return None if scenario is None else scenario_uav_count(scenario)


def _method_issues(model: StudySpecModel, scenarios: dict[str, ScenarioModel]) -> list[FieldIssue]:
    """An exact method on a scenario beyond its size: refused here, before hours of a study are spent."""
    issues = []
    for index, method in enumerate(model.methods):
        if method.solver.method != "exact":
            continue
        for family in model.scenarios:
            uav_count = _family_uav_count(family, scenarios)
            if uav_count is not None and uav_count > method.solver.exact_max_uavs:
                issues.append(
                    FieldIssue(
                        f"methods[{index}].solver.method",
                        f"exact solves at most solver.exact_max_uavs = {method.solver.exact_max_uavs} UAVs, and "
                        f"scenario {family.name!r} has {uav_count}: use auto there, or drop the scenario",
                    )
                )
    return issues


def _instance_count(model: StudySpecModel) -> int:
    count = 0
    for family in model.scenarios:
        seeds = family.generated.seeds if family.generated else family.perturbed.seeds if family.perturbed else None
        count += 1 if seeds is None else seeds.count
    return count


def _instances(model: StudySpecModel, scenarios: dict[str, ScenarioModel]) -> Iterator[ScenarioInstance]:
    for family in model.scenarios:
        if family.generated is not None:
            for seed in family.generated.seeds.values():
                yield GeneratedInstance(f"{family.name}#{seed}", family.name, family.generated.uav_count, seed)
        elif family.perturbed is not None:
            for seed in family.perturbed.seeds.values():
                yield PerturbedInstance(
                    f"{family.name}#{seed}",
                    family.name,
                    scenarios[family.name],
                    family.perturbed.position_sigma_m,
                    family.perturbed.heading_sigma_deg,
                    seed,
                )
        else:
            yield FileInstance(family.name, family.name, scenarios[family.name])


def spec_digest(model: StudySpecModel, scenarios: dict[str, ScenarioModel]) -> str:
    """SHA-256 of what decides the study's rows: the spec (less batch_target_s, which only groups runs into
    tasks) and the content of its scenario files (so an edited file is a different study, a moved one is not)."""
    spec = model.model_dump(mode="json", exclude={"batch_target_s"})
    files = {name: scenario.model_dump(mode="json") for name, scenario in sorted(scenarios.items())}
    text = json.dumps({"spec": spec, "scenario_files": files}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
