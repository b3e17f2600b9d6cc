"""Curvature-bounded paths as values: a start pose and a list of line and arc segments.

Used for UAV paths and for the mother aircraft's route alike. Everything is in the local metric
plane: metres, radians, heading counter-clockwise from east.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
    s = segment.length_m if distance_m is None else distance_m
    east, north, heading = _advance(pose.east_m, pose.north_m, pose.heading_rad, segment.curvature_per_m, s)
    return Pose(float(east), float(north), float(wrap_to_2pi(heading)))


def _advance(east, north, heading, curvature, s):
    """Closed-form integration of the unicycle along one segment; broadcasts over arrays of s."""
    if abs(curvature) <= _STRAIGHT_CURVATURE_PER_M:
        return east + s * np.cos(heading), north + s * np.sin(heading), heading + 0.0 * s
    new_heading = heading + curvature * s
    east_out = east + (np.sin(new_heading) - np.sin(heading)) / curvature
    north_out = north - (np.cos(new_heading) - np.cos(heading)) / curvature
    return east_out, north_out, new_heading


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

    def __post_init__(self):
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
        poses = [self.start]
        for segment in self.segments:
            poses.append(advance_pose(poses[-1], segment))
        return poses

    @property
    def end(self) -> Pose:
        return self.segment_start_poses()[-1]

    def without_empty_segments(self, tolerance_m: float = 1e-9) -> Path:
        kept = [segment for segment in self.segments if segment.length_m > tolerance_m]
        return Path(self.start, tuple(kept))

    def sample(self, arc_length_m) -> PathSamples:
        """Poses at the given arc lengths (clipped to [0, length]); vectorised per segment."""
        s = np.clip(np.asarray(arc_length_m, dtype=float), 0.0, self.length_m)
        east = np.empty_like(s)
        north = np.empty_like(s)
        heading = np.empty_like(s)
        starts = self.segment_start_poses()
        offset = 0.0
        assigned = np.zeros(s.shape, dtype=bool)
        for index, segment in enumerate(self.segments):
            end = offset + segment.length_m
            last = index == len(self.segments) - 1
            in_segment = ~assigned & ((s <= end) | last)
            if np.any(in_segment):
                pose = starts[index]
                e, n, h = _advance(
                    pose.east_m, pose.north_m, pose.heading_rad, segment.curvature_per_m, s[in_segment] - offset
                )
                east[in_segment], north[in_segment], heading[in_segment] = e, n, h
                assigned |= in_segment
            offset = end
        if not self.segments:
            east[:], north[:], heading[:] = self.start.east_m, self.start.north_m, self.start.heading_rad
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
