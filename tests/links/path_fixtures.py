"""Random and hand-made planner paths for the encoding tests (seeded)."""

import math

import numpy as np

from planner.path import Path, Pose, Segment, advance_pose


def random_path(rng: np.random.Generator, segment_count: int = 8, with_full_circles: bool = True) -> Path:
    """Lines of 50 m - 20 km and arcs of 100 m - 5 km radius, turns up to 1.5 revolutions either way,
    sometimes whole circles (as the planner's homotopy 2 inserts them), sometimes arcs back to back."""
    start = Pose(
        float(rng.uniform(-40_000, 40_000)), float(rng.uniform(-40_000, 40_000)), float(rng.uniform(0, 2 * math.pi))
    )
    segments = []
    for _ in range(segment_count):
        choice = rng.uniform()
        if choice < 0.4:
            segments.append(Segment.line(float(rng.uniform(50, 20_000))))
        elif with_full_circles and choice < 0.55:
            turns = int(rng.integers(1, 3))
            direction = float(rng.choice([-1, 1]))
            segments.append(Segment.arc(float(rng.uniform(2000, 4000)), direction * 2 * math.pi * turns))
            segments.append(Segment.line(float(rng.uniform(50, 5000))))
        else:
            segments.append(
                Segment.arc(float(rng.uniform(100, 5000)), float(rng.choice([-1, 1]) * rng.uniform(0.02, 3 * math.pi)))
            )
    return Path(start, tuple(segments))


def distance_to_path_m(points_east, points_north, path: Path) -> np.ndarray:
    """Exact distance of each point to `path`: nearest point on each line or arc, minimum over segments."""
    px = np.asarray(points_east, dtype=float)
    py = np.asarray(points_north, dtype=float)
    best = np.full(px.shape, np.inf)
    for pose, segment in zip(path.segment_start_poses(), path.segments, strict=False):
        if segment.is_line or segment.radius_m < 1e-3:
            end = advance_pose(pose, segment)
            dx, dy = end.east_m - pose.east_m, end.north_m - pose.north_m
            t = np.clip(((px - pose.east_m) * dx + (py - pose.north_m) * dy) / max(dx * dx + dy * dy, 1e-18), 0, 1)
            best = np.minimum(best, np.hypot(pose.east_m + t * dx - px, pose.north_m + t * dy - py))
            continue
        side = 1.0 if segment.curvature_per_m > 0 else -1.0
        radius = segment.radius_m
        cx = pose.east_m - side * radius * math.sin(pose.heading_rad)
        cy = pose.north_m + side * radius * math.cos(pose.heading_rad)
        # Angle swept from the start radius vector, in the direction of travel.
        start_angle = math.atan2(pose.north_m - cy, pose.east_m - cx)
        angle = side * (np.arctan2(py - cy, px - cx) - start_angle) % (2 * math.pi)
        on_arc = angle <= abs(segment.turn_rad) if abs(segment.turn_rad) < 2 * math.pi else np.ones_like(angle, bool)
        radial = np.abs(np.hypot(px - cx, py - cy) - radius)
        end = advance_pose(pose, segment)
        to_ends = np.minimum(np.hypot(px - pose.east_m, py - pose.north_m), np.hypot(px - end.east_m, py - end.north_m))
        best = np.minimum(best, np.where(on_arc, radial, to_ends))
    return best
