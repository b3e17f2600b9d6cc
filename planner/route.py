"""The mother aircraft's route, sampled in space and time (stage 1 of the paper).

The route is a Path that starts at the mother's pose at the planning epoch; she flies it at constant
speed, so sample k at arc length s_k is passed at t_k = s_k / speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.path import Path, Pose


@dataclass(frozen=True)
class RouteSamples:
    arc_length_m: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    heading_rad: np.ndarray
    times_s: np.ndarray

    def __len__(self) -> int:
        return self.times_s.size

    def pose(self, index: int) -> Pose:
        return Pose(float(self.east_m[index]), float(self.north_m[index]), float(self.heading_rad[index]))


def sample_route(route: Path, mother_speed_m_s: float, spacing_m: float) -> RouteSamples:
    samples = route.sample_every(spacing_m)
    return RouteSamples(
        arc_length_m=samples.arc_length_m,
        east_m=samples.east_m,
        north_m=samples.north_m,
        heading_rad=samples.heading_rad,
        times_s=samples.arc_length_m / mother_speed_m_s,
    )


def mother_position_at(route: Path, mother_speed_m_s: float, time_s) -> tuple[np.ndarray, np.ndarray]:
    """Where the mother is at the given times (held at the route's end after she reaches it)."""
    samples = route.sample(np.asarray(time_s, dtype=float) * mother_speed_m_s)
    return samples.east_m, samples.north_m
