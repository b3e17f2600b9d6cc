"""Scenario and plan formats: validation errors name fields, conversions are exact, defaults agree."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import pytest

from gcs.convert import (
    path_from_model,
    path_to_model,
    plan_to_model,
    scenario_field,
    scenario_to_problem,
    segment_from_model,
    segment_to_model,
)
from gcs.scenario_io import InvalidScenarioError, load_problem, load_scenario, parse_scenario
from gcs.schemas import (
    FleetMotherModel,
    MotherModel,
    PlanModel,
    RecoveryModel,
    ScenarioModel,
    SegmentModel,
    SolverModel,
    UavParametersModel,
)
from planner.path import Segment
from planner.problem import RecoveryParameters, SolverSettings
from tests.gcs.conftest import UAV2_RECOVERY_S, hand_made_plan, hand_made_scenario_data


def _issues_of(data) -> list[str]:
    with pytest.raises(InvalidScenarioError) as caught:
        parse_scenario(data)
    return [str(issue) for issue in caught.value.issues]


def _mutated(change) -> dict:
    data = hand_made_scenario_data()
    change(data)
    return data


def _route(data):
    return data["mother"]["route"]


# (what is wrong, how to break the hand-made scenario, the field the error must name, words it must say)
BAD_INPUTS = [
    ("unknown top-level field", lambda d: d.update(uav_speed=3), "uav_speed", "unknown field"),
    ("unknown nested field", lambda d: d["uavs"][1].update(heading=3), "uavs[1].heading", "unknown field"),
    ("zero UAV speed", lambda d: d.update(uav={"speed_m_s": 0}), "uav.speed_m_s", "greater than 0"),
    ("negative mother speed", lambda d: d["mother"].update(speed_m_s=-150), "mother.speed_m_s", "greater than 0"),
    ("zero turn radius", lambda d: d.update(uav={"turn_radius_m": 0}), "uav.turn_radius_m", "greater than 0"),
    (
        "negative arc radius",
        lambda d: _route(d)["segments"].append({"kind": "arc", "length_m": 10, "radius_m": -5, "turn": "left"}),
        "mother.route.segments[1].radius_m",
        "greater than 0",
    ),
    (
        "arc without turn",
        lambda d: _route(d)["segments"].append({"kind": "arc", "length_m": 10, "radius_m": 5000}),
        "mother.route.segments[1].turn",
        "needs radius_m and turn",
    ),
    (
        "line with a radius",
        lambda d: _route(d)["segments"].append({"kind": "line", "length_m": 10, "radius_m": 5000}),
        "mother.route.segments[1].radius_m",
        "a line has no radius_m",
    ),
    (
        "unknown segment kind",
        lambda d: _route(d)["segments"].append({"kind": "spiral", "length_m": 10}),
        "mother.route.segments[1].kind",
        "'line' or 'arc'",
    ),
    (
        "negative segment length",
        lambda d: _route(d)["segments"].append({"kind": "line", "length_m": -1}),
        "mother.route.segments[1].length_m",
        "greater than or equal to 0",
    ),
    ("route with no segments", lambda d: _route(d).update(segments=[]), "mother.route.segments", "zero length"),
    (
        "route of zero-length segments",
        lambda d: _route(d).update(segments=[{"kind": "line", "length_m": 0}]),
        "mother.route.segments",
        "zero length",
    ),
    (
        "duplicate UAV id",
        lambda d: d["uavs"].append({"id": 2, "east_m": 0, "north_m": 0, "heading_deg": 0}),
        "uavs[3].id",
        "duplicate UAV id 2",
    ),
    ("empty swarm", lambda d: d.update(uavs=[]), "uavs", "empty"),
    ("missing swarm", lambda d: d.pop("uavs"), "uavs", "required"),
    ("missing UAV heading", lambda d: d["uavs"][0].pop("heading_deg"), "uavs[0].heading_deg", "required"),
    ("non-finite position", lambda d: d["uavs"][2].update(north_m=math.inf), "uavs[2].north_m", "finite"),
    ("id that is not an integer", lambda d: d["uavs"][0].update(id="seven"), "uavs[0].id", "integer"),
    ("duplicate system id", lambda d: d["uavs"][1].update(system_id=200), "mother.system_id", "also used by"),
    ("unknown solver method", lambda d: d.update(solver={"method": "anneal"}), "solver.method", "'ga'"),
    (
        "exact solver on a large swarm",
        lambda d: d.update(solver={"method": "exact", "exact_max_uavs": 2}),
        "solver.method",
        "limited to",
    ),
    ("too many elites", lambda d: d.update(solver={"population": 10, "elite": 10}), "solver.elite", "below"),
    (
        "probability above 1",
        lambda d: d.update(solver={"mutation_probability": 1.5}),
        "solver.mutation_probability",
        "less than or equal to 1",
    ),
    (
        "negative service time",
        lambda d: d.update(recovery={"service_time_s": -60}),
        "recovery.service_time_s",
        "greater than 0",
    ),
    (
        "origin at a pole",
        lambda d: d.update(origin={"lat_deg": 90.0, "lon_deg": 0.0}),
        "origin.lat_deg",
        "less than or equal to 89",
    ),
    (
        "objective weights both zero",
        lambda d: d.update(recovery={"alpha": 0, "beta": 0}),
        "recovery.alpha",
        "alpha + beta",
    ),
]


@pytest.mark.parametrize(
    ("change", "field", "words"), [case[1:] for case in BAD_INPUTS], ids=[case[0] for case in BAD_INPUTS]
)
def test_bad_scenario_names_the_field(change, field, words):
    issues = _issues_of(_mutated(change))
    assert any(issue.startswith(f"{field}: ") and words in issue for issue in issues), issues


def test_every_problem_is_reported_at_once():
    def break_twice(data):
        data["uav"] = {"speed_m_s": 0}
        data["uavs"][0]["bogus"] = 1

    with pytest.raises(InvalidScenarioError) as caught:
        parse_scenario(_mutated(break_twice))
    assert set(caught.value.fields) == {"uav.speed_m_s", "uavs[0].bogus"}


def test_file_errors_are_scenario_errors(tmp_path):
    with pytest.raises(InvalidScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.json")
    broken = tmp_path / "broken.json"
    broken.write_text('{"uavs": [}')
    with pytest.raises(InvalidScenarioError, match="not valid JSON: .* line 1 column 11"):
        load_scenario(broken)
    array = tmp_path / "array.json"
    array.write_text("[1, 2]")
    with pytest.raises(InvalidScenarioError, match="must be a JSON object"):
        load_scenario(array)
    nan = tmp_path / "nan.json"
    nan.write_text(json.dumps(hand_made_scenario_data()).replace("20000.0", "NaN", 1))
    with pytest.raises(InvalidScenarioError, match=r"uavs\[0\].east_m"):
        load_scenario(nan)


def test_defaults_equal_the_planner_defaults():
    planner = RecoveryParameters()
    uav, recovery = UavParametersModel(), RecoveryModel()
    mother_speed_default = MotherModel.model_fields["speed_m_s"].default
    assert FleetMotherModel.model_fields["speed_m_s"].default == mother_speed_default
    assert uav.speed_m_s == planner.uav_speed_m_s
    assert uav.turn_radius_m == planner.uav_turn_radius_m
    assert mother_speed_default == planner.mother_speed_m_s
    for name in ("service_time_s", "sample_spacing_m", "alpha", "beta", "safe_separation_m"):
        assert getattr(recovery, name) == getattr(planner, name), name
    assert SolverModel().model_dump() == dataclasses.asdict(SolverSettings())


def test_paper_defaults():
    # The paper's section 5 and Table 5, so a change to the planner's defaults cannot go unnoticed.
    assert (UavParametersModel().speed_m_s, UavParametersModel().turn_radius_m) == (100.0, 2000.0)
    assert (RecoveryModel().service_time_s, RecoveryModel().sample_spacing_m) == (60.0, 100.0)
    solver = SolverModel()
    assert (solver.generations, solver.population, solver.elite) == (3000, 100, 3)
    assert (solver.crossover_probability, solver.mutation_probability) == (0.95, 0.01)


def test_every_planner_field_maps_to_a_scenario_field():
    scenario = ScenarioModel.model_validate(hand_made_scenario_data())
    dumped = scenario.model_dump()

    def exists(field: str) -> bool:
        node = dumped
        for part in field.replace("[", ".").replace("]", "").split("."):
            node = node[int(part)] if part.isdigit() else node[part]
        return True

    planner_fields = [f"parameters.{f.name}" for f in dataclasses.fields(RecoveryParameters)]
    planner_fields += [f"solver.{f.name}" for f in dataclasses.fields(SolverSettings)]
    planner_fields += ["uavs[2].uav_id", "uavs[2].heading_rad", "uavs[1].east_m", "mother.route"]
    for planner_field in planner_fields:
        assert exists(scenario_field(planner_field)), planner_field
    assert scenario_field("uavs[2].uav_id") == "uavs[2].id"
    assert scenario_field("parameters.mother_speed_m_s") == "mother.speed_m_s"


def test_scenario_to_problem_converts_headings_and_turns(scenario_data):
    scenario_data["uavs"][2]["heading_deg"] = 0.0  # north
    scenario_data["uavs"][1]["heading_deg"] = 225.0  # south-west
    scenario_data["mother"]["route"]["segments"] += [
        {"kind": "arc", "length_m": 5000.0 * math.pi / 2, "radius_m": 5000.0, "turn": "left"},
        {"kind": "arc", "length_m": 1000.0, "radius_m": 8000.0, "turn": "right"},
    ]
    scenario_data["recovery"] = {"safe_separation_m": 123.0}
    problem = scenario_to_problem(ScenarioModel.model_validate(scenario_data))
    assert problem.uav_ids == (1, 2, 3)
    assert problem.uavs[0].pose.heading_rad == pytest.approx(0.0)  # compass 90 = east
    assert problem.uavs[2].pose.heading_rad == pytest.approx(math.pi / 2)  # compass 0 = north
    assert problem.uavs[1].pose.heading_rad == pytest.approx(math.radians(225.0))  # SW is 225 deg CCW too
    route = problem.mother_route
    assert route.segments[1].curvature_per_m == pytest.approx(1 / 5000.0)
    assert route.segments[2].curvature_per_m == pytest.approx(-1 / 8000.0)
    # 300 km east, then a left quarter turn of 5 km radius: 305 km east, 5 km north, heading north.
    after_turn = route.segment_start_poses()[2]
    assert (after_turn.east_m, after_turn.north_m) == (pytest.approx(305000.0), pytest.approx(5000.0))
    assert after_turn.heading_rad == pytest.approx(math.pi / 2)
    assert problem.parameters.safe_separation_m == 123.0
    assert problem.parameters.mother_speed_m_s == 150.0


def test_load_problem_from_file(tmp_path, scenario_data):
    file = tmp_path / "scenario.json"
    file.write_text(json.dumps(scenario_data))
    scenario, problem = load_problem(file)
    assert scenario.name == "hand-made"
    # The documented default origin is the project-wide one of links.geodesy.
    from links.geodesy import DEFAULT_ORIGIN

    assert (scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m) == (
        DEFAULT_ORIGIN.lat_deg,
        DEFAULT_ORIGIN.lon_deg,
        DEFAULT_ORIGIN.alt_m,
    )
    assert problem.mother_route.length_m == 300000.0


@pytest.mark.parametrize("segment", [Segment.line(12.5), Segment.arc(2000.0, 1.0), Segment.arc(7000.0, -2.5)])
def test_segment_round_trip(segment):
    model = segment_to_model(segment)
    assert model.kind == ("line" if segment.is_line else "arc")
    if not segment.is_line:
        assert model.turn == ("left" if segment.curvature_per_m > 0 else "right")
        assert model.radius_m == pytest.approx(segment.radius_m)
    back = segment_from_model(SegmentModel.model_validate_json(model.model_dump_json()))
    assert back.curvature_per_m == pytest.approx(segment.curvature_per_m, rel=1e-15)
    assert back.length_m == segment.length_m


def test_plan_round_trip_through_json(plan, scenario):
    model = plan_to_model(plan, scenario)
    text = model.model_dump_json(indent=2)
    back = PlanModel.model_validate_json(text)
    assert back == model
    data = json.loads(text)
    assert data["sequence"] == [1, 2]
    assert data["recovered"] == 2 and data["uav_count"] == 3
    assert data["solver"] == {
        "method": "exact",
        "status": "optimal",
        "runtime_s": 0.01,
        "generations_run": 0,
        "upper_bound": None,
        "gap": None,
        "relative_gap": None,
        "time_limited": False,
        "note": "",
    }
    assert data["min_separation_m"] == 4000.0 and data["min_separation_pair"] == [1, 2]
    uav1, uav2, uav3 = data["uavs"]
    assert uav1["windows_s"] == [[350.0, 2000.0]]
    assert uav2["windows_s"] == [[1500.0, 1700.0], [1800.0, 2000.0]]
    assert uav2["recovery_time_s"] == pytest.approx(UAV2_RECOVERY_S)
    assert uav1["recovery_pose"] == {"east_m": 60000.0, "north_m": 0.0, "heading_deg": 90.0}
    assert [s["kind"] for s in uav2["path"]["segments"]] == ["arc", "arc", "line"]
    assert [s.get("turn") for s in uav2["path"]["segments"]] == ["left", "right", None]
    assert uav1["system_id"] == 11 and uav3["system_id"] is None
    assert uav3["recovered"] is False and "no recovery window" in uav3["reason"] and uav3["path"] is None
    # The plan carries what mission building needs.
    assert data["uav"]["speed_m_s"] == 100.0
    assert data["mother"]["route"]["segments"] == [
        {"kind": "line", "length_m": 300000.0, "radius_m": None, "turn": None}
    ]
    assert set(data["origin"]) == {"lat_deg", "lon_deg", "alt_m"}


def test_plan_paths_end_at_their_recovery_poses(plan, scenario):
    model = PlanModel.model_validate_json(plan_to_model(plan, scenario).model_dump_json())
    for uav in model.uavs:
        if uav.path is None:
            continue
        end = path_from_model(uav.path).end
        assert end.east_m == pytest.approx(uav.recovery_pose.east_m, abs=1e-6)
        assert end.north_m == pytest.approx(uav.recovery_pose.north_m, abs=1e-6)
        assert uav.path.length_m == pytest.approx(100.0 * uav.recovery_time_s, abs=1e-6)


def test_infinite_separation_is_written_as_null(scenario):
    data = json.loads(plan_to_model(hand_made_plan(math.inf), scenario).model_dump_json())
    assert data["min_separation_m"] is None and data["min_separation_pair"] is None


def test_path_model_keeps_homotopy_and_word(plan):
    model = path_to_model(plan.uav(2).path, "2", "LSR")
    assert (model.homotopy, model.base_word) == ("2", "LSR")
    assert model.length_m == pytest.approx(plan.uav(2).path.length_m)
    assert model.start.heading_deg == 90.0


def test_plan_model_forbids_unknown_fields(plan, scenario):
    data = json.loads(plan_to_model(plan, scenario).model_dump_json())
    data["uavs"][0]["eta_s"] = 3
    with pytest.raises(ValueError, match="eta_s"):
        PlanModel.model_validate(copy.deepcopy(data))


def test_a_duplicate_uav_id_is_named_beside_the_other_errors():
    from gcs.scenario_io import InvalidScenarioError, parse_scenario
    from tests.gcs.conftest import hand_made_scenario_data

    data = hand_made_scenario_data()
    data["uavs"].append(dict(data["uavs"][0]))
    data["uavs"][1]["heading_deg"] = 9999
    with pytest.raises(InvalidScenarioError) as caught:
        parse_scenario(data)
    fields = caught.value.fields
    assert "uavs[1].heading_deg" in fields and f"uavs[{len(data['uavs']) - 1}].id" in fields


def test_a_scenario_with_simulator_events_is_planned_without_them():
    from gcs.scenario_io import parse_scenario as parse
    from tests.gcs.conftest import hand_made_scenario_data

    document = hand_made_scenario_data()
    plain = parse(document, "plain")
    with_events = parse(document | {"events": [{"kind": "uav_loiter", "at_s": 10, "uav_id": 1, "duration_s": 5}]}, "x")
    assert with_events.events and with_events.model_copy(update={"events": None}) == plain
