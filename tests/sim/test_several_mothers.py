"""Several mother aircraft (the scenario's `mothers`), stepped in process against known answers.

As in test_faults, the simulator is built (sockets bound on loopback) but never talked to: step() is called directly,
so simulated time is exact. UAVs fly at 20 m/s, mothers at 30 m/s unless said otherwise; capture radius 100 m.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import replace

import pytest

from gcs.cli import build_parser
from gcs.commands.sim import config_from_args
from sim import mission_items as mi
from sim.config import SimConfig
from sim.errors import ConfigError, ScenarioError
from sim.navigator import NavigatorMessage
from sim.route_mission import route_to_mission
from sim.scenario import parse_scenario
from sim.simulator import Simulator
from tests.sim.helpers import ORIGIN, east_line, mothers_document, nav_item, scenario_document

DT_S = 0.1


def follow_item(seq: int, system_id: float) -> mi.MissionItem:
    return mi.MissionItem(seq, mi.FRAME_MISSION, mi.DO_FOLLOW, 0, 1, float(system_id), 0.0, 0.0, 0.0, 0, 0, 0.0)


def fly_until(simulator: Simulator, time_s: float) -> None:
    for _ in range(round((time_s - simulator.time_s) / DT_S)):
        simulator.step()


# -- the scenario format ----------------------------------------------------------------------------------


def test_mothers_bring_their_system_ids_speeds_and_service_times():
    document = mothers_document(
        ((1, 0.0, 0.0, 90.0),),
        [
            {"system_id": 251, "speed_m_s": 40.0, "route": east_line(-1000.0, 0.0), "service_time_s": 5.0},
            {"system_id": 250, "route": east_line(0.0, 5000.0)},
        ],
        default_speed=False,
    )
    scenario = parse_scenario(document)
    assert scenario.mothers_listed
    assert [(m.system_id, m.speed_m_s, m.service_time_s, m.field) for m in scenario.mothers] == [
        (251, 40.0, 5.0, "mothers[0]"),
        (250, 150.0, 10.0, "mothers[1]"),  # the planner's default speed; recovery.service_time_s
    ]
    assert scenario.mother_route == scenario.mothers[0].route and scenario.mother_system_id == 251
    assert SimConfig(scenario, step_s=0.05).mother_system_ids == (251, 250)
    # One `mother` block is one mother, whose id is the setting's, as before.
    single = parse_scenario(scenario_document())
    assert not single.mothers_listed and len(single.mothers) == 1 and single.mothers[0].field == "mother"
    assert SimConfig(single, mother_system_id=77).mother_system_ids == (77,)


def _mothers_with(change) -> dict:
    document = mothers_document(
        ((1, 0.0, 0.0, 90.0),),
        [{"system_id": 250, "route": east_line(-1000.0, 0.0)}, {"system_id": 251, "route": east_line(0.0, 5000.0)}],
    )
    change(document)
    return document


def _set(path, value):
    def change(document):
        target = document
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return change


@pytest.mark.parametrize(
    ("change", "field", "message"),
    [
        (_set(("mothers",), []), "mothers", "non-empty list"),
        (_set(("mothers",), {"system_id": 250}), "mothers", "non-empty list"),
        (_set(("mothers", 1), 251), "mothers[1]", "JSON object"),
        (lambda d: d["mothers"][1].pop("system_id"), "mothers[1].system_id", "missing"),
        (_set(("mothers", 1, "system_id"), 255), "mothers[1].system_id", "1..254"),
        (_set(("mothers", 1, "system_id"), "251"), "mothers[1].system_id", "1..254"),
        (_set(("mothers", 1, "system_id"), 250), "mothers[1].system_id", "also mothers[0]'s"),
        (_set(("mothers", 1, "system_id"), 1), "mothers[1].system_id", "UAV uavs[0]"),
        (_set(("mothers", 1, "speed_m_s"), 0.5), "mothers[1].speed_m_s", "airspeed"),
        (lambda d: d["mothers"][0].pop("route"), "mothers[0].route", "missing"),
        (_set(("mothers", 0, "route", "segments", 0, "kind"), "spiral"), "mothers[0].route.segments[0].kind", "line"),
        (_set(("mothers", 1, "service_time_s"), -1), "mothers[1].service_time_s", ">= 0.0"),
        (_set(("mother",), {"route": east_line(0.0, 0.0)}), "mothers", "not both"),
        (
            _set(
                ("events",),
                [{"kind": "uav_join", "at_s": 5, "uavs": [{"id": 251, "east_m": 0, "north_m": 0, "heading_deg": 0}]}],
            ),
            "mothers[1].system_id",
            "events[0].uavs[0]",
        ),
        (
            _set(
                ("events",),
                [{"kind": "mother_reroute", "at_s": 5, "system_id": 0, "segments": [{"kind": "line", "length_m": 9}]}],
            ),
            "events[0].system_id",
            "1..254",
        ),
    ],
)
def test_each_bad_mothers_field_is_named(change, field, message):
    with pytest.raises(ScenarioError) as error:
        parse_scenario(_mothers_with(change))
    assert error.value.field == field
    assert message in error.value.message


def test_settings_that_contradict_the_mothers_are_refused():
    listed = parse_scenario(_mothers_with(lambda d: None))
    with pytest.raises(ConfigError, match="leave the setting at its default"):
        SimConfig(listed, mother_system_id=251)
    reroute = {"kind": "mother_reroute", "at_s": 5, "system_id": 252, "segments": [{"kind": "line", "length_m": 9}]}
    with pytest.raises(
        ConfigError, match=r"events\[0\].system_id: no mother has system id 252 \(the mothers': 250, 251\)"
    ):
        SimConfig(parse_scenario(_mothers_with(_set(("events",), [reroute]))))
    # One mother: the reroute may name her by the setting's id, and nothing else.
    single = scenario_document()
    single["events"] = [{**reroute, "system_id": 250}]
    assert SimConfig(parse_scenario(single)).mother_system_ids == (250,)
    with pytest.raises(ConfigError, match="no mother has system id 250"):
        SimConfig(parse_scenario(single), mother_system_id=240)


def test_recovery_sim_passes_the_mothers_through_and_refuses_mother_sysid(tmp_path):
    file = tmp_path / "scenario.json"
    file.write_text(json.dumps(_mothers_with(lambda d: None)))
    parser = build_parser()
    assert config_from_args(parser.parse_args(["sim", str(file)])).mother_system_ids == (250, 251)
    with pytest.raises(ScenarioError, match="--mother-sysid is for a single `mother`"):
        config_from_args(parser.parse_args(["sim", str(file), "--mother-sysid", "7"]))


# -- flying ---------------------------------------------------------------------------------------------


def test_two_mothers_fly_their_own_routes_and_hold_them_as_their_missions(build):
    arc_route = {
        "start": {"east_m": 0.0, "north_m": 5000.0, "heading_deg": 0.0},
        "segments": [
            {"kind": "line", "length_m": 1200.0},
            {"kind": "arc", "length_m": 0.5 * math.pi * 600.0, "radius_m": 600.0, "turn": "right"},
            {"kind": "line", "length_m": 5000.0},
        ],
    }
    document = mothers_document(
        ((1, 0.0, -3000.0, 0.0),),
        [
            {"system_id": 250, "route": east_line(-1000.0, 0.0)},
            {"system_id": 251, "speed_m_s": 40.0, "route": arc_route},
        ],
    )
    simulator = build(document, port_per_vehicle_base=0)
    assert sorted(simulator.snapshots()) == [1, 250, 251]
    assert [address.system_ids for address in simulator.addresses()] == [(1,), (250,), (251,)]
    first, second = simulator.mothers
    assert (first.system_id, second.system_id) == (250, 251) and simulator.mother is first
    scenario = simulator.config.scenario
    assert first.navigator.mission == route_to_mission(scenario.mothers[0].route, 30.0, 100.0, ORIGIN)
    assert second.navigator.mission == route_to_mission(scenario.mothers[1].route, 40.0, 100.0, ORIGIN)
    assert simulator.config.mother_turn_radii_m == pytest.approx((0.95 * 100.0, 0.95 * 600.0))  # straight: the UAVs' R
    fly_until(simulator, 20.0)
    assert (first.state.east_m, first.state.north_m) == pytest.approx((-1000.0 + 30.0 * 20.0, 0.0), abs=0.01)
    assert (second.state.east_m, second.state.north_m) == pytest.approx((0.0, 5000.0 + 40.0 * 20.0), abs=0.01)
    # 251 after her right quarter turn, 1000 m down her eastward leg: (600 + 1000, 5000 + 1200 + 600).
    fly_until(simulator, 20.0 + (400.0 + 0.5 * math.pi * 600.0 + 1000.0) / 40.0)
    assert (second.state.east_m, second.state.north_m) == pytest.approx((1600.0, 6800.0), abs=15.0)
    assert (first.state.east_m, first.state.north_m) == pytest.approx(
        (-1000.0 + 30.0 * simulator.time_s, 0.0), abs=0.01
    )


def test_a_uav_is_captured_only_by_the_mother_its_mission_names(build, tmp_path):
    # All east at y = 0. UAV 1 (mission: DO_FOLLOW 251, then east) starts at 0, UAV 2 (no mission) at 500.
    # Mother 250 from -1000 overtakes UAV 1 at t = 100 s (closing at 10 m/s) but may not take it; she takes UAV 2
    # when 100 m behind it, at t = 140 s. Mother 251 from -3000 reaches UAV 1 100 m behind at t = 290 s.
    document = mothers_document(
        ((1, 0.0, 0.0, 90.0), (2, 500.0, 0.0, 90.0)),
        [
            {"system_id": 250, "route": east_line(-1000.0, 0.0), "service_time_s": 30.0},
            {"system_id": 251, "route": east_line(-3000.0, 0.0)},
        ],
    )
    simulator = build(document, event_log_path=str(tmp_path / "events.json"))
    uav_1, uav_2 = simulator.aircraft[1], simulator.aircraft[2]
    uav_1.navigator.replace_mission((follow_item(0, 251), nav_item(1, mi.NAV_WAYPOINT, 30_000.0, 0.0)))
    fly_until(simulator, 250.0)
    assert not uav_1.captured and uav_2.captured
    fly_until(simulator, 300.0)
    assert uav_1.captured
    events = [(e.kind, e.uav_id, e.mother_id, e.reason) for e in simulator.recovery.events]
    assert events == [
        ("capture", 2, 250, ""),
        ("near_miss", 1, 250, "planned for mother 251"),
        ("capture", 1, 251, ""),
    ]
    capture_2, near_miss, capture_1 = simulator.recovery.events
    assert capture_2.time_s == pytest.approx(140.0, abs=0.15) and capture_2.miss_distance_m == pytest.approx(
        100.0, abs=1.5
    )
    # The near miss is logged when 250 is 1000 m ahead again (t = 200 s), at its closest approach (t = 100 s).
    assert near_miss.time_s == pytest.approx(100.0, abs=0.15) and near_miss.miss_distance_m < 1.5
    assert capture_1.time_s == pytest.approx(290.0, abs=0.15)
    # Each mother busy for her own service time: 250's 30 s, 251's the scenario's 10 s.
    assert simulator.recovery.busy_until_s(250) == pytest.approx(capture_2.time_s + 30.0)
    assert simulator.recovery.busy_until_s(251) == pytest.approx(capture_1.time_s + 10.0)
    # Each captured UAV rides on the mother that took it.
    assert (uav_2.state.east_m, uav_1.state.east_m) == (
        simulator.mothers[0].state.east_m,
        simulator.mothers[1].state.east_m,
    )


def test_a_mission_that_names_no_mother_is_any_mothers_and_the_last_do_follow_decides(build):
    document = mothers_document(
        ((1, 0.0, 0.0, 90.0), (3, 0.0, 3000.0, 90.0)),
        [{"system_id": 250, "route": east_line(-1000.0, 0.0)}, {"system_id": 251, "route": east_line(-1000.0, 3000.0)}],
    )
    simulator = build(document)
    # UAV 1: DO_FOLLOW 251 undone by a later DO_FOLLOW 0 (MAVLink's "stop following"): any mother; UAV 3: 250
    # then 251, so 251's, and she is the one it meets.
    simulator.aircraft[1].navigator.replace_mission(
        (follow_item(0, 251), nav_item(1, mi.NAV_WAYPOINT, 30_000.0, 0.0), follow_item(2, 0))
    )
    simulator.aircraft[3].navigator.replace_mission(
        (follow_item(0, 250), nav_item(1, mi.NAV_WAYPOINT, 30_000.0, 3000.0), follow_item(2, 251))
    )
    fly_until(simulator, 100.0)
    assert [(e.kind, e.uav_id, e.mother_id) for e in simulator.recovery.events] == [
        ("capture", 1, 250),
        ("capture", 3, 251),
    ]


def test_the_do_follow_item_leaves_the_flown_path_alone(build):
    """The same path with and without a DO_FOLLOW item: the same positions at every step, and no 'unsupported
    command' warning (as a real autopilot gives for commands it skips)."""
    path_items = (
        nav_item(1, mi.NAV_WAYPOINT, 0.0, 800.0),
        nav_item(2, mi.NAV_ARC_WAYPOINT, 300.0, 1100.0, param1=90.0),
        nav_item(3, mi.NAV_WAYPOINT, 1500.0, 1100.0),
    )
    plain = build(scenario_document())
    named = build(scenario_document())
    plain.aircraft[1].navigator.replace_mission((nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0), *path_items))
    named.aircraft[1].navigator.replace_mission(
        (
            nav_item(0, mi.NAV_WAYPOINT, 0.0, 0.0),
            follow_item(1, 250),
            *(replace(item, seq=item.seq + 1) for item in path_items),
        )
    )
    for _ in range(1500):  # 2471 m at 20 m/s: 124 s
        plain.step()
        named.step()
        assert named.aircraft[1].state == plain.aircraft[1].state
    assert named.aircraft[1].navigator.finished and plain.aircraft[1].navigator.finished
    messages = [e.text for e in named.aircraft[1].drain_events() if isinstance(e, NavigatorMessage)]
    assert not any("unsupported" in text for text in messages)


