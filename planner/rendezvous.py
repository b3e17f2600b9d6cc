"""Stage 3: from a schedule to flyable paths, using the homotopies' free choices to keep UAVs apart.

A schedule fixes, for each recovered UAV, the route sample where it meets the mother; the path length
follows (speed * time). What is still free is each construction's side and the position of its loop
or legged bump along the straight segment (planner.homotopy.PathVariant). Those choices are searched
greedily so that no recovered UAV comes closer than the safe separation to any other airborne UAV.

Separation is checked by planner.separation's sweep: per UAV and time block, a box that contains its
path; only pairs whose boxes come within the safe separation are computed exactly. A schedule's boxes
are indexed once; when the greedy search moves a UAV to another variant, only that UAV's boxes change,
so they are kept beside the index (and the index rebuilt once many have moved).

Paths and their boxes are cached by (UAV, recovery sample, variant), in bounded least-recently-used
caches, because the GA's death penalty asks about many schedules that share most of their UAVs' paths.

Several mothers (planner.fleet_solve): the samples are every mother's route samples end to end, with
`sample_owner` naming each sample's mother, and the mothers fly as fixed flights. A recovered UAV must keep the
safe separation from every other airborne UAV and from every mother but her own (whom it joins); the fixed
flights never move, and conflicts with them are removed with the same variant search.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Generic, TypeVar, cast

import numpy as np

from planner.dubins import dubins_word_paths_many
from planner.errors import PlannerError, UncoveredLengthError
from planner.homotopy import PathVariant, ShapedPath, shape_from_words
from planner.problem import RecoveryProblem
from planner.route import RouteSamples
from planner.separation import (
    DEFAULT_GRID,
    BoxIndex,
    ClosestApproach,
    Flight,
    FlightBoxes,
    PairApproach,
    SeparationReport,
    block_closest_approaches,
    boxes_within,
    closest_pair,
    flight_boxes,
    pair_minima,
)

# Tried in order. The default loiters first, in the tightest loops, at the start of the straight segment:
# near where the UAV is, where the swarm is spread out, rather than on the way in, where paths converge on
# the route (on 1000-UAV synthetic swarms it starts with a seventh of the conflicts of mid-segment loops as wide
# as 2R). Then its mirror image, the loops moved along the segment, the widest loops, and the other (Dubins
# word, construction) options that make the length, which leave with another first turn or approach the
# recovery point another way. A variant that does not exist for a path is skipped.
_SHAPES = ((1, 0.0), (-1, 0.0), (1, 0.15), (-1, 0.15), (1, 0.5), (-1, 0.5), (1, 0.85), (-1, 0.85))
_OTHER_OPTION_SHAPES = ((1, 0.0), (-1, 0.0), (1, 0.5), (-1, 0.5))
VARIANTS = tuple(
    PathVariant(side, position, 0, tight) for tight in (True, False) for side, position in _SHAPES
) + tuple(
    PathVariant(side, position, option, True) for option in range(1, 6) for side, position in _OTHER_OPTION_SHAPES
)
NOT_RECOVERED = -1
FIXED_FLIGHT = -2  # the sample field of a fixed flight's cache key
# Paths and boxes kept: enough for the GA's thousands of schedules of a small swarm to share them,
# and for one plan of a large swarm (its N paths and the variants tried) to fit.
MIN_CACHED_KEYS = 4096
CACHED_KEYS_PER_UAV = 3
# Pair results kept (about 200 bytes each).
CACHED_PAIRS = 1 << 16
# Pairs of variants that keep two stuck UAVs apart, checked against everyone else, before giving up on them.
PAIR_TRIALS = 40
# Moved UAVs are compared one by one beside the index; past this many the index is rebuilt.
MAX_MOVED_BESIDE_INDEX = 32

Key = tuple[int, int, int]  # (UAV index, recovery sample index or NOT_RECOVERED, variant index)
CacheKey = TypeVar("CacheKey")
CacheValue = TypeVar("CacheValue")


@dataclass(frozen=True)
class RendezvousPaths:
    """The paths for one schedule and how well they keep the swarm apart.

    Minimum distances are exact (on the separation fine grid); inf when fewer than two UAVs fly (or none
    is recovered, for `separation`); planner.separation.REPORT_RADIUS_CAP_M, with no closest pair, when no
    pair comes within that cap; nan when plan(report=False).
    """

    paths: dict[int, ShapedPath]  # by UAV index (row in the problem), recovered UAVs only
    separation: SeparationReport  # over pairs with at least one recovered UAV
    overall_min_distance_m: float  # over every pair of airborne UAVs, unrecovered ones included
    overall_closest: ClosestApproach | None
    keys: dict[int, Key] = field(default_factory=dict)  # every UAV's final (UAV, sample, variant)
    # Conflicts between a recovered UAV and a fixed flight (a mother it does not join), also in `separation`.
    fixed_conflicts: tuple[FixedApproach, ...] = ()
    # The (flight, flight) of each of separation.conflicts: UAV rows, and len(uavs) + f for fixed flight f.
    conflict_flights: tuple[tuple[int, int], ...] = ()


@dataclass(frozen=True, slots=True)
class FixedApproach:
    """A recovered UAV (by row) closer than the safe separation to a fixed flight (by index into fixed_flights)."""

    uav_index: int
    fixed_index: int
    distance_m: float
    time_s: float


@dataclass
class SweepStats:
    """What the separation checks have done since the planner was made (for benchmarks)."""

    schedules: int = 0  # plan() calls
    candidate_pairs: int = 0  # distinct pairs the broad phase could not clear, in whole-schedule checks
    exact_blocks: int = 0  # (pair, time block)s handed to the narrow phase (screened, then exact)


class _LruCache(Generic[CacheKey, CacheValue]):
    def __init__(self, capacity: int):
        self._capacity = capacity
        self._items: OrderedDict[CacheKey, CacheValue] = OrderedDict()

    def get(self, key: CacheKey) -> CacheValue | None:
        value = self._items.get(key)
        if value is not None:
            self._items.move_to_end(key)
        return value

    def put(self, key: CacheKey, value: CacheValue) -> None:
        self._items[key] = value
        self._items.move_to_end(key)
        while len(self._items) > self._capacity:
            self._items.popitem(last=False)

    def __contains__(self, key: object) -> bool:
        return key in self._items

    def __len__(self) -> int:
        return len(self._items)


class _Schedule:
    """The UAVs' current keys during one plan call, their flights and boxes, and a box index over them.

    Boxes of UAVs moved since the index was built are marked stale in it and compared directly instead.
    """

    def __init__(
        self,
        keys: dict[int, Key],
        tracks: list[tuple[Flight, FlightBoxes]],
        safe_m: float,
        max_extent_m: float,
        fixed: Sequence[tuple[Flight, FlightBoxes]] = (),
        joins: np.ndarray | None = None,
    ):
        self.keys = keys
        self.uav_count = len(keys)
        # Fixed flights (the mothers) follow the UAVs: flight uav_count + f is fixed flight f.
        self.flights = [flight for flight, _ in tracks] + [flight for flight, _ in fixed]
        self.boxes = [boxes for _, boxes in tracks] + [boxes for _, boxes in fixed]
        self.recovered = np.array([keys[i][1] != NOT_RECOVERED for i in range(len(keys))], dtype=bool)
        self.eligible = np.concatenate((self.recovered, np.zeros(len(fixed), dtype=bool)))
        # The flight index of the fixed flight each UAV joins (-1: none): that pair is exempt.
        self.joins = np.full(len(self.flights), -1, dtype=np.int64) if joins is None else joins
        self.all_keys: dict[int, Key] = dict(keys)
        self.all_keys.update({self.uav_count + f: (self.uav_count + f, FIXED_FLIGHT, 0) for f in range(len(fixed))})
        self._safe_m = safe_m
        self._max_extent_m = max_extent_m
        self._rebuild()

    def exempt(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether each flight pair is a UAV and the mother it joins."""
        # (The cast: numpy's stubs type == on arrays as Any; it is a boolean array.)
        return cast(np.ndarray, (self.joins[a] == b) | (self.joins[b] == a))

    def _rebuild(self) -> None:
        self._index: BoxIndex | None = BoxIndex(self.boxes, self._safe_m, self._max_extent_m)
        self._stale = np.zeros(len(self.boxes), dtype=bool)
        self._moved: list[int] = []

    def drop_index(self) -> None:
        """Free the index (the minimum's search builds its own): near() cannot be used after this."""
        self._index = None

    @property
    def index(self) -> BoxIndex:
        """The box index (of the boxes as at its last rebuild, see move)."""
        if self._index is None:
            raise PlannerError("internal: a schedule's box index was used after drop_index()")
        return self._index

    def move(self, uav_index: int, key: Key, track: tuple[Flight, FlightBoxes]) -> None:
        self.keys[uav_index] = key
        self.flights[uav_index], self.boxes[uav_index] = track
        if not self._stale[uav_index]:
            self._stale[uav_index] = True
            self._moved.append(uav_index)
        if len(self._moved) > MAX_MOVED_BESIDE_INDEX:
            self._rebuild()

    def near(self, uav_index: int, boxes: FlightBoxes) -> tuple[np.ndarray, np.ndarray]:
        """(other UAV, block) wherever another UAV's current boxes come within the safe separation of boxes."""
        ignore = self._stale.copy()
        ignore[uav_index] = True
        others, blocks = self.index.against(boxes, ignore)
        found_others, found_blocks = [others], [blocks]
        for other in self._moved:
            if other != uav_index:
                near_blocks = boxes_within(boxes, self.boxes[other], self._safe_m)
                found_others.append(np.full(near_blocks.size, other, dtype=np.int64))
                found_blocks.append(near_blocks)
        return np.concatenate(found_others), np.concatenate(found_blocks)


