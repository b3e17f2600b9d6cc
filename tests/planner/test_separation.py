import itertools
import math

import numpy as np
import pytest

from planner import separation
from planner.path import Path, Pose, Segment
from planner.separation import (
    DEFAULT_GRID,
    BoxIndex,
    Flight,
    SweepGrid,
    block_closest_approaches,
    closest_approach,
    closest_pair,
    find_conflicts,
    flight_boxes,
    holding_course,
    time_grid,
    track_along_path,
)
from tests.planner.separation_reference import (
    all_pairs,
    dense_closest,
    pair_block_minima,
    pair_grid_closest,
    random_flight,
)


def test_head_on_offset_tracks_meet_at_their_offset():
    # Two UAVs 10 km apart flying towards each other on lines 300 m apart: closest 300 m at t = 50 s.
    grid = time_grid(120.0, 1.7)  # a step that does not land on the crossing time
    a = holding_course(1, Pose(0.0, 0.0, 0.0), 100.0, grid)
    b = holding_course(2, Pose(10000.0, 300.0, math.pi), 100.0, grid)
    approach = closest_approach(a, b, grid)
    assert approach.distance_m == pytest.approx(300.0, abs=1e-6)
    assert approach.time_s == pytest.approx(50.0, abs=1e-6)


def test_the_recovery_instant_is_checked_even_between_whole_seconds():
    # A is recovered at t = 40.9 s at (4090, 0); B flies north through (4090, 0) at exactly 40.9 s.
    path_a = Path(Pose(0.0, 0.0, 0.0), (Segment.line(20000.0),))
    path_b = Path(Pose(4090.0, -4090.0, math.pi / 2), (Segment.line(20000.0),))
    grid = time_grid(100.0, 1.0, including_s=[40.9])
    a = track_along_path(1, path_a, 100.0, 40.9, grid)
    b = track_along_path(2, path_b, 100.0, 100.0, grid)
    approach = closest_approach(a, b, grid)
    assert approach.distance_m == pytest.approx(0.0, abs=1e-6)
    assert approach.time_s == pytest.approx(40.9)
    # On a whole-second grid the last 0.9 s would be missed: 127 m instead of 0.
    coarse = time_grid(100.0, 1.0)
    missed = closest_approach(
        track_along_path(1, path_a, 100.0, 40.9, coarse), track_along_path(2, path_b, 100.0, 100.0, coarse), coarse
    )
    assert missed.distance_m > 100.0


def test_recovered_uav_leaves_the_air():
    grid = time_grid(200.0)
    path = Path(Pose(0.0, 0.0, 0.0), (Segment.line(20000.0),))
    a = track_along_path(1, path, 100.0, 40.0, grid)  # recovered at t = 40 s, 4 km out
    b = holding_course(2, Pose(10000.0, 0.0, math.pi), 100.0, grid)
    approach = closest_approach(a, b, grid)
    assert approach.distance_m == pytest.approx(10000.0 - 8000.0, abs=1e-6)
    assert approach.time_s == pytest.approx(40.0)


def random_swarm(seed: int, count: int = 36, horizon_s: float = 420.0, **kwargs) -> list[Flight]:
    rng = np.random.default_rng(seed)
    return [random_flight(rng, uav_id, horizon_s, **kwargs) for uav_id in range(count)]


def line_flight(uav_id, east_m, north_m, heading_rad, until_s, speed_m_s=100.0) -> Flight:
    return Flight(
        uav_id, Path(Pose(east_m, north_m, heading_rad), (Segment.line(speed_m_s * until_s + 1.0),)), speed_m_s, until_s
    )


# ----------------------------------------------------------------------------- boxes


@pytest.mark.parametrize("seed", range(4))
def test_boxes_contain_the_whole_flight_in_their_block_and_no_more(seed):
    grid = DEFAULT_GRID
    for flight in random_swarm(seed, count=12, horizon_s=700.0):
        boxes = flight_boxes(flight, grid)
        assert boxes.block_count == max(1, math.ceil(flight.airborne_until_s / grid.block_s))
        dense_s = np.append(np.arange(0.0, flight.airborne_until_s, 0.02), flight.airborne_until_s)
        east, north = flight.positions(dense_s)
        block = np.floor(dense_s / grid.block_s).astype(int)
        # A block edge belongs to both blocks it closes and opens.
        edge = np.isclose(dense_s, block * grid.block_s) & (block > 0)
        for blocks in (np.minimum(block, boxes.block_count - 1), np.where(edge, block - 1, block)):
            inside = blocks < boxes.block_count
            j, e, n = blocks[inside], east[inside], north[inside]
            assert np.all((boxes.east_min_m[j] <= e) & (e <= boxes.east_max_m[j]))
            assert np.all((boxes.north_min_m[j] <= n) & (n <= boxes.north_max_m[j]))
        # Exact boxes: no looser than the dense samples' own boxes by more than their spacing allows.
        for j in range(boxes.block_count):
            in_block = (dense_s >= j * grid.block_s - 1e-9) & (dense_s <= (j + 1) * grid.block_s + 1e-9)
            assert boxes.east_min_m[j] >= east[in_block].min() - 0.05
            assert boxes.east_max_m[j] <= east[in_block].max() + 0.05
            assert boxes.north_min_m[j] >= north[in_block].min() - 0.05
            assert boxes.north_max_m[j] <= north[in_block].max() + 0.05


