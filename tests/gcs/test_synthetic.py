"""The synthetic swarm generator: what the scaling benchmark and the tests plan on."""

import numpy as np
import pytest

from gcs.convert import path_from_model
from gcs.scenario_io import to_problem
from gcs.synthetic import SyntheticSwarm, synthetic_scenario
from planner.route import locate_on_route


@pytest.mark.parametrize(("uav_count", "seed"), [(1, 0), (30, 4), (200, 1)])
def test_a_swarm_is_what_its_description_says(uav_count, seed):
    swarm = SyntheticSwarm(uav_count, seed)
    scenario = synthetic_scenario(swarm)
    problem = to_problem(scenario)  # a valid planner problem
    route = path_from_model(scenario.mother.route)
    assert len(scenario.uavs) == uav_count and len({u.id for u in scenario.uavs}) == uav_count
    assert route.length_m == pytest.approx(max(swarm.min_route_m, 1.6 * uav_count * 60.0 * 150.0), abs=1e-6)
    kinds = [s.kind for s in scenario.mother.route.segments]
    assert kinds[0] == "line" and ("arc" in kinds or route.length_m < 200_000)
    turns = [s.turn for s in scenario.mother.route.segments if s.kind == "arc"]
    assert all(a != b for a, b in zip(turns, turns[1:], strict=False))  # a zig-zag: turns alternate
    positions = np.array([[u.east_m, u.north_m] for u in scenario.uavs])
    gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1) + np.eye(uav_count) * 1e9
    assert gaps.min() >= swarm.min_start_spacing_m
    for uav in scenario.uavs[:40]:
        # Within 150 km of the route (each is 20-150 km beside its own leg; another leg may pass nearer).
        nearest = locate_on_route(route, uav.east_m, uav.north_m)
        assert nearest.distance_m <= 150_000.0 + 1.0
    assert problem.work.uav_count == uav_count


def test_same_seed_same_scenario_other_seed_another():
    first = synthetic_scenario(SyntheticSwarm(50, 7)).model_dump_json()
    assert first == synthetic_scenario(SyntheticSwarm(50, 7)).model_dump_json()
    assert first != synthetic_scenario(SyntheticSwarm(50, 8)).model_dump_json()


def test_a_swarm_needs_at_least_one_uav():
    with pytest.raises(ValueError, match="uav_count"):
        SyntheticSwarm(0)
