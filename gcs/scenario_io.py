"""Reading a scenario file into a validated model and a planner problem, with errors that name fields.

Every user mistake (missing file, bad JSON, schema violation, a value the planner rejects) becomes one
InvalidScenarioError listing "field: message" lines such as "uavs[3].id: duplicate UAV id 7".

Hostile files are refused the same way, before pydantic or the planner see them, because Python's own
JSON reader turns them into exceptions that are not user errors:
- a file over MAX_SCENARIO_BYTES (read no further than that, so a FIFO or /dev/zero cannot exhaust memory);
- bytes that are not UTF-8 (UnicodeDecodeError), named by offset, line and column;
- nesting deeper than MAX_JSON_DEPTH (json raises RecursionError near 1000 levels);
- integer literals of more than MAX_INTEGER_DIGITS digits (int() raises ValueError past 4300 digits), and
  integers or floats whose magnitude exceeds MAX_NUMBER_MAGNITUDE (1e400 reads as inf, 1e308 overflows the
  planner's arithmetic), named by field;
- NaN and Infinity, which Python's json reads although JSON has no such numbers.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any, Protocol

from pydantic import ValidationError

from gcs.convert import scenario_field, scenario_to_fleet_problem, scenario_to_problem
from gcs.schemas import ScenarioModel
from planner.errors import ProblemError
from planner.fleet_problem import FleetProblem
from planner.limits import PlannerLimits
from planner.problem import RecoveryProblem

# A 2000-UAV scenario (the planner's default cap) is about 400 kB; 5 MiB leaves room for descriptions.
MAX_SCENARIO_BYTES = 5 * 2**20
# A scenario is 5 levels deep (mother.route.segments[i].length_m); the limit leaves room and stays far
# below the recursion depth at which Python's JSON reader fails.
MAX_JSON_DEPTH = 32
# No quantity in a scenario needs more: 2**63 has 19 digits.
MAX_INTEGER_DIGITS = 20
# Metres and seconds: 1e15 m is 6700 astronomical units. Larger values can only be mistakes, and they
# overflow the planner's arithmetic (squares, sample counts) rather than fail validation cleanly.
MAX_NUMBER_MAGNITUDE = 1e15

# At most this many number problems are listed, then one line saying there are more.
MAX_NUMBER_ISSUES = 20

# Friendlier words for pydantic's commonest error types.
_MESSAGES = {
    "extra_forbidden": "unknown field (check the spelling; see the scenario format)",
    "missing": "required field is missing",
}


@dataclass(frozen=True, slots=True)
class FieldIssue:
    field: str  # e.g. "uavs[3].id"; "" for the document as a whole
    message: str

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


class DocumentError(ValueError):
    """A JSON document (a scenario, a plan file) that cannot be used. `issues` lists every problem found.

    Its text is one line for one problem ("invalid scenario FILE: field: message"), and one line per
    problem after a heading otherwise.
    """

    def __init__(self, source: str, issues: list[FieldIssue], kind: str = "document"):
        self.source = source
        self.kind = kind
        self.issues = tuple(issues)
        if len(self.issues) == 1:
            text = f"invalid {kind} {source}: {self.issues[0]}"
        else:
            lines = "\n".join(f"  {issue}" for issue in self.issues)
            text = f"invalid {kind} {source} ({len(self.issues)} problems):\n{lines}"
        super().__init__(text)

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(issue.field for issue in self.issues)


class InvalidScenarioError(DocumentError):
    """A scenario that cannot be planned, each issue naming its field (e.g. "uavs[3].id: duplicate UAV id 7")."""

    def __init__(self, source: str, issues: list[FieldIssue]):
        super().__init__(source, issues, "scenario")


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


class ValidationErrors(Protocol):
    """What validation_issues reads: a pydantic ValidationError, or FastAPI's request errors (gcs.main), whose
    details are plain dicts of the same keys."""

    def errors(self) -> Sequence[Mapping[str, Any]]: ...


def validation_issues(error: ValidationErrors) -> list[FieldIssue]:
    issues = []
    for detail in error.errors():
        if detail["type"] == "json_invalid":
            issues.append(_json_invalid_issue(detail))
            continue
        field = format_location(tuple(detail["loc"]))
        context = detail.get("ctx") or {}
        if "field" in context:
            # Our model validators name the offending field relative to the model they check.
            field = _join_fields(field, context["field"])
        message = _MESSAGES.get(detail["type"], detail["msg"])
        if detail["type"] not in ("missing", "invalid_field") and "input" in detail:
            message += f" (got {brief_value(detail['input'])})"
        issues.append(FieldIssue(field, message))
    return issues


def _json_invalid_issue(detail: Mapping[str, Any]) -> FieldIssue:
    """A JSON syntax error is about the document, not a field: FastAPI locates it by character offset
    (loc ('body', 10)), which read as the field "[10]", and gives {} as the input."""
    location = tuple(detail.get("loc", ()))
    reason = (detail.get("ctx") or {}).get("error") or detail.get("msg", "decode error")
    where = f" at character {location[-1]}" if location and isinstance(location[-1], int) else ""
    return FieldIssue("", f"not valid JSON: {reason}{where}")


def brief_value(value: Any, max_chars: int = 60) -> str:
    """A short JSON-like rendering of an input for an error message. Never raises: a 5000-digit integer
    (whose str() Python refuses) or a deeply nested list still gets a description."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, int):
        digits = _decimal_digits(value)
        return str(value) if digits <= max_chars else f"an integer of {digits} digits"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else json.dumps(value)
    if isinstance(value, str):
        return json.dumps(value) if len(value) <= max_chars - 2 else json.dumps(value[: max_chars - 5]) + "..."
    if isinstance(value, list | tuple | dict):
        # Short containers are shown as JSON; long, deep or unprintable ones (huge ints) are described.
        if len(value) <= 10:
            try:
                text = json.dumps(value, default=str)
            except (ValueError, TypeError, RecursionError):
                text = ""
            if text and len(text) <= max_chars:
                return text
        return (
            f"a list of {len(value)} items"
            if isinstance(value, list | tuple)
            else f"an object with {len(value)} fields"
        )
    return type(value).__name__


