"""Stage 1: recovery time windows.

For UAV i and route sample k (position P_k, heading psi_k, passed by the mother at t_k), the UAV can be
recovered at t_k when a curvature-bounded path from its pose to (P_k, psi_k) of length exactly
V * t_k exists. The path layer decides that (planner.homotopy.feasible_lengths), so a window only holds
times the path layer can fly: this is the paper's bidirectional coupling. Windows can have several
disjoint regions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.dubins import dubins_words
from planner.feasibility import FeasibilityTable, runs_of_mask
from planner.homotopy import feasible_lengths
from planner.problem import RecoveryProblem, UavState
from planner.result import TimeWindow
from planner.route import RouteSamples, sample_route

# Windows are computed for as many UAVs at a time as keep each (UAVs x samples) array near this size, so
# memory does not grow with N x K (150 MB per float array at 1000 UAVs and 150 000 samples).
CHUNK_CELLS = 1 << 20


@dataclass(frozen=True)
class WindowSet:
    samples: RouteSamples
    table: FeasibilityTable
    can_reach: np.ndarray  # (N,) bool: some sample's shortest path is short enough (extra >= 0), covered or not

    def windows(self, uav_index: int) -> tuple[TimeWindow, ...]:
        first, last = self.table.runs(uav_index)
        times = self.samples.times_s
        return tuple(TimeWindow(float(times[a]), float(times[b])) for a, b in zip(first, last, strict=True))


def intervals_of(mask: np.ndarray, times_s: np.ndarray) -> tuple[TimeWindow, ...]:
    """Maximal runs of consecutive True samples as closed time intervals."""
    _, first, last = runs_of_mask(np.asarray(mask, dtype=bool)[None, :])
    return tuple(TimeWindow(float(times_s[a]), float(times_s[b])) for a, b in zip(first, last, strict=True))


def compute_windows(problem: RecoveryProblem) -> WindowSet:
    """Stage 1: every UAV's recovery time windows on the mother's sampled route.

    Parameters
    ----------
    problem : RecoveryProblem
        The swarm, the route and the parameters (speeds, turn radius, sample spacing).

    Returns
    -------
    WindowSet
        The route samples, the feasibility table (each UAV's runs of samples it can be recovered at, on a path
        the path layer can fly), and which UAVs can reach the route at all. Computed a chunk of UAVs at a time,
        so memory does not grow with N x K.

    Examples
    --------
    >>> from planner.path import Path, Pose, Segment
    >>> from planner.problem import RecoveryProblem, UavState
    >>> route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(200_000.0),))
    >>> windows = compute_windows(RecoveryProblem((UavState(1, Pose(30_000.0, 0.0, 0.0)),), route))
    >>> [(round(w.start_s), round(w.end_s)) for w in windows.windows(0)][-1]
    (200, 600)
    """
    params = problem.parameters
    samples = sample_route(problem.mother_route, params.mother_speed_m_s, params.sample_spacing_m)
    uav_count = len(problem.uavs)
    rows_per_chunk = max(1, CHUNK_CELLS // max(len(samples), 1))
    counts, firsts, lasts, can_reach = [], [], [], []
    for lo in range(0, uav_count, rows_per_chunk):
        feasible, reachable = _window_masks(problem, samples, problem.uavs[lo : lo + rows_per_chunk])
        chunk_counts, first, last = runs_of_mask(feasible)
        counts.append(chunk_counts)
        firsts.append(first)
        lasts.append(last)
        can_reach.append(reachable.any(axis=1))
    offsets = np.concatenate(([0], np.cumsum(np.concatenate(counts))))
    table = FeasibilityTable(
        samples.times_s, np.concatenate(firsts), np.concatenate(lasts), offsets, samples.step_s, samples.regular_count
    ).without_service_near(problem.committed_recovery_times_s, params.service_time_s)
    return WindowSet(samples, table, np.concatenate(can_reach))


def _window_masks(
    problem: RecoveryProblem, samples: RouteSamples, uavs: Sequence[UavState]
) -> tuple[np.ndarray, np.ndarray]:
    """(feasible, reachable) boolean (len(uavs), K) masks."""
    params = problem.parameters
    east = np.array([uav.pose.east_m for uav in uavs])[:, None]
    north = np.array([uav.pose.north_m for uav in uavs])[:, None]
    heading = np.array([uav.pose.heading_rad for uav in uavs])[:, None]
    radius = params.uav_turn_radius_m
    available_m = params.uav_speed_m_s * samples.times_s[None, :]
    straight_m = np.hypot(samples.east_m[None, :] - east, samples.north_m[None, :] - north)

    # Exact bounds first, so only a band of samples needs the full Dubins computation: no path is
    # shorter than the straight distance, and LSL (which always exists) is at most the distance
    # between its circle centres (<= straight + 2R) plus two turns (< 4 pi R), so an available length
    # beyond straight + (2 + 6 pi) R leaves at least 2 pi R of extra: homotopy 2 always covers it.
    surely_feasible = available_m >= straight_m + (2.0 + 6.0 * np.pi) * radius
    band = (available_m >= straight_m) & ~surely_feasible
    del straight_m
    feasible = surely_feasible
    reachable = surely_feasible.copy()
    band_uav, band_sample = np.nonzero(band)
    # The six words' intermediate arrays are several times the band's size: bound them too.
    for lo in range(0, band_uav.size, CHUNK_CELLS // 4):
        uav_index, sample_index = band_uav[lo : lo + CHUNK_CELLS // 4], band_sample[lo : lo + CHUNK_CELLS // 4]
        words = dubins_words(
            east[uav_index, 0],
            north[uav_index, 0],
            heading[uav_index, 0],
            samples.east_m[sample_index],
            samples.north_m[sample_index],
            samples.heading_rad[sample_index],
            radius,
        )
        band_available = available_m[0, sample_index]
        feasible[uav_index, sample_index] = feasible_lengths(words, band_available)
        reachable[uav_index, sample_index] = words.shortest_length_m <= band_available
    return feasible, reachable