def test_a_reroute_names_its_mother_and_leaves_the_others_alone(build):
    segments = [{"kind": "arc", "length_m": 0.5 * math.pi * 300.0, "radius_m": 300.0, "turn": "left"}]
    document = _mothers_with(
        _set(("events",), [{"kind": "mother_reroute", "at_s": 10, "system_id": 251, "segments": segments}])
    )
    simulator = build(document)
    assert simulator.config.mother_turn_radii_m == pytest.approx((0.95 * 100.0, 0.95 * 300.0))
    first, second = simulator.mothers
    missions = (first.navigator.mission, second.navigator.mission)
    fly_until(simulator, 11.0)
    assert first.navigator.mission == missions[0] and second.navigator.mission != missions[1]
    assert [(e.kind, e.uav_id, round(e.time_s, 6)) for e in simulator.recovery.events] == [
        ("mother_reroute", 251, 10.0)
    ]
    # Without a system id a reroute is the first mother's, as with one mother.
    unnamed = copy.deepcopy(document)
    del unnamed["events"][0]["system_id"]
    assert build(unnamed).config.mother_turn_radii_m == pytest.approx((0.95 * 300.0, 0.95 * 100.0))


def test_uploads_refuse_a_do_follow_that_names_no_system_id():
    assert mi.validate_item(follow_item(0, 251)) == mi.MISSION_ACCEPTED
    assert mi.validate_item(follow_item(0, 0)) == mi.MISSION_ACCEPTED  # "stop following"
    for bad in (251.5, 256, -1, math.nan, math.inf):
        assert mi.validate_item(follow_item(0, bad)) == mi.MISSION_INVALID_PARAM1, bad
    assert mi.planned_mother_id(()) is None
    assert mi.planned_mother_id((follow_item(0, 251), nav_item(1, mi.NAV_WAYPOINT, 0.0, 0.0))) == 251


def test_one_mother_logs_her_system_id_with_her_capture(build):
    # test_faults' capture: UAV 1 600 m ahead of the mother on her line, captured at t = 50 s.
    simulator = build(scenario_document(uavs=((1, 600.0, -3000.0, 90.0),)), mother_system_id=240)
    fly_until(simulator, 60.0)
    [capture] = simulator.recovery.events
    assert (capture.kind, capture.uav_id, capture.mother_id) == ("capture", 1, 240)
    assert capture.time_s == pytest.approx(50.0, abs=0.15)