class RendezvousPlanner:
    """Builds and caches paths and their boxes for one problem. Not thread-safe."""

    def __init__(
        self,
        problem: RecoveryProblem,
        samples: RouteSamples,
        fixed_flights: Sequence[Flight] = (),
        sample_owner: np.ndarray | None = None,
    ):
        """problem gives the swarm and the parameters (UAV speed, turn radius, safe separation), samples the
        recovery points. With several mothers, samples are all their routes' samples, sample_owner[k] the index
        into fixed_flights of the mother who passes sample k, and fixed_flights the mothers' flights."""
        self._problem = problem
        self._samples = samples
        # (The samples of several routes are not in time order: the horizon is the latest.)
        self._horizon_s = float(np.max(samples.times_s))
        self._grid = DEFAULT_GRID
        self._fixed = [(flight, flight_boxes(flight, self._grid)) for flight in fixed_flights]
        self._sample_owner = sample_owner
        if self._fixed and (sample_owner is None or len(sample_owner) != len(samples)):
            raise PlannerError("internal: fixed flights need the owner of every sample")
        capacity = max(MIN_CACHED_KEYS, CACHED_KEYS_PER_UAV * len(problem.uavs))
        # A shape is None where its variant's option does not exist for that path.
        self._shapes: _LruCache[Key, ShapedPath | None] = _LruCache(capacity)
        self._tracks: _LruCache[Key, tuple[Flight, FlightBoxes]] = _LruCache(capacity)
        self._approaches: _LruCache[tuple[Key, Key], tuple[float, float]] = _LruCache(CACHED_PAIRS)
        self.stats = SweepStats()

    @property
    def problem(self) -> RecoveryProblem:
        return self._problem

    # --- paths, flights and boxes

    def shaped_path(self, key: Key) -> ShapedPath | None:
        """The path of a key; None for a variant whose option does not exist for it."""
        if key not in self._shapes:
            self._prepare_shapes([key])
        return self._shapes.get(key)

    def _flown_path(self, key: Key) -> ShapedPath:
        """The path of a key a schedule flies: recovered, with a variant that exists (plan only picks those)."""
        shaped = self.shaped_path(key)
        if shaped is None:
            raise PlannerError(f"internal: UAV row {key[0]} has no path variant {key[2]} for recovery sample {key[1]}")
        return shaped

    def _prepare_shapes(self, keys: Iterable[Key]) -> None:
        """Build the missing paths; their Dubins words in one vectorised call."""
        missing = [k for k in dict.fromkeys(keys) if k[1] != NOT_RECOVERED and k not in self._shapes]
        if not missing:
            return
        params = self._problem.parameters
        goals = [self._samples.pose(k[1]) for k in missing]
        words = dubins_word_paths_many(
            [self._problem.uavs[k[0]].pose for k in missing], goals, params.uav_turn_radius_m
        )
        for key, goal, word_paths in zip(missing, goals, words, strict=True):
            length_m = params.uav_speed_m_s * float(self._samples.times_s[key[1]])
            try:
                shaped = shape_from_words(word_paths, goal, params.uav_turn_radius_m, length_m, VARIANTS[key[2]])
            except UncoveredLengthError:
                if key[2] == 0:
                    raise  # the schedule's own sample is always flyable: this would be a planner bug
                shaped = None  # this variant's option does not exist for this path
            self._shapes.put(key, shaped)

    def variant_exists(self, key: Key) -> bool:
        return key[1] == NOT_RECOVERED or self.shaped_path(key) is not None

    def _track(self, key: Key) -> tuple[Flight, FlightBoxes]:
        track = self._tracks.get(key)
        if track is None:
            uav_index, sample_index, _ = key
            uav = self._problem.uavs[uav_index]
            speed = self._problem.parameters.uav_speed_m_s
            if sample_index == NOT_RECOVERED:
                flight = Flight.holding(uav.uav_id, uav.pose, speed, self._horizon_s)
            else:
                flight = Flight(
                    uav.uav_id, self._flown_path(key).path, speed, float(self._samples.times_s[sample_index])
                )
            track = (flight, flight_boxes(flight, self._grid))
            self._tracks.put(key, track)
        return track

    def _schedule(self, keys: dict[int, Key]) -> _Schedule:
        self._prepare_shapes(keys.values())
        max_extent_m = self._grid.box_extent_bound_m(self._problem.parameters.uav_speed_m_s)
        joins = None
        if self._fixed:
            max_extent_m = max(
                max_extent_m, *(self._grid.box_extent_bound_m(flight.speed_m_s) for flight, _ in self._fixed)
            )
            joins = np.full(len(keys) + len(self._fixed), -1, dtype=np.int64)
            for i in range(len(keys)):
                joins[i] = self._joined_flight(keys[i], len(keys))
        return _Schedule(
            keys,
            [self._track(keys[i]) for i in range(len(keys))],
            self._problem.parameters.safe_separation_m,
            max_extent_m,
            self._fixed,
            joins,
        )

    def _joined_flight(self, key: Key, uav_count: int) -> int:
        """The flight index of the fixed flight (mother) a UAV flying `key` joins; -1 when none."""
        if not self._fixed or key[1] == NOT_RECOVERED or self._sample_owner is None:
            return -1
        return uav_count + int(self._sample_owner[key[1]])

    # --- schedules

    def plan(
        self, recovery_sample: np.ndarray, report: bool = True, warm_start: RendezvousPaths | None = None
    ) -> RendezvousPaths:
        """Paths for a schedule (recovery sample index per UAV, NOT_RECOVERED for none), deconflicted.

        report: compute the closest approaches (else only the conflicts, a quicker yes/no).
        warm_start: a plan of a schedule that differs in a few UAVs; those with the same recovery sample start
        from its variants, so only the conflicts near the change are searched again.
        """
        recovery_sample = np.asarray(recovery_sample)
        self.stats.schedules += 1
        recovered = [int(i) for i in np.argsort(recovery_sample, kind="stable") if recovery_sample[i] >= 0]
        keys = {i: (i, int(recovery_sample[i]), 0) for i in range(len(recovery_sample))}
        if warm_start is not None:
            keys.update({i: key for i, key in warm_start.keys.items() if key[1] == keys[i][1]})
        variant = {i: keys[i][2] for i in recovered}
        schedule = self._schedule(keys)
        conflicts = self._all_conflicts(schedule)
        # Each round takes the worst conflict not yet found stuck and moves one of its UAVs to its
        # least-conflicting variant. A conflict neither UAV can reduce is set aside, not the end of the search.
        stuck: set[tuple[int, int]] = set()
        for _ in range(4 * len(recovered) + 1):
            open_conflicts = [item for item in conflicts.items() if item[0] not in stuck]
            if not open_conflicts:
                break
            (i, j), _ = min(open_conflicts, key=lambda item: item[1].distance_m)
            moved = self._resolve_one(i, j, recovery_sample, variant, schedule)
            moved_uavs = [moved] if moved is not None else self._resolve_pair(i, j, recovery_sample, variant, schedule)
            if not moved_uavs:
                stuck.add((i, j))
                continue
            stuck = {pair for pair in stuck if not set(pair) & set(moved_uavs)}
            for pair in [pair for pair in conflicts if set(pair) & set(moved_uavs)]:
                del conflicts[pair]
            for uav in moved_uavs:
                for approach, other in self._conflicts_of(uav, schedule.keys[uav], schedule):
                    conflicts[(min(uav, other), max(uav, other))] = approach
        schedule.drop_index()
        return self._result(schedule, recovered, conflicts, report)

    def is_safe(self, recovery_sample: np.ndarray) -> bool:
        """Whether some choice of variants keeps this schedule at the safe separation (the GA's death
        penalty). Searching the variants here, not only in the final plan, matters: with 30 UAVs most
        good schedules have a conflict or two in their default paths, and rejecting them all costs the
        GA more checks and a worse answer than resolving them."""
        return self.plan(recovery_sample, report=False).separation.is_safe

    def _approach(self, schedule: _Schedule, a: int, b: int, distance_m: float, time_s: float) -> ClosestApproach:
        first, second = (a, b) if a < b else (b, a)
        return ClosestApproach(schedule.flights[first].uav_id, schedule.flights[second].uav_id, distance_m, time_s)

    def _all_conflicts(self, schedule: _Schedule) -> dict[tuple[int, int], ClosestApproach]:
        """Every pair closer than the safe separation with at least one recovered UAV."""
        candidates = schedule.index.pairs(schedule.eligible)
        if self._fixed:
            candidates = candidates.take(np.flatnonzero(~schedule.exempt(candidates.flight_a, candidates.flight_b)))
        a, b, distance, time = self._pair_approaches(
            schedule.flights, schedule.all_keys, candidates.flight_a, candidates.flight_b, candidates.block
        )
        self.stats.candidate_pairs += a.size
        safe_m = self._problem.parameters.safe_separation_m
        return {
            (int(a[k]), int(b[k])): self._approach(schedule, int(a[k]), int(b[k]), float(distance[k]), float(time[k]))
            for k in np.flatnonzero(distance < safe_m)
        }

    def _conflicts_of(self, uav_index: int, key: Key, schedule: _Schedule) -> list[tuple[ClosestApproach, int]]:
        """Conflicts of one UAV, flying `key`, with every other UAV as the schedule flies them now."""
        flight, boxes = self._track(key)
        others, blocks = schedule.near(uav_index, boxes)
        if self._fixed:
            joined = others != self._joined_flight(key, schedule.uav_count)
            others, blocks = others[joined], blocks[joined]
        if not others.size:
            return []
        involved, local = np.unique(others, return_inverse=True)
        flights = [flight, *(schedule.flights[o] for o in involved)]
        keys = [key, *(schedule.all_keys[int(o)] for o in involved)]
        _, b, distance, time = self._pair_approaches(flights, keys, np.zeros_like(local), local + 1, blocks)
        found = []
        for k in np.flatnonzero(distance < self._problem.parameters.safe_separation_m):
            other = int(involved[b[k] - 1])
            first, second = (
                (flight, schedule.flights[other]) if uav_index < other else (schedule.flights[other], flight)
            )
            found.append((ClosestApproach(first.uav_id, second.uav_id, float(distance[k]), float(time[k])), other))
        return found

    def _pair_approaches(
        self,
        flights: Sequence[Flight],
        keys: Sequence[Key] | Mapping[int, Key],
        flight_a: np.ndarray,
        flight_b: np.ndarray,
        block: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per distinct pair among the candidate (pair, block)s: (a, b, distance, time), the closest approach
        if under the safe separation (else at least that, or inf). A pair's candidate blocks depend on its
        two paths alone, so the result is cached by their keys."""
        pair_code = flight_a * len(flights) + flight_b
        codes, first_row, inverse = np.unique(pair_code, return_index=True, return_inverse=True)
        a, b = flight_a[first_row], flight_b[first_row]
        distance, time = np.empty(codes.size), np.empty(codes.size)
        missing = np.zeros(codes.size, dtype=bool)
        for k, (i, j) in enumerate(zip(a.tolist(), b.tolist(), strict=True)):
            cached = self._approaches.get(_pair(keys[i], keys[j]))
            if cached is None:
                missing[k] = True
            else:
                distance[k], time[k] = cached
        rows = np.flatnonzero(missing[inverse])
        if rows.size:
            found = block_closest_approaches(
                flights,
                flight_a[rows],
                flight_b[rows],
                block[rows],
                self._grid,
                below_m=self._problem.parameters.safe_separation_m,
            )
            self.stats.exact_blocks += rows.size
            found_a, found_b, found_m, found_s = pair_minima(flight_a[rows], flight_b[rows], *found)
            at = np.searchsorted(codes, found_a * len(flights) + found_b)
            distance[at], time[at] = found_m, found_s
            for i, j, d, t in zip(found_a.tolist(), found_b.tolist(), found_m.tolist(), found_s.tolist(), strict=True):
                self._approaches.put(_pair(keys[i], keys[j]), (d, t))
        return a, b, distance, time

    def _conflict_count(self, uav_index: int, key: Key, schedule: _Schedule) -> tuple[int, float]:
        conflicts = self._conflicts_of(uav_index, key, schedule)
        return len(conflicts), -min((a.distance_m for a, _ in conflicts), default=math.inf)

    def _resolve_one(
        self, i: int, j: int, recovery_sample: np.ndarray, variant: dict[int, int], schedule: _Schedule
    ) -> int | None:
        """Move i or j to a variant with fewer conflicts; returns the UAV moved, or None if neither can."""
        # The later-recovered UAV moves first: it has the longer, more flexible path.
        movable = sorted((u for u in (i, j) if u in variant), key=lambda u: -recovery_sample[u])
        for uav_index in movable:
            current = self._conflict_count(uav_index, schedule.keys[uav_index], schedule)
            best_variant, best_score = variant[uav_index], current
            for candidate in range(len(VARIANTS)):
                if candidate == variant[uav_index]:
                    continue
                key = (uav_index, int(recovery_sample[uav_index]), candidate)
                if not self.variant_exists(key):
                    continue
                score = self._conflict_count(uav_index, key, schedule)
                if score < best_score:
                    best_variant, best_score = candidate, score
                if best_score[0] == 0:
                    break  # no conflict left for this UAV: no other variant can do better on that count
            if best_score[0] < current[0]:
                variant[uav_index] = best_variant
                key = (uav_index, int(recovery_sample[uav_index]), best_variant)
                schedule.move(uav_index, key, self._track(key))
                return uav_index
        return None

    def _resolve_pair(
        self, i: int, j: int, recovery_sample: np.ndarray, variant: dict[int, int], schedule: _Schedule
    ) -> list[int]:
        """Move i and j together, when neither alone can leave the other: the first pair of variants (fewest
        changes first) that keeps the two apart and gives them fewer conflicts with everyone than now.
        Needed where two UAVs fly nearly the same path (neighbours in the swarm and in the order): any loop
        one of them moves is still in the other's way."""
        if i not in variant or j not in variant:
            return []
        safe_m = self._problem.parameters.safe_separation_m
        sample_i, sample_j = int(recovery_sample[i]), int(recovery_sample[j])
        options_i = [v for v in range(len(VARIANTS)) if self.variant_exists((i, sample_i, v))]
        options_j = [v for v in range(len(VARIANTS)) if self.variant_exists((j, sample_j, v))]
        now = {
            pair
            for u in (i, j)
            for _, other in self._conflicts_of(u, schedule.keys[u], schedule)
            for pair in [(min(u, other), max(u, other))]
        }
        checked_against_all = 0
        for vi, vj in sorted(((a, b) for a in options_i for b in options_j), key=lambda ab: (ab[0] + ab[1], ab)):
            key_i, key_j = (i, sample_i, vi), (j, sample_j, vj)
            if self._pair_distance_m(key_i, key_j) < safe_m:
                continue
            checked_against_all += 1
            if checked_against_all > PAIR_TRIALS:
                break
            others = {
                (min(u, other), max(u, other))
                for u, key in ((i, key_i), (j, key_j))
                for _, other in self._conflicts_of(u, key, schedule)
                if other not in (i, j)
            }
            if len(others) < len(now):
                for uav, key, chosen in ((i, key_i, vi), (j, key_j, vj)):
                    variant[uav] = chosen
                    schedule.move(uav, key, self._track(key))
                return [i, j]
        return []

    def _pair_distance_m(self, key_a: Key, key_b: Key) -> float:
        """Closest approach of two keys alone (at least the safe separation when they stay that far apart)."""
        (flight_a, boxes_a), (flight_b, boxes_b) = self._track(key_a), self._track(key_b)
        blocks = boxes_within(boxes_a, boxes_b, self._problem.parameters.safe_separation_m)
        if not blocks.size:
            return math.inf
        zeros = np.zeros(blocks.size, dtype=np.int64)
        _, _, distance, _ = self._pair_approaches([flight_a, flight_b], [key_a, key_b], zeros, zeros + 1, blocks)
        return float(distance.min())

    def _result(
        self, schedule: _Schedule, recovered: list[int], conflicts: dict[tuple[int, int], ClosestApproach], report: bool
    ) -> RendezvousPaths:
        ranked = sorted(conflicts.items(), key=lambda item: item[1].distance_m)
        report_conflicts = tuple(approach for _, approach in ranked)
        conflict_flights = tuple(pair for pair, _ in ranked)
        paths = {i: self._flown_path(schedule.keys[i]) for i in recovered}
        keys = dict(schedule.keys)
        n = schedule.uav_count
        fixed_conflicts = tuple(
            sorted(
                (
                    FixedApproach(min(pair), max(pair) - n, approach.distance_m, approach.time_s)
                    for pair, approach in conflicts.items()
                    if max(pair) >= n
                ),
                key=lambda c: c.distance_m,
            )
        )
        if not report:
            return RendezvousPaths(
                paths,
                SeparationReport(math.nan, None, report_conflicts),
                math.nan,
                None,
                keys,
                fixed_conflicts,
                conflict_flights,
            )
        overall_m, overall = self._closest(schedule, None)
        relevant: ClosestApproach | None
        if report_conflicts:
            # Every pair closer than the safe separation is a conflict: the closest one is the minimum.
            relevant_m, relevant = report_conflicts[0].distance_m, report_conflicts[0]
        elif overall is not None and schedule.recovered[[overall.flight_a, overall.flight_b]].any():
            relevant_m, relevant = overall_m, self._as_approach(schedule, overall)
        else:
            relevant_m, relevant_pair = self._closest(schedule, schedule.recovered)
            relevant = self._as_approach(schedule, relevant_pair)
        return RendezvousPaths(
            paths,
            SeparationReport(relevant_m, relevant, report_conflicts),
            overall_m,
            self._as_approach(schedule, overall),
            keys,
            fixed_conflicts,
            conflict_flights,
        )

    def _closest(self, schedule: _Schedule, eligible: np.ndarray | None) -> tuple[float, PairApproach | None]:
        params = self._problem.parameters
        n = schedule.uav_count  # between UAVs only: a UAV's closest approach to its own mother is its recovery
        found = closest_pair(
            schedule.flights[:n],
            schedule.boxes[:n],
            params.safe_separation_m,
            eligible,
            max_extent_m=self._grid.box_extent_bound_m(params.uav_speed_m_s),
            grid=self._grid,
        )
        self.stats.exact_blocks += found.candidates_examined
        return found.distance_m, found.approach

    def _as_approach(self, schedule: _Schedule, pair: PairApproach | None) -> ClosestApproach | None:
        if pair is None:
            return None
        return self._approach(schedule, pair.flight_a, pair.flight_b, pair.distance_m, pair.time_s)


def _pair(key_a: Key, key_b: Key) -> tuple[Key, Key]:
    return (key_a, key_b) if key_a <= key_b else (key_b, key_a)
