"""Stage 3: from a schedule to flyable paths, using the homotopies' free choices to keep UAVs apart.

A schedule fixes, for each recovered UAV, the route sample where it meets the mother; the path length
follows (speed * time). What is still free is each construction's side and the position of its loop
or legged bump along the straight segment (planner.homotopy.PathVariant). Those choices are searched
greedily so that no recovered UAV comes closer than the safe separation to any other airborne UAV.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.homotopy import PathVariant, ShapedPath, path_of_length
from planner.problem import RecoveryProblem
from planner.route import RouteSamples
from planner.separation import (
    ClosestApproach,
    FlightTrack,
    SeparationReport,
    closest_approach,
    holding_course,
    time_grid,
    track_along_path,
)

# Tried in order: the default first, then the mirror image, then the loop moved along the segment.
VARIANTS = (PathVariant(1, 0.5), PathVariant(-1, 0.5), PathVariant(1, 0.15), PathVariant(-1, 0.15),
            PathVariant(1, 0.85), PathVariant(-1, 0.85))
NOT_RECOVERED = -1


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
        self._grid_s = time_grid(float(samples.times_s[-1]))
        self._shapes: dict[tuple[int, int, int], ShapedPath] = {}
        self._tracks: dict[tuple[int, int, int], FlightTrack] = {}
        self._approaches: dict[tuple, ClosestApproach] = {}

    # --- building blocks, cached by (uav index, sample index, variant index)

    def shaped_path(self, uav_index: int, sample_index: int, variant_index: int = 0) -> ShapedPath:
        key = (uav_index, sample_index, variant_index)
        if key not in self._shapes:
            params = self._problem.parameters
            time_s = float(self._samples.times_s[sample_index])
            self._shapes[key] = path_of_length(
                self._problem.uavs[uav_index].pose, self._samples.pose(sample_index), params.uav_turn_radius_m,
                params.uav_speed_m_s * time_s, VARIANTS[variant_index])
        return self._shapes[key]

    def _track(self, key: tuple[int, int, int]) -> FlightTrack:
        if key not in self._tracks:
            uav_index, sample_index, _ = key
            uav = self._problem.uavs[uav_index]
            speed = self._problem.parameters.uav_speed_m_s
            if sample_index == NOT_RECOVERED:
                self._tracks[key] = holding_course(uav.uav_id, uav.pose, speed, self._grid_s)
            else:
                path = self.shaped_path(*key).path
                self._tracks[key] = track_along_path(uav.uav_id, path, speed,
                                                     float(self._samples.times_s[sample_index]), self._grid_s)
        return self._tracks[key]

    def _approach(self, key_a, key_b) -> ClosestApproach:
        pair = (key_a, key_b) if key_a <= key_b else (key_b, key_a)
        if pair not in self._approaches:
            self._approaches[pair] = closest_approach(self._track(pair[0]), self._track(pair[1]), self._grid_s)
        return self._approaches[pair]

    # --- schedules

    def plan(self, recovery_sample: np.ndarray) -> RendezvousPaths:
        """Paths for a schedule (recovery sample index per UAV, NOT_RECOVERED for none), deconflicted."""
        recovery_sample = np.asarray(recovery_sample)
        safe_m = self._problem.parameters.safe_separation_m
        recovered = [int(i) for i in np.argsort(recovery_sample, kind="stable") if recovery_sample[i] >= 0]
        variant = {i: 0 for i in recovered}
        keys = self._keys(recovery_sample, variant)
        # Each round fixes the worst conflict by moving one UAV to its least-conflicting variant.
        for _ in range(4 * len(recovered) + 1):
            conflicts = self._conflicts(keys, recovered, safe_m)
            if not conflicts:
                break
            if not self._resolve_one(conflicts[0], recovery_sample, variant, keys, recovered, safe_m):
                break
        return self._result(keys, recovered, safe_m)

    def is_safe(self, recovery_sample: np.ndarray) -> bool:
        return self.plan(recovery_sample).separation.is_safe

    def _keys(self, recovery_sample, variant) -> dict[int, tuple[int, int, int]]:
        return {i: (i, int(recovery_sample[i]), variant.get(i, 0)) for i in range(len(recovery_sample))}

    def _conflicts(self, keys, recovered, safe_m) -> list[tuple[ClosestApproach, int, int]]:
        found = []
        recovered_set = set(recovered)
        for i in range(len(keys)):
            for j in range(i + 1, len(keys)):
                if i in recovered_set or j in recovered_set:
                    approach = self._approach(keys[i], keys[j])
                    if approach.distance_m < safe_m:
                        found.append((approach, i, j))
        found.sort(key=lambda item: item[0].distance_m)
        return found

    def _conflict_count(self, uav_index, key, keys, safe_m) -> tuple[int, float]:
        count, worst = 0, math.inf
        for other, other_key in keys.items():
            if other != uav_index:
                distance = self._approach(key, other_key).distance_m
                worst = min(worst, distance)
                count += distance < safe_m
        return count, -worst

    def _resolve_one(self, conflict, recovery_sample, variant, keys, recovered, safe_m) -> bool:
        _, i, j = conflict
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
            if best_score[0] < current[0]:
                variant[uav_index] = best_variant
                keys[uav_index] = (uav_index, int(recovery_sample[uav_index]), best_variant)
                return True
        return False

    def _result(self, keys, recovered, safe_m) -> RendezvousPaths:
        recovered_set = set(recovered)
        relevant_closest: ClosestApproach | None = None
        overall: ClosestApproach | None = None
        conflicts = []
        for i in range(len(keys)):
            for j in range(i + 1, len(keys)):
                approach = self._approach(keys[i], keys[j])
                if overall is None or approach.distance_m < overall.distance_m:
                    overall = approach
                if i in recovered_set or j in recovered_set:
                    if relevant_closest is None or approach.distance_m < relevant_closest.distance_m:
                        relevant_closest = approach
                    if approach.distance_m < safe_m:
                        conflicts.append(approach)
        relevant_min = relevant_closest.distance_m if relevant_closest else math.inf
        report = SeparationReport(relevant_min, relevant_closest if math.isfinite(relevant_min) else None,
                                  tuple(sorted(conflicts, key=lambda c: c.distance_m)))
        overall_min = overall.distance_m if overall else math.inf
        paths = {i: self.shaped_path(*keys[i]) for i in recovered}
        return RendezvousPaths(paths, report, overall_min, overall if math.isfinite(overall_min) else None)
