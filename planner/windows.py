"""Stage 1: recovery time windows.

For UAV i and route sample k (position P_k, heading psi_k, passed by the mother at t_k), the UAV can be
recovered at t_k when a curvature-bounded path from its pose to (P_k, psi_k) of length exactly
V * t_k exists. The path layer decides that (planner.homotopy.feasible_lengths), so a window only holds
times the path layer can fly: this is the paper's bidirectional coupling. Windows can have several
disjoint regions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.dubins import dubins_words
from planner.feasibility import FeasibilityTable
from planner.homotopy import feasible_lengths
from planner.problem import RecoveryProblem
from planner.result import TimeWindow
from planner.route import RouteSamples, sample_route


@dataclass(frozen=True)
class WindowSet:
    samples: RouteSamples
    table: FeasibilityTable
    reachable: np.ndarray   # (N, K) bool: the shortest path is short enough (extra >= 0), covered or not

    def windows(self, uav_index: int) -> tuple[TimeWindow, ...]:
        return intervals_of(self.table.feasible[uav_index], self.samples.times_s)


def intervals_of(mask: np.ndarray, times_s: np.ndarray) -> tuple[TimeWindow, ...]:
    """Maximal runs of consecutive True samples as closed time intervals."""
    padded = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    starts, ends = edges[0::2], edges[1::2] - 1
    return tuple(TimeWindow(float(times_s[a]), float(times_s[b])) for a, b in zip(starts, ends, strict=True))


def compute_windows(problem: RecoveryProblem) -> WindowSet:
    params = problem.parameters
    samples = sample_route(problem.mother_route, params.mother_speed_m_s, params.sample_spacing_m)
    east = np.array([uav.pose.east_m for uav in problem.uavs])[:, None]
    north = np.array([uav.pose.north_m for uav in problem.uavs])[:, None]
    heading = np.array([uav.pose.heading_rad for uav in problem.uavs])[:, None]
    radius = params.uav_turn_radius_m
    available_m = np.broadcast_to(params.uav_speed_m_s * samples.times_s[None, :], (east.shape[0], len(samples)))
    straight_m = np.hypot(samples.east_m[None, :] - east, samples.north_m[None, :] - north)

    # Exact bounds first, so only a band of samples needs the full Dubins computation: no path is
    # shorter than the straight distance, and LSL (which always exists) is at most the distance
    # between its circle centres (<= straight + 2R) plus two turns (< 4 pi R), so an available length
    # beyond straight + (2 + 6 pi) R leaves at least 2 pi R of extra: homotopy 2 always covers it.
    surely_feasible = available_m >= straight_m + (2.0 + 6.0 * np.pi) * radius
    band = (available_m >= straight_m) & ~surely_feasible
    feasible = surely_feasible.copy()
    reachable = surely_feasible.copy()
    uav_index, sample_index = np.nonzero(band)
    if uav_index.size:
        words = dubins_words(east[uav_index, 0], north[uav_index, 0], heading[uav_index, 0],
                             samples.east_m[sample_index], samples.north_m[sample_index],
                             samples.heading_rad[sample_index], radius)
        band_available = available_m[uav_index, sample_index]
        feasible[uav_index, sample_index] = feasible_lengths(words, band_available)
        reachable[uav_index, sample_index] = words.shortest_length_m <= band_available
    return WindowSet(samples, FeasibilityTable(samples.times_s, feasible), reachable)
