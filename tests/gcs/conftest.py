"""A hand-made scenario and a hand-made plan whose geometry is known in closed form.

The mother flies east from the origin at 150 m/s along a 300 km line.
UAV 1 starts 20 km ahead of her on her line, heading east at 100 m/s: she catches it when
150 t = 20000 + 100 t, at t = 400 s, 60 km east, on a straight 40 km path.
UAV 2 starts at (80 km, -4 km) heading east: a left then a right quarter turn of radius 2 km bring it
onto her line at 84 km, then it flies straight. 150 t = 84000 + L and 100 t = 2000 pi + L give
t = (84000 - 2000 pi) / 50.
UAV 3 is far behind her and has no window.
"""

from __future__ import annotations

import math

import pytest

from gcs.schemas import ScenarioModel
from planner.path import Path, Pose, Segment
from planner.result import RecoveryPlan, SolverReport, SolverStatus, TimeWindow, UavPlan

SERVICE_TIME_S = 60.0
UAV1_RECOVERY_S = 400.0
UAV2_RECOVERY_S = (84000.0 - 2000.0 * math.pi) / 50.0


def hand_made_scenario_data() -> dict:
    return {
        "name": "hand-made",
        "mother": {
            "speed_m_s": 150.0,
            "route": {
                "start": {"east_m": 0.0, "north_m": 0.0, "heading_deg": 90.0},
                "segments": [{"kind": "line", "length_m": 300000.0}],
            },
            "system_id": 200,
        },
        "uavs": [
            {"id": 1, "east_m": 20000.0, "north_m": 0.0, "heading_deg": 90.0, "system_id": 11},
            {"id": 2, "east_m": 80000.0, "north_m": -4000.0, "heading_deg": 90.0, "system_id": 12},
            {"id": 3, "east_m": -50000.0, "north_m": 50000.0, "heading_deg": 0.0},
        ],
    }


@pytest.fixture
def scenario_data() -> dict:
    return hand_made_scenario_data()


@pytest.fixture
def scenario() -> ScenarioModel:
    return ScenarioModel.model_validate(hand_made_scenario_data())


def hand_made_plan(min_separation_m: float = 4000.0) -> RecoveryPlan:
    east = 0.0  # planner heading of east, CCW from east
    path_1 = Path(Pose(20000.0, 0.0, east), (Segment.line(100.0 * UAV1_RECOVERY_S),))
    line_2 = 100.0 * UAV2_RECOVERY_S - 2000.0 * math.pi
    path_2 = Path(
        Pose(80000.0, -4000.0, east),
        (Segment.arc(2000.0, math.pi / 2), Segment.arc(2000.0, -math.pi / 2), Segment.line(line_2)),
    )
    completion_s = UAV2_RECOVERY_S + SERVICE_TIME_S
    uavs = (
        UavPlan(
            1,
            True,
            (TimeWindow(350.0, 2000.0),),
            recovery_time_s=UAV1_RECOVERY_S,
            recovery_pose=Pose(60000.0, 0.0, east),
            path=path_1,
            homotopy="dubins",
            base_word="LSL",
        ),
        UavPlan(
            2,
            True,
            (TimeWindow(1500.0, 1700.0), TimeWindow(1800.0, 2000.0)),
            recovery_time_s=UAV2_RECOVERY_S,
            recovery_pose=Pose(150.0 * UAV2_RECOVERY_S, 0.0, east),
            path=path_2,
            homotopy="dubins",
            base_word="LSR",
        ),
        UavPlan(3, False, (), reason="no recovery window: the mother never comes within reach"),
    )
    return RecoveryPlan(
        objective=0.5 * 2 / 3 + 0.5 * SERVICE_TIME_S * 2 / completion_s,
        recovered_count=2,
        completion_time_s=completion_s,
        sequence=(1, 2),
        solver=SolverReport("exact", SolverStatus.OPTIMAL, 0.01),
        min_separation_m=min_separation_m,
        min_separation_pair=(1, 2) if math.isfinite(min_separation_m) else None,
        separation_ok=True,
        uavs=uavs,
    )


@pytest.fixture
def plan() -> RecoveryPlan:
    return hand_made_plan()