def test_boxes_of_full_loops_are_their_circles():
    # Four laps anticlockwise of a 2 km circle centred at the origin, 126 s each at 100 m/s: each 300 s
    # block (the second one 200 s long) holds more than a whole lap.
    path = Path(Pose(2000.0, 0.0, math.pi / 2), (Segment(1 / 2000.0, 16000.0 * math.pi),))
    boxes = flight_boxes(Flight(1, path, 100.0, 500.0), SweepGrid(block_s=300.0))
    assert boxes.block_count == 2
    for j in range(2):
        for value in (boxes.east_max_m[j], boxes.north_max_m[j], -boxes.east_min_m[j], -boxes.north_min_m[j]):
            assert value == pytest.approx(2000.0, abs=0.02)


def test_sweep_grid_steps_must_nest():
    with pytest.raises(ValueError, match="whole number"):
        SweepGrid(fine_step_s=0.7, coarse_step_s=5.0)
    with pytest.raises(ValueError, match="whole number"):
        SweepGrid(coarse_step_s=7.0, block_s=60.0)
    with pytest.raises(ValueError, match="positive"):
        SweepGrid(block_s=0.0)


# ----------------------------------------------------------------------------- against brute force


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("radius_m", [500.0, 2500.0])
def test_conflicts_and_minimum_equal_an_all_pairs_brute_force(seed, radius_m):
    flights = random_swarm(seed, speeds_m_s=(60.0, 140.0))
    boxes = [flight_boxes(f) for f in flights]
    eligible = np.random.default_rng(seed).random(len(flights)) < 0.6
    for mask in (None, eligible):
        brute = all_pairs(flights, eligible=mask)
        expected = {pair: d for pair, d in brute.items() if d < radius_m}
        found = {(c.flight_a, c.flight_b): c.distance_m for c in find_conflicts(flights, boxes, radius_m, mask)}
        assert found.keys() == expected.keys()
        assert all(found[pair] == pytest.approx(expected[pair], abs=1e-6) for pair in found)
        closest = closest_pair(flights, boxes, radius_m, mask)
        best_pair = min(brute, key=brute.get)
        assert closest.distance_m == pytest.approx(brute[best_pair], abs=1e-6)
        assert (closest.approach.flight_a, closest.approach.flight_b) == best_pair
        assert pair_grid_closest(flights[best_pair[0]], flights[best_pair[1]])[1] == pytest.approx(
            closest.approach.time_s, abs=1e-6
        )
    assert len(expected) > 0  # the swarm is crowded enough for the comparison to mean something


@pytest.mark.parametrize("seed", range(3))
def test_the_broad_phase_keeps_every_block_in_which_a_pair_comes_within_the_radius(seed):
    flights = random_swarm(seed, count=30, speeds_m_s=(60.0, 140.0))
    boxes = [flight_boxes(f) for f in flights]
    for radius_m in (300.0, 1000.0, 4000.0):
        candidates = BoxIndex(boxes, radius_m).pairs()
        kept = set(
            zip(candidates.flight_a.tolist(), candidates.flight_b.tolist(), candidates.block.tolist(), strict=True)
        )
        close = 0
        for i, j in itertools.combinations(range(len(flights)), 2):
            for block, distance in pair_block_minima(flights[i], flights[j]).items():
                if distance <= radius_m:
                    assert (i, j, block) in kept
                    close += 1
        assert close > 0
        # The box gap never exceeds the closest approach in that block.
        exact, _ = block_closest_approaches(flights, candidates.flight_a, candidates.flight_b, candidates.block)
        assert np.all(candidates.lower_bound_m <= exact + 1e-6)