def _decimal_digits(value: int) -> int:
    """How many decimal digits abs(value) has, without str() (Python limits that to 4300 digits)."""
    magnitude = abs(value)
    digits = max(1, int(magnitude.bit_length() * math.log10(2)))
    while digits > 1 and magnitude < 10 ** (digits - 1):
        digits -= 1
    while magnitude >= 10**digits:
        digits += 1
    return digits


# -- decoding JSON ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _RefusedNumber:
    """A number literal the reader would not hold: replaced by this marker, reported with its field."""

    message: str


def _integer_literal(text: str) -> int | _RefusedNumber:
    digits = len(text.lstrip("-"))
    if digits > MAX_INTEGER_DIGITS:
        return _RefusedNumber(f"an integer of {digits} digits is far too large (at most {MAX_INTEGER_DIGITS} digits)")
    return int(text)


def _float_literal(text: str) -> float | _RefusedNumber:
    value = float(text)
    if not math.isfinite(value):  # 1e400 reads as inf
        shown = text if len(text) <= 24 else f"a number of {len(text)} characters"
        return _RefusedNumber(f"{shown} is beyond the range of a 64-bit float")
    return value


def _constant_literal(name: str) -> _RefusedNumber:
    return _RefusedNumber(f"{name} is not a number JSON allows; give a finite number")


