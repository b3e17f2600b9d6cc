"""Reading a scenario file into a validated model and a planner problem, with errors that name fields.

Every user mistake (missing file, bad JSON, schema violation, a value the planner rejects) becomes one
ScenarioError listing "field: message" lines such as "uavs[3].id: duplicate UAV id 7".
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

from pydantic import ValidationError

from gcs.convert import scenario_field, scenario_to_problem
from gcs.schemas import ScenarioModel
from planner.errors import ProblemError
from planner.limits import PlannerLimits
from planner.problem import RecoveryProblem

# Friendlier words for pydantic's commonest error types.
_MESSAGES = {
    "extra_forbidden": "unknown field (check the spelling; see the scenario format)",
    "missing": "required field is missing",
}


@dataclass(frozen=True, slots=True)
class FieldIssue:
    field: str        # e.g. "uavs[3].id"; "" for the document as a whole
    message: str

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


class ScenarioError(ValueError):
    """A scenario that cannot be planned. `issues` lists every problem found, each naming its field."""

    def __init__(self, source: str, issues: list[FieldIssue]):
        self.source = source
        self.issues = tuple(issues)
        lines = "\n".join(f"  {issue}" for issue in self.issues)
        super().__init__(f"invalid scenario {source}:\n{lines}")

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(issue.field for issue in self.issues)


def format_location(location: tuple[str | int, ...]) -> str:
    """('uavs', 3, 'id') -> 'uavs[3].id'."""
    text = ""
    for part in location:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text


def _join_fields(base: str, relative: str) -> str:
    if not base:
        return relative
    return base + relative if relative.startswith("[") else f"{base}.{relative}"


def validation_issues(error: ValidationError) -> list[FieldIssue]:
    issues = []
    for detail in error.errors():
        field = format_location(tuple(detail["loc"]))
        context = detail.get("ctx") or {}
        if "field" in context:
            # Our model validators name the offending field relative to the model they check.
            field = _join_fields(field, context["field"])
        message = _MESSAGES.get(detail["type"], detail["msg"])
        if detail["type"] not in ("missing", "invalid_field") and "input" in detail:
            message += f" (got {json.dumps(detail['input'], default=str)[:60]})"
        issues.append(FieldIssue(field, message))
    return issues


def parse_scenario(data: Any, source: str = "<scenario>") -> ScenarioModel:
    """Validate already-decoded JSON data."""
    if not isinstance(data, dict):
        issue = FieldIssue("", f"the scenario must be a JSON object, got {type(data).__name__}")
        raise ScenarioError(source, [issue])
    try:
        return ScenarioModel.model_validate(data)
    except ValidationError as error:
        raise ScenarioError(source, validation_issues(error)) from None


def load_scenario(path: str | FilePath) -> ScenarioModel:
    source = str(path)
    try:
        text = FilePath(path).read_text(encoding="utf-8")
    except OSError as error:
        issue = FieldIssue("", f"cannot read the file: {error.strerror or error}")
        raise ScenarioError(source, [issue]) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        issue = FieldIssue("", f"not valid JSON: {error.msg} at line {error.lineno} column {error.colno}")
        raise ScenarioError(source, [issue]) from None
    return parse_scenario(data, source)


def problem_error_issue(error: ProblemError) -> FieldIssue:
    """A planner ProblemError in the scenario's field names."""
    return FieldIssue(scenario_field(error.field), error.message)


def to_problem(scenario: ScenarioModel, source: str = "<scenario>",
               limits: PlannerLimits | None = None) -> RecoveryProblem:
    try:
        return scenario_to_problem(scenario, limits)
    except ProblemError as error:
        raise ScenarioError(source, [problem_error_issue(error)]) from None


def load_problem(path: str | FilePath) -> tuple[ScenarioModel, RecoveryProblem]:
    """The validated scenario at path and the planner problem it describes."""
    scenario = load_scenario(path)
    return scenario, to_problem(scenario, str(path))
