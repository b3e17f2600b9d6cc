"""Problems built from the paper's Table 4 swarm for planner tests (paper units: km, deg CCW from east)."""

from __future__ import annotations

import json
import math
from pathlib import Path as FilePath

from planner.path import Path, Pose, Segment
from planner.problem import RecoveryParameters, RecoveryProblem, SolverSettings, UavState

TABLES = json.loads((FilePath(__file__).parents[1] / "reference/paper_tables.json").read_text())

# A manoeuvring route of ours (the paper only draws its routes): 300 km of lines and arcs.
MANEUVERING_ROUTE = Path(
    Pose(0.0, 100000.0, 0.0), (Segment.line(100000.0), Segment.arc(10000.0, math.pi / 2), Segment.line(184292.0))
)


def table4_problem(uav_count: int, route: Path = MANEUVERING_ROUTE, **solver) -> RecoveryProblem:
    rows = TABLES["table4_swarm"][:uav_count]
    uavs = tuple(
        UavState(
            row["id"], Pose(row["x_km"] * 1000.0, row["y_km"] * 1000.0, math.radians(row["heading_deg_ccw_from_east"]))
        )
        for row in rows
    )
    return RecoveryProblem(uavs, route, RecoveryParameters(), SolverSettings(**solver))