@pytest.mark.parametrize("seed", range(3))
def test_the_screened_narrow_phase_is_exact_below_its_threshold(seed):
    flights = random_swarm(seed, count=24, speeds_m_s=(60.0, 140.0))
    candidates = BoxIndex([flight_boxes(f) for f in flights], 3000.0).pairs()
    full, full_time = block_closest_approaches(flights, candidates.flight_a, candidates.flight_b, candidates.block)
    for below_m in (200.0, 800.0, 3000.0):
        screened, screened_time = block_closest_approaches(
            flights, candidates.flight_a, candidates.flight_b, candidates.block, below_m=below_m
        )
        under = full < below_m
        assert under.any() and (~under).any()
        np.testing.assert_allclose(screened[under], full[under], atol=1e-9)
        np.testing.assert_allclose(screened_time[under], full_time[under], atol=1e-9)
        assert np.all(screened[~under] >= below_m)


def test_one_against_all_finds_what_all_pairs_finds():
    flights = random_swarm(7, count=30)
    boxes = [flight_boxes(f) for f in flights]
    index = BoxIndex(boxes, 800.0)
    candidates = index.pairs()
    for i in range(len(flights)):
        ignore = np.zeros(len(flights), dtype=bool)
        ignore[i] = True
        others, blocks = index.against(boxes[i], ignore)
        mine = (candidates.flight_a == i) | (candidates.flight_b == i)
        partner = np.where(candidates.flight_a == i, candidates.flight_b, candidates.flight_a)[mine]
        assert sorted(zip(others.tolist(), blocks.tolist(), strict=True)) == sorted(
            zip(partner.tolist(), candidates.block[mine].tolist(), strict=True)
        )


def test_small_chunks_change_nothing(monkeypatch):
    flights = random_swarm(3)
    boxes = [flight_boxes(f) for f in flights]
    expected = find_conflicts(flights, boxes, 2500.0)
    closest = closest_pair(flights, boxes, 500.0)
    monkeypatch.setattr(separation, "_PAIR_CHUNK", 7)
    monkeypatch.setattr(separation, "_NARROW_CHUNK", 5)
    assert find_conflicts(flights, boxes, 2500.0) == expected
    assert closest_pair(flights, boxes, 500.0).approach == closest.approach


def test_pairs_within_the_swarm_match_the_dense_continuous_motion():
    # The fine grid is the planner's model of the motion; against 0.05 s samples it errs by well under a metre.
    flights = random_swarm(11, count=20)
    boxes = [flight_boxes(f) for f in flights]
    for conflict in find_conflicts(flights, boxes, 2000.0):
        dense = dense_closest(flights[conflict.flight_a], flights[conflict.flight_b])
        assert conflict.distance_m == pytest.approx(dense, abs=0.5)


# ----------------------------------------------------------------------------- adversarial pairs

SAFE_M = 500.0


def _conflict(a: Flight, b: Flight, safe_m: float = SAFE_M):
    flights = [a, b]
    boxes = [flight_boxes(f) for f in flights]
    found = find_conflicts(flights, boxes, safe_m)
    others, _ = BoxIndex(boxes[1:], safe_m).against(boxes[0])
    # Whatever finds the pair must agree: the all-pairs sweep and one UAV against the others.
    assert bool(found) <= bool(others.size)
    return found[0].distance_m if found else None


@pytest.mark.parametrize("offset_m", [SAFE_M - 1.0, SAFE_M + 1.0])
@pytest.mark.parametrize("meet_s", [59.75, 60.0, 60.3, 119.9])
def test_head_on_at_twice_the_speed_near_the_safe_distance(offset_m, meet_s):
    # Lines offset_m apart, closing at 200 m/s; they pass abeam at meet_s, often right at a block edge.
    a = line_flight(1, 0.0, 0.0, 0.0, 400.0)
    b = line_flight(2, 200.0 * meet_s, offset_m, math.pi, 400.0)
    distance = _conflict(a, b)
    if offset_m < SAFE_M:
        assert distance == pytest.approx(offset_m, abs=1e-6)
    else:
        assert distance is None


@pytest.mark.parametrize("offset_m", [SAFE_M - 1.0, SAFE_M + 1.0])
def test_crossing_at_right_angles_between_fine_nodes(offset_m):
    # B crosses A's line behind A; closest approach offset_m, at an instant that is no fine node.
    a = line_flight(1, 0.0, 0.0, 0.0, 300.0)
    meet_s = 77.77
    # Relative motion (-100, 100) m/s; B sits offset_m * sqrt(2) further along A's line at meet_s.
    b = line_flight(2, 100.0 * meet_s + offset_m * math.sqrt(2.0), -100.0 * meet_s, math.pi / 2, 300.0)
    distance = _conflict(a, b)
    assert (distance is not None) == (offset_m < SAFE_M)
    if distance is not None:
        assert distance == pytest.approx(offset_m, abs=1e-6)


