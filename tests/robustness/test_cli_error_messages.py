"""Error messages of gcs.scenario_io that the CLI and the service share: they never raise, stay short, and
name what is wrong."""

from __future__ import annotations

import json

import pytest
from pydantic import ValidationError

from gcs.scenario_io import (
    MAX_NUMBER_ISSUES,
    InvalidScenarioError,
    brief_value,
    number_issues,
    parse_scenario,
    validation_issues,
)
from gcs.schemas import ScenarioModel
from tests.gcs.conftest import hand_made_scenario_data


@pytest.mark.parametrize(
    "value, shown",
    [
        (10**5000, "an integer of 5001 digits"),
        (-(10**70), "an integer of 71 digits"),
        (12, "12"),
        (float("nan"), "NaN"),
        ([1, 2], "[1, 2]"),
        ([10**5000], "a list of 1 items"),
        (list(range(1000)), "a list of 1000 items"),
        ({"a": [[[]]]}, '{"a": [[[]]]}'),
        ("x" * 500, json.dumps("x" * 55) + "..."),
    ],
    ids=[
        "5000 digits",
        "71 digits",
        "int",
        "nan",
        "short list",
        "list of a huge int",
        "long list",
        "nested dict",
        "long string",
    ],
)
def test_brief_value_never_raises_and_stays_short(value, shown):
    assert brief_value(value) == shown and len(shown) <= 60


def test_a_validation_error_about_a_5000_digit_integer_is_a_message_not_an_exception():
    data = hand_made_scenario_data()
    data["uavs"][0]["heading_deg"] = 10**5000  # over HeadingDeg's bound; str() of it would raise
    with pytest.raises(ValidationError) as caught:
        ScenarioModel.model_validate(data)
    issues = validation_issues(caught.value)
    assert [str(issue) for issue in issues if issue.field == "uavs[0].heading_deg"]
    assert all(len(str(issue)) < 200 for issue in issues)


def test_a_json_syntax_error_names_the_document_and_the_place_not_a_field():
    with pytest.raises(ValidationError) as caught:
        ScenarioModel.model_validate_json('{"uavs": [}')
    (issue,) = validation_issues(caught.value)
    assert issue.field == "" and issue.message.startswith("not valid JSON: ") and "column 11" in issue.message

    class FastApiStyle:  # RequestValidationError's shape: located by character offset, input {}
        @staticmethod
        def errors():
            return [
                {
                    "type": "json_invalid",
                    "loc": (10,),
                    "msg": "JSON decode error",
                    "input": {},
                    "ctx": {"error": "Expecting value"},
                }
            ]

    (issue,) = validation_issues(FastApiStyle())
    assert str(issue) == "not valid JSON: Expecting value at character 10"


def test_a_document_of_many_bad_numbers_lists_a_few_and_says_there_are_more():
    data = hand_made_scenario_data()
    data["description"] = [float("nan")] * 10_000
    issues = number_issues(data)
    assert len(issues) == MAX_NUMBER_ISSUES + 1 and "more numbers" in issues[-1].message
    with pytest.raises(InvalidScenarioError) as caught:
        parse_scenario(data)
    assert len(str(caught.value).splitlines()) == MAX_NUMBER_ISSUES + 2  # the heading, the issues, "more"
