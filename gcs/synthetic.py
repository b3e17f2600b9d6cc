"""Seeded synthetic scenarios: swarms and routes nobody hand-picked, for the scaling benchmark, the
tests and anyone who wants to try the planner on something other than the bundled examples.

The route is a long zig-zag of straight legs joined by arcs that turn alternately left and right, so the
mother makes slow net progress and the UAVs, slower than she is, can still cut across to meet her. The UAVs
are scattered 20-150 km to either side of the first 70 % of the route, with random headings. The route is
long enough for every UAV at the service time: its length is `route_factor` times N * tau * V_m (the
route the mother flies while serving N UAVs back to back), and at least `min_route_m`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from gcs.convert import segment_to_model
from gcs.schemas import (
    MotherModel,
    MotherRouteModel,
    PoseModel,
    RecoveryModel,
    ScenarioModel,
    SolverModel,
    UavStateModel,
)
from planner.angles import math_rad_to_compass_deg
from planner.path import Path, Pose, Segment


@dataclass(frozen=True, slots=True)
class SyntheticSwarm:
    """What to generate. Defaults are the paper's speeds, turn radius and service time."""

    uav_count: int
    seed: int = 0
    mother_speed_m_s: float = 150.0
    service_time_s: float = 60.0
    route_factor: float = 1.6
    min_route_m: float = 400_000.0
    leg_length_m: tuple[float, float] = (80_000.0, 200_000.0)
    turn_radius_m: tuple[float, float] = (20_000.0, 40_000.0)
    # Each turn swings the course by this much, alternately left and right: legs at +-60..75 degrees
    # to the mean course, so the net progress is a third to a half of the distance flown.
    turn_deg: tuple[float, float] = (120.0, 150.0)
    lateral_offset_m: tuple[float, float] = (20_000.0, 150_000.0)
    scattered_fraction: float = 0.7
    # No two UAVs start closer than this: a swarm already inside its safe separation cannot be planned apart.
    min_start_spacing_m: float = 2_000.0

    def __post_init__(self) -> None:
        if not isinstance(self.uav_count, int) or self.uav_count < 1:
            raise ValueError(f"uav_count must be a positive integer, got {self.uav_count!r}")


def zigzag_route(rng: np.random.Generator, length_m: float, swarm: SyntheticSwarm) -> Path:
    """Legs and alternating arcs from the origin, heading north, exactly length_m long."""
    segments: list[Segment] = []
    flown_m, side = 0.0, 1.0 if rng.random() < 0.5 else -1.0
    first_turn = True
    while flown_m < length_m:
        leg = Segment.line(min(rng.uniform(*swarm.leg_length_m), length_m - flown_m))
        segments.append(leg)
        flown_m += leg.length_m
        if flown_m >= length_m:
            break
        # The first turn only swings half as far, so the legs lie symmetrically about the mean course.
        turn_rad = math.radians(rng.uniform(*swarm.turn_deg)) * (0.5 if first_turn else 1.0)
        first_turn = False
        arc = Segment.arc(rng.uniform(*swarm.turn_radius_m), side * turn_rad)
        if flown_m + arc.length_m > length_m:  # no room for the turn: finish straight, exactly on length
            segments.append(Segment.line(length_m - flown_m))
            break
        segments.append(arc)
        flown_m += arc.length_m
        side = -side
    return Path(Pose(0.0, 0.0, math.pi / 2.0), tuple(segments))


def _scattered_positions(rng: np.random.Generator, route: Path, swarm: SyntheticSwarm) -> tuple[np.ndarray, np.ndarray]:
    """UAV positions beside the route's first part, redrawn until none is within min_start_spacing_m of another."""
    n = swarm.uav_count
    east_m, north_m = np.empty(n), np.empty(n)
    redraw = np.arange(n)
    for _ in range(100):
        along_m = rng.uniform(0.0, swarm.scattered_fraction * route.length_m, redraw.size)
        beside = route.sample(along_m)
        offset_m = rng.uniform(*swarm.lateral_offset_m, redraw.size) * np.where(rng.random(redraw.size) < 0.5, 1, -1)
        east_m[redraw] = beside.east_m - offset_m * np.sin(beside.heading_rad)
        north_m[redraw] = beside.north_m + offset_m * np.cos(beside.heading_rad)
        tree = cKDTree(np.column_stack((east_m, north_m)))
        pairs = tree.query_pairs(swarm.min_start_spacing_m, output_type="ndarray")
        if not pairs.size:
            return east_m, north_m
        redraw = np.unique(pairs.max(axis=1))  # the later of each close pair is drawn again
    raise ValueError(f"cannot place {n} UAVs {swarm.min_start_spacing_m:g} m apart beside this route")


def synthetic_scenario(swarm: SyntheticSwarm) -> ScenarioModel:
    """A scenario in the JSON format of examples/, built from the seed alone (same seed, same file)."""
    rng = np.random.default_rng(swarm.seed)
    n = swarm.uav_count
    length_m = max(swarm.min_route_m, swarm.route_factor * n * swarm.service_time_s * swarm.mother_speed_m_s)
    route = zigzag_route(rng, length_m, swarm)
    east_m, north_m = _scattered_positions(rng, route, swarm)
    heading_rad = rng.uniform(0.0, 2.0 * math.pi, n)
    uavs = [
        UavStateModel(
            id=index + 1,
            east_m=round(float(e), 1),
            north_m=round(float(nn), 1),
            heading_deg=round(math_rad_to_compass_deg(float(h)), 3),
        )
        for index, (e, nn, h) in enumerate(zip(east_m, north_m, heading_rad, strict=True))
    ]
    segments = [segment_to_model(segment) for segment in route.segments]
    start = PoseModel(east_m=0.0, north_m=0.0, heading_deg=0.0)
    return ScenarioModel(
        name=f"synthetic{n}_seed{swarm.seed}",
        description=(
            f"Synthetic swarm of {n} UAVs (gcs.synthetic, seed {swarm.seed}): a "
            f"{route.length_m / 1000:.0f} km zig-zag route, UAVs 20-150 km beside its first 70 %, "
            f"random headings."
        ),
        # model_validate checks the start and the segments as a route's (LocalPoseModel, RouteSegmentModel).
        mother=MotherModel(
            speed_m_s=swarm.mother_speed_m_s,
            route=MotherRouteModel.model_validate({"start": start, "segments": segments}),
        ),
        recovery=RecoveryModel(service_time_s=swarm.service_time_s),
        uavs=uavs,
        solver=SolverModel(),
    )