def test_a_conflict_only_in_the_last_moments_before_a_recovery():
    # A lands at 130.3 s; B closes head-on at 200 m/s and is SAFE_M - 1 m away at that instant, more
    # than SAFE_M until 0.005 s before it: only the recovery instant as a grid node reveals it.
    landing_s = 130.3
    a = line_flight(1, 0.0, 0.0, 0.0, landing_s)
    b_east = 100.0 * landing_s + (SAFE_M - 1.0) + 100.0 * landing_s
    b = line_flight(2, b_east, 0.0, math.pi, 400.0)
    assert _conflict(a, b) == pytest.approx(SAFE_M - 1.0, abs=1e-6)
    # Half a second earlier they were SAFE_M + 99 m apart.
    assert pair_grid_closest(Flight(1, a.path, 100.0, 130.0), b)[0] == pytest.approx(SAFE_M + 59.0, abs=1e-6)


def test_uavs_that_touch_only_at_a_recovery_instant_between_fine_nodes():
    # A is recovered at t = 40.9 s at (4090, 0); B flies north through (4090, 0) at exactly 40.9 s.
    a = line_flight(1, 0.0, 0.0, 0.0, 40.9)
    b = line_flight(2, 4090.0, -4090.0, math.pi / 2, 100.0)
    assert _conflict(a, b) == pytest.approx(0.0, abs=1e-6)


def test_overtaking_at_different_speeds():
    # B, at 60 m/s, is overtaken by A at 140 m/s on a parallel line SAFE_M - 1 m away, at t = 181.3 s.
    a = line_flight(1, 0.0, 0.0, 0.0, 400.0, speed_m_s=140.0)
    b = line_flight(2, 80.0 * 181.3, SAFE_M - 1.0, 0.0, 400.0, speed_m_s=60.0)
    assert _conflict(a, b) == pytest.approx(SAFE_M - 1.0, abs=1e-6)


# ----------------------------------------------------------------------------- the minimum's edge cases


def test_the_minimum_is_searched_beyond_the_first_close_pair_found():
    # Within 500 m of each other's boxes only A and B: their paths cross 34.5 s apart, closest 636 m. C and
    # D fly side by side 560 m apart, far away: not candidates at 500 m, yet the closest pair.
    flights = [
        line_flight(1, 0.0, 0.0, 0.0, 100.0),
        line_flight(2, 3000.0, -3900.0, math.pi / 2, 100.0),
        line_flight(3, 100000.0, 0.0, 0.0, 100.0),
        line_flight(4, 100000.0, 560.0, 0.0, 100.0),
    ]
    boxes = [flight_boxes(f) for f in flights]
    assert all_pairs(flights)[(0, 1)] == pytest.approx(450.0 * math.sqrt(2.0), abs=1e-6)
    found = closest_pair(flights, boxes, 500.0)
    assert (found.approach.flight_a, found.approach.flight_b) == (2, 3)
    assert found.distance_m == pytest.approx(560.0, abs=1e-6)


def test_the_minimum_is_inf_when_fewer_than_two_fly_and_the_cap_beyond_it():
    lonely = [line_flight(1, 0.0, 0.0, 0.0, 100.0)]
    assert closest_pair(lonely, [flight_boxes(lonely[0])], 500.0).distance_m == math.inf
    pair = [line_flight(1, 0.0, 0.0, 0.0, 100.0), line_flight(2, 0.0, 80000.0, 0.0, 100.0)]
    boxes = [flight_boxes(f) for f in pair]
    assert closest_pair(pair, boxes, 500.0, eligible=np.zeros(2, dtype=bool)).distance_m == math.inf
    found = closest_pair(pair, boxes, 500.0)
    assert found.distance_m == pytest.approx(80000.0) and found.approach.time_s == pytest.approx(0.0)
    beyond = closest_pair(pair, boxes, 500.0, cap_m=50000.0)
    assert beyond.approach is None and beyond.distance_m == 50000.0


def test_arc_sampling_error_is_below_a_metre():
    # Two UAVs on concentric circles (radii 2000 and 2600 m) at the same angular rate: always 600 m apart.
    grid = time_grid(300.0)
    omega = 100.0 / 2000.0
    inner = Path(Pose(2000.0, 0.0, math.pi / 2), (Segment(1 / 2000.0, 2000.0 * omega * 300),))
    outer = Path(Pose(2600.0, 0.0, math.pi / 2), (Segment(1 / 2600.0, 2600.0 * omega * 300),))
    a = track_along_path(1, inner, 100.0, 300.0, grid)
    b = track_along_path(2, outer, 130.0, 300.0, grid)
    assert closest_approach(a, b, grid).distance_m == pytest.approx(600.0, abs=1.0)
    assert np.all(np.isfinite(a.east_m))