def decode_json_document(data: bytes, source: str = "<document>", kind: str = "document") -> Any:
    """Bytes of a JSON document -> its data, or DocumentError. Refused number literals come back as markers
    that number_issues reports with their field: use read_json_file, which does both, for files."""
    try:
        text = data.decode("utf-8-sig")  # a UTF-8 byte-order mark, as some editors write, is allowed
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        column = error.start - (data.rfind(b"\n", 0, error.start) + 1) + 1
        raise DocumentError(
            source,
            [
                FieldIssue(
                    "",
                    f"not UTF-8 text: byte 0x{data[error.start]:02x} at offset "
                    f"{error.start} (line {line} column {column}) is not valid "
                    "UTF-8; save the file as UTF-8",
                )
            ],
            kind,
        ) from None
    try:
        return json.loads(
            text, parse_int=_integer_literal, parse_float=_float_literal, parse_constant=_constant_literal
        )
    except json.JSONDecodeError as error:
        issue = FieldIssue("", f"not valid JSON: {error.msg} at line {error.lineno} column {error.colno}")
        raise DocumentError(source, [issue], kind) from None
    except RecursionError:
        issue = FieldIssue("", f"nested far too deeply (a {kind} is at most {MAX_JSON_DEPTH} levels deep)")
        raise DocumentError(source, [issue], kind) from None


def number_issues(data: Any) -> list[FieldIssue]:
    """Every refused number literal, out-of-range number, and nesting beyond MAX_JSON_DEPTH, by field.

    Iterative (an explicit stack), so a deep document cannot exhaust Python's recursion limit here.
    """
    issues: list[FieldIssue] = []
    stack: list[tuple[Any, tuple[str | int, ...]]] = [(data, ())]
    while stack:
        if len(issues) == MAX_NUMBER_ISSUES:
            # A file of a million NaNs must not print a million lines.
            issues.append(FieldIssue("", f"more numbers are out of range; fix these {MAX_NUMBER_ISSUES} first"))
            break
        value, location = stack.pop()
        field = format_location(location)
        if len(location) > MAX_JSON_DEPTH:
            issues.append(FieldIssue(field, f"nested too deeply (at most {MAX_JSON_DEPTH} levels)"))
            continue
        if isinstance(value, _RefusedNumber):
            issues.append(FieldIssue(field, value.message))
        elif isinstance(value, int | float) and not isinstance(value, bool):
            if not math.isfinite(value):
                issues.append(
                    FieldIssue(field, f"{brief_value(value)} is not a number JSON allows; give a finite number")
                )
            elif abs(value) > MAX_NUMBER_MAGNITUDE:
                issues.append(
                    FieldIssue(
                        field,
                        f"{brief_value(value)} is out of range: numbers here are at most "
                        f"{MAX_NUMBER_MAGNITUDE:g} in magnitude",
                    )
                )
        elif isinstance(value, dict):
            stack.extend((item, (*location, str(key))) for key, item in reversed(value.items()))
        elif isinstance(value, list):
            stack.extend((item, (*location, index)) for index, item in reversed(list(enumerate(value))))
    return issues


def parse_scenario(data: Any, source: str = "<scenario>") -> ScenarioModel:
    """Validate already-decoded JSON data (from decode_json_document, or a REST body)."""
    if not isinstance(data, dict):
        issue = FieldIssue("", f"the scenario must be a JSON object, got {_json_kind(data)}")
        raise InvalidScenarioError(source, [issue])
    issues = number_issues(data)
    if issues:
        # Checked before pydantic, which would report these values less clearly or pass them on.
        raise InvalidScenarioError(source, issues)
    try:
        scenario = ScenarioModel.model_validate(data)
    except ValidationError as error:
        raise InvalidScenarioError(source, validation_issues(error)) from None
    except RecursionError:  # deep nesting that was not decoded by decode_json_document
        raise InvalidScenarioError(source, [FieldIssue("", "nested far too deeply")]) from None
    return scenario


def _json_kind(data: Any) -> str:
    kinds = {dict: "an object", list: "an array", str: "a string", bool: "true or false", type(None): "null"}
    if isinstance(data, int | float) and not isinstance(data, bool):
        return "a number"
    return kinds.get(type(data), type(data).__name__)


