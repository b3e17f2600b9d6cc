"""Curvature-bounded paths as values: a start pose and a list of line and arc segments.

Used for UAV paths and for the mother aircraft's route alike. Everything is in the local metric
plane: metres, radians, heading counter-clockwise from east.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.angles import wrap_to_2pi

# Below this curvature a segment is treated as straight when integrating, to avoid dividing by ~0.
_STRAIGHT_CURVATURE_PER_M = 1e-12


@dataclass(frozen=True, slots=True)
class Pose:
    """A position and heading in the local plane (heading CCW from east, radians)."""

    east_m: float
    north_m: float
    heading_rad: float

    def distance_to_m(self, other: Pose) -> float:
        return math.hypot(other.east_m - self.east_m, other.north_m - self.north_m)


@dataclass(frozen=True, slots=True)
class Segment:
    """A line (curvature 0) or a circular arc. Positive curvature turns left (counter-clockwise)."""

    curvature_per_m: float
    length_m: float

    @property
    def is_line(self) -> bool:
        return abs(self.curvature_per_m) <= _STRAIGHT_CURVATURE_PER_M

    @property
    def turn_rad(self) -> float:
        """Signed heading change over the segment (positive = left)."""
        return self.curvature_per_m * self.length_m

    @property
    def radius_m(self) -> float:
        return math.inf if self.is_line else 1.0 / abs(self.curvature_per_m)

    @staticmethod
    def line(length_m: float) -> Segment:
        return Segment(0.0, float(length_m))

    @staticmethod
    def arc(radius_m: float, turn_rad: float) -> Segment:
        """An arc of the given radius that turns by turn_rad (positive = left)."""
        if radius_m <= 0:
            raise ValueError(f"arc radius must be positive, got {radius_m}")
        sign = 1.0 if turn_rad >= 0 else -1.0
        return Segment(sign / radius_m, abs(turn_rad) * radius_m)


def advance_pose(pose: Pose, segment: Segment, distance_m: float | None = None) -> Pose:
    """The pose reached after flying distance_m (default: all) along segment from pose."""
    s = segment.length_m if distance_m is None else float(distance_m)
    heading, curvature = pose.heading_rad, segment.curvature_per_m
    if abs(curvature) <= _STRAIGHT_CURVATURE_PER_M:
        return Pose(
            pose.east_m + s * math.cos(heading), pose.north_m + s * math.sin(heading), float(wrap_to_2pi(heading))
        )
    new_heading = heading + curvature * s
    return Pose(
        pose.east_m + (math.sin(new_heading) - math.sin(heading)) / curvature,
        pose.north_m - (math.cos(new_heading) - math.cos(heading)) / curvature,
        new_heading % (2.0 * math.pi),
    )


@dataclass(frozen=True, slots=True)
class PathSamples:
    """Positions and headings at given arc lengths along a path."""

    arc_length_m: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    heading_rad: np.ndarray


@dataclass(frozen=True)
class Path:
    """A start pose followed by segments. Immutable; segment lengths are non-negative."""

    start: Pose
    segments: tuple[Segment, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "segments", tuple(self.segments))
        for index, segment in enumerate(self.segments):
            if not (segment.length_m >= 0 and math.isfinite(segment.length_m)):
                raise ValueError(f"segment {index} has invalid length {segment.length_m}")

    @property
    def length_m(self) -> float:
        return math.fsum(segment.length_m for segment in self.segments)

    @property
    def max_abs_curvature_per_m(self) -> float:
        return max((abs(segment.curvature_per_m) for segment in self.segments), default=0.0)

    def segment_start_poses(self) -> list[Pose]:
        """The pose at the start of each segment, followed by the end pose."""
        return list(self._segment_table[0])

    @functools.cached_property
    def _segment_table(self) -> tuple[tuple[Pose, ...], np.ndarray]:
        """Start poses (and the end pose), and per segment [east, north, heading, curvature, offset]."""
        poses = [self.start]
        for segment in self.segments:
            poses.append(advance_pose(poses[-1], segment))
        offsets = np.cumsum([0.0] + [segment.length_m for segment in self.segments[:-1]])
        table = np.array(
            [
                [p.east_m, p.north_m, p.heading_rad, segment.curvature_per_m, offset]
                for p, segment, offset in zip(poses, self.segments, offsets, strict=False)
            ]
        ).reshape(-1, 5)
        return tuple(poses), table

    @property
    def end(self) -> Pose:
        return self._segment_table[0][-1]

    def without_empty_segments(self, tolerance_m: float = 1e-9) -> Path:
        kept = [segment for segment in self.segments if segment.length_m > tolerance_m]
        return Path(self.start, tuple(kept))

    def sample(self, arc_length_m: npt.ArrayLike) -> PathSamples:
        """Poses at the given arc lengths (clipped to [0, length]), all segments in one vectorised pass."""
        s = np.clip(np.asarray(arc_length_m, dtype=float), 0.0, self.length_m)
        if not self.segments:
            full = np.full(s.shape, 1.0)
            return PathSamples(s, full * self.start.east_m, full * self.start.north_m, full * self.start.heading_rad)
        table = self._segment_table[1]
        index = np.clip(np.searchsorted(table[:, 4], s, side="right") - 1, 0, len(self.segments) - 1)
        east0, north0, heading0, curvature, offset = table[index].T
        along = s - offset
        heading = heading0 + curvature * along
        straight = np.abs(curvature) <= _STRAIGHT_CURVATURE_PER_M
        safe_curvature = np.where(straight, 1.0, curvature)
        east = np.where(
            straight, east0 + along * np.cos(heading0), east0 + (np.sin(heading) - np.sin(heading0)) / safe_curvature
        )
        north = np.where(
            straight, north0 + along * np.sin(heading0), north0 - (np.cos(heading) - np.cos(heading0)) / safe_curvature
        )
        return PathSamples(s, east, north, wrap_to_2pi(heading))

    def sample_every(self, spacing_m: float) -> PathSamples:
        """Samples every spacing_m from the start, always including the end point."""
        if spacing_m <= 0:
            raise ValueError(f"sample spacing must be positive, got {spacing_m}")
        length = self.length_m
        count = int(math.floor(length / spacing_m + 1e-9))
        arc = np.arange(count + 1) * spacing_m
        if length - arc[-1] > 1e-9:
            arc = np.append(arc, length)
        return self.sample(arc)
