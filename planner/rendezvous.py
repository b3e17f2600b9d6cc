"""Stage 3: from a schedule to flyable paths, using the homotopies' free choices to keep UAVs apart.

A schedule fixes, for each recovered UAV, the route sample where it meets the mother; the path length
follows (speed * time). What is still free is each construction's side and the position of its loop
or legged bump along the straight segment (planner.homotopy.PathVariant). Those choices are searched
greedily so that no recovered UAV comes closer than the safe separation to any other airborne UAV.

Separation is checked in two steps: a conservative bound from tracks sampled every COARSE_STEP_S, and
the exact closest approach on a FINE_STEP_S grid only for pairs the bound cannot clear. Paths, tracks
and pair results are cached by (UAV, recovery sample, variant), because the GA's death penalty asks
about many schedules that share most of their UAVs' paths.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.dubins import dubins_word_paths_many
from planner.homotopy import PathVariant, ShapedPath, shape_from_words
from planner.problem import RecoveryProblem
from planner.route import RouteSamples
from planner.separation import (
    ClosestApproach,
    FlightTrack,
    SeparationReport,
    closest_approach,
    holding_course,
    pair_lower_bounds,
    time_grid,
    track_along_path,
)

# Tried in order: the default first, then the mirror image, then the loop moved along the segment.
VARIANTS = (PathVariant(1, 0.5), PathVariant(-1, 0.5), PathVariant(1, 0.15), PathVariant(-1, 0.15),
            PathVariant(1, 0.85), PathVariant(-1, 0.85))
NOT_RECOVERED = -1
COARSE_STEP_S = 5.0
FINE_STEP_S = 1.0

Key = tuple[int, int, int]   # (UAV index, recovery sample index or NOT_RECOVERED, variant index)


@dataclass(frozen=True)
class RendezvousPaths:
    """The paths for one schedule and how well they keep the swarm apart."""

    paths: dict[int, ShapedPath]        # by UAV index (row in the problem), recovered UAVs only
    separation: SeparationReport        # over pairs with at least one recovered UAV
    overall_min_distance_m: float       # over every pair of airborne UAVs, unrecovered ones included
    overall_closest: ClosestApproach | None


class RendezvousPlanner:
    """Builds and caches paths and tracks for one problem. Not thread-safe; one per plan call."""

    def __init__(self, problem: RecoveryProblem, samples: RouteSamples):
        self._problem = problem
        self._samples = samples
        horizon_s = float(samples.times_s[-1])
        self._coarse_s = time_grid(horizon_s, COARSE_STEP_S)
        # Every possible recovery time (a route sample's time) is on the fine grid, so each UAV's last
        # airborne moment is checked exactly; the coarse bound covers the tail past its last instant.
        self._fine_s = time_grid(horizon_s, FINE_STEP_S, including_s=samples.times_s)
        # Every UAV flies at the same speed, so two close at most at twice that.
        self._closing_speed_m_s = 2.0 * problem.parameters.uav_speed_m_s
        self._shapes: dict[Key, ShapedPath] = {}
        self._fine: dict[Key, FlightTrack] = {}
        # Coarse tracks live as rows of growing matrices, so pairs can be gathered by index.
        self._coarse_row: dict[Key, int] = {}
        self._coarse_east = np.empty((64, self._coarse_s.size))
        self._coarse_north = np.empty((64, self._coarse_s.size))
        self._coarse_last = np.empty(64, dtype=np.int64)
        self._bounds: dict[tuple[Key, Key], float] = {}
        self._approaches: dict[tuple[Key, Key], ClosestApproach] = {}

    # --- paths and tracks

    def shaped_path(self, key: Key) -> ShapedPath:
        if key not in self._shapes:
            self._prepare_shapes([key])
        return self._shapes[key]

    def _prepare_shapes(self, keys) -> None:
        """Build the missing paths; their Dubins words in one vectorised call."""
        missing = [k for k in dict.fromkeys(keys) if k[1] != NOT_RECOVERED and k not in self._shapes]
        if not missing:
            return
        params = self._problem.parameters
        goals = [self._samples.pose(k[1]) for k in missing]
        words = dubins_word_paths_many([self._problem.uavs[k[0]].pose for k in missing], goals,
                                       params.uav_turn_radius_m)
        for key, goal, word_paths in zip(missing, goals, words, strict=True):
            length_m = params.uav_speed_m_s * float(self._samples.times_s[key[1]])
            self._shapes[key] = shape_from_words(word_paths, goal, params.uav_turn_radius_m, length_m,
                                                 VARIANTS[key[2]])

    def _track(self, key: Key, grid_s: np.ndarray) -> FlightTrack:
        uav_index, sample_index, _ = key
        uav = self._problem.uavs[uav_index]
        speed = self._problem.parameters.uav_speed_m_s
        if sample_index == NOT_RECOVERED:
            return holding_course(uav.uav_id, uav.pose, speed, grid_s)
        return track_along_path(uav.uav_id, self.shaped_path(key).path, speed,
                                float(self._samples.times_s[sample_index]), grid_s)

    def _fine_track(self, key: Key) -> FlightTrack:
        if key not in self._fine:
            self._fine[key] = self._track(key, self._fine_s)
        return self._fine[key]

    def _row(self, key: Key) -> int:
        if key not in self._coarse_row:
            row = len(self._coarse_row)
            if row == self._coarse_last.size:
                self._coarse_east = np.concatenate([self._coarse_east, np.empty_like(self._coarse_east)])
                self._coarse_north = np.concatenate([self._coarse_north, np.empty_like(self._coarse_north)])
                self._coarse_last = np.concatenate([self._coarse_last, np.empty_like(self._coarse_last)])
            track = self._track(key, self._coarse_s)
            self._coarse_east[row], self._coarse_north[row], self._coarse_last[row] = \
                track.east_m, track.north_m, track.last_index
            self._coarse_row[key] = row
        return self._coarse_row[key]

    def _lower_bounds(self, pairs: list[tuple[Key, Key]]) -> np.ndarray:
        """Lower bounds on the closest approach of each pair of keys, computed for new pairs in one pass."""
        missing = list(dict.fromkeys(_pair(a, b) for a, b in pairs if _pair(a, b) not in self._bounds))
        if missing:
            self._prepare_shapes([k for pair in missing for k in pair])
            a = np.array([self._row(pair[0]) for pair in missing])
            b = np.array([self._row(pair[1]) for pair in missing])
            bounds = pair_lower_bounds(self._coarse_east[a], self._coarse_north[a], self._coarse_last[a],
                                       self._coarse_east[b], self._coarse_north[b], self._coarse_last[b],
                                       self._coarse_s, self._closing_speed_m_s)
            self._bounds.update(zip(missing, bounds.tolist(), strict=True))
        return np.array([self._bounds[_pair(a, b)] for a, b in pairs])

    def _approach(self, key_a: Key, key_b: Key) -> ClosestApproach:
        pair = _pair(key_a, key_b)
        if pair not in self._approaches:
            self._approaches[pair] = closest_approach(self._fine_track(pair[0]), self._fine_track(pair[1]),
                                                      self._fine_s)
        return self._approaches[pair]

    # --- schedules

    def plan(self, recovery_sample: np.ndarray, report: bool = True) -> RendezvousPaths:
        """Paths for a schedule (recovery sample index per UAV, NOT_RECOVERED for none), deconflicted.

        report: compute the closest approaches (else only the conflicts, a quicker yes/no).
        """
        recovery_sample = np.asarray(recovery_sample)
        safe_m = self._problem.parameters.safe_separation_m
        recovered = [int(i) for i in np.argsort(recovery_sample, kind="stable") if recovery_sample[i] >= 0]
        variant = {i: 0 for i in recovered}
        keys = {i: (i, int(recovery_sample[i]), 0) for i in range(len(recovery_sample))}
        self._prepare_shapes(keys.values())
        conflicts = self._all_conflicts(keys, set(recovered), safe_m)
        # Each round fixes the worst conflict by moving one UAV to its least-conflicting variant.
        for _ in range(4 * len(recovered) + 1):
            if not conflicts:
                break
            (i, j), _ = min(conflicts.items(), key=lambda item: item[1].distance_m)
            moved = self._resolve_one(i, j, recovery_sample, variant, keys, safe_m)
            if moved is None:
                break
            for pair in [pair for pair in conflicts if moved in pair]:
                del conflicts[pair]
            self._record_conflicts(moved, keys, safe_m, conflicts)
        return self._result(keys, recovered, conflicts, report)

    def is_safe(self, recovery_sample: np.ndarray) -> bool:
        """Whether some choice of variants keeps this schedule at the safe separation (the GA's death
        penalty). Searching the variants here, not only in the final plan, matters: with 30 UAVs most
        good schedules have a conflict or two in their default paths, and rejecting them all costs the
        GA more checks and a worse answer than resolving them."""
        return self.plan(recovery_sample, report=False).separation.is_safe

    def _all_conflicts(self, keys: dict[int, Key], recovered: set[int], safe_m: float):
        """Every pair closer than safe_m with at least one recovered UAV: screened, then exact."""
        pairs = [(i, j) for i in keys for j in keys if i < j and (i in recovered or j in recovered)]
        conflicts: dict[tuple[int, int], ClosestApproach] = {}
        lower = self._lower_bounds([(keys[i], keys[j]) for i, j in pairs])
        for (i, j), bound in zip(pairs, lower.tolist(), strict=True):
            if bound < safe_m:
                approach = self._approach(keys[i], keys[j])
                if approach.distance_m < safe_m:
                    conflicts[(i, j)] = approach
        return conflicts

    def _conflicts_of(self, uav_index: int, key: Key, keys: dict[int, Key], safe_m: float):
        """Conflicts of one UAV (flying `key`) with every other UAV: screened, then computed exactly."""
        others = [other for other in keys if other != uav_index]
        found = []
        lower = self._lower_bounds([(key, keys[o]) for o in others])
        for other, bound in zip(others, lower.tolist(), strict=True):
            if bound < safe_m:
                approach = self._approach(key, keys[other])
                if approach.distance_m < safe_m:
                    found.append((approach, other))
        return found

    def _record_conflicts(self, uav_index, keys, safe_m, conflicts) -> None:
        for approach, other in self._conflicts_of(uav_index, keys[uav_index], keys, safe_m):
            conflicts[(min(uav_index, other), max(uav_index, other))] = approach

    def _conflict_count(self, uav_index, key, keys, safe_m) -> tuple[int, float]:
        conflicts = self._conflicts_of(uav_index, key, keys, safe_m)
        return len(conflicts), -min((a.distance_m for a, _ in conflicts), default=math.inf)

    def _resolve_one(self, i, j, recovery_sample, variant, keys, safe_m) -> int | None:
        """Move i or j to a variant with fewer conflicts; returns the UAV moved, or None if neither can."""
        # The later-recovered UAV moves first: it has the longer, more flexible path.
        movable = sorted((u for u in (i, j) if u in variant), key=lambda u: -recovery_sample[u])
        for uav_index in movable:
            current = self._conflict_count(uav_index, keys[uav_index], keys, safe_m)
            best_variant, best_score = variant[uav_index], current
            for candidate in range(len(VARIANTS)):
                if candidate == variant[uav_index]:
                    continue
                key = (uav_index, int(recovery_sample[uav_index]), candidate)
                score = self._conflict_count(uav_index, key, keys, safe_m)
                if score < best_score:
                    best_variant, best_score = candidate, score
                if best_score[0] == 0:
                    break  # no conflict left for this UAV: no other variant can do better on that count
            if best_score[0] < current[0]:
                variant[uav_index] = best_variant
                keys[uav_index] = (uav_index, int(recovery_sample[uav_index]), best_variant)
                return uav_index
        return None

    def _result(self, keys, recovered, conflicts, report: bool) -> RendezvousPaths:
        recovered_set = set(recovered)
        report_conflicts = tuple(sorted(conflicts.values(), key=lambda c: c.distance_m))
        paths = {i: self.shaped_path(keys[i]) for i in recovered}
        if not report:
            return RendezvousPaths(paths, SeparationReport(math.nan, None, report_conflicts), math.nan, None)
        relevant = self._closest_pair(keys, lambda i, j: i in recovered_set or j in recovered_set)
        separation = SeparationReport(relevant.distance_m if relevant else math.inf, relevant, report_conflicts)
        overall = self._closest_pair(keys, lambda i, j: True)
        return RendezvousPaths(paths, separation, overall.distance_m if overall else math.inf, overall)

    def _closest_pair(self, keys, wanted) -> ClosestApproach | None:
        """The exact closest pair, by branch and bound: exact approaches only where the bound could win."""
        pairs = [(i, j) for i in keys for j in keys if i < j and wanted(i, j)]
        lower = self._lower_bounds([(keys[i], keys[j]) for i, j in pairs])
        best: ClosestApproach | None = None
        for index in np.argsort(lower, kind="stable"):
            bound = lower[index]
            if not math.isfinite(bound) or (best is not None and bound >= best.distance_m):
                break
            i, j = pairs[index]
            approach = self._approach(keys[i], keys[j])
            if best is None or approach.distance_m < best.distance_m:
                best = approach
        return best


def _pair(key_a: Key, key_b: Key) -> tuple[Key, Key]:
    return (key_a, key_b) if key_a <= key_b else (key_b, key_a)