def read_json_file(path: str | FilePath, kind: str = "document", max_bytes: int = MAX_SCENARIO_BYTES) -> Any:
    """The JSON data in a file, every number in it finite and in range.

    At most max_bytes are read. Every failure, from an unreadable file to a 5000-digit integer, is a
    DocumentError naming the file (and the field where there is one).
    """
    source = str(path)
    try:
        with open(path, "rb") as file:
            data = file.read(max_bytes + 1)
    except OSError as error:
        issue = FieldIssue("", f"cannot read the file: {error.strerror or error}")
        raise DocumentError(source, [issue], kind) from None
    if len(data) > max_bytes:
        issue = FieldIssue(
            "", f"the file is larger than {max_bytes} bytes ({max_bytes / 2**20:g} MiB), the limit for a {kind}"
        )
        raise DocumentError(source, [issue], kind)
    document = decode_json_document(data, source, kind)
    issues = number_issues(document)
    if issues:
        raise DocumentError(source, issues, kind)
    return document


def load_scenario(path: str | FilePath) -> ScenarioModel:
    try:
        document = read_json_file(path, "scenario")
    except DocumentError as error:
        raise InvalidScenarioError(error.source, list(error.issues)) from None
    return parse_scenario(document, str(path))


def problem_error_issue(error: ProblemError) -> FieldIssue:
    """A planner ProblemError in the scenario's field names."""
    return FieldIssue(scenario_field(error.field), error.message)


def to_problem(
    scenario: ScenarioModel, source: str = "<scenario>", limits: PlannerLimits | None = None
) -> RecoveryProblem:
    try:
        return scenario_to_problem(scenario, limits)
    except ProblemError as error:
        raise InvalidScenarioError(source, [problem_error_issue(error)]) from None


def to_fleet_problem(
    scenario: ScenarioModel, source: str = "<scenario>", limits: PlannerLimits | None = None
) -> FleetProblem:
    """The FleetProblem of a scenario with `mothers`; InvalidScenarioError naming the field (mothers[i]...)."""
    try:
        return scenario_to_fleet_problem(scenario, limits)
    except ProblemError as error:
        raise InvalidScenarioError(source, [problem_error_issue(error)]) from None


def load_problem(path: str | FilePath) -> tuple[ScenarioModel, RecoveryProblem]:
    """The validated scenario at path and the planner problem it describes.

    Parameters
    ----------
    path
        A scenario JSON file (the format of gcs.schemas.ScenarioModel; examples/ holds some).

    Returns
    -------
    tuple of (ScenarioModel, RecoveryProblem)
        The scenario as read, and the problem planner.solve.plan_recovery takes. A scenario with `mothers`
        is refused here (InvalidScenarioError): gcs.plan_scenario plans both kinds.

    Raises
    ------
    InvalidScenarioError
        The file cannot be read, is not sound JSON, or holds values the schema or the planner refuses; each
        issue names its field ("uavs[3].id: duplicate UAV id 7").

    Examples
    --------
    >>> import json, pathlib, tempfile
    >>> scenario = {"mother": {"speed_m_s": 150, "route": {"start": {"east_m": 0, "north_m": 0,
    ...             "heading_deg": 90}, "segments": [{"kind": "line", "length_m": 300000}]}},
    ...             "uavs": [{"id": 1, "east_m": 20000, "north_m": 30000, "heading_deg": 180}]}
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = pathlib.Path(folder, "one_uav.json")
    ...     _ = path.write_text(json.dumps(scenario))
    ...     _, problem = load_problem(path)
    >>> len(problem.uavs)
    1
    """
    scenario = load_scenario(path)
    if scenario.mothers is not None:
        issue = FieldIssue("mothers", "several mothers: plan this scenario with gcs.plan_scenario.plan_scenario")
        raise InvalidScenarioError(str(path), [issue])
    return scenario, to_problem(scenario, str(path))
