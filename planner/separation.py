"""Safe separation between airborne UAVs over time, in time and memory that grow with N x horizon.

Model. Every UAV flies its path at constant speed from the epoch (t = 0) and is airborne until its
recovery; an unrecovered UAV holds its course until the horizon. All UAVs are at one altitude, so
separation is horizontal distance.

The closest approach of a pair ("exact" below) is that of the piecewise-linear motion through their
positions at every fine step (SweepGrid.fine_step_s, 0.5 s) and at the instant t_c the first of the two
leaves the air. t_c is a node because a UAV leaves the air at its recovery instant, and the moments
just before it, next to the mother, matter most. On a 2 km turn a 0.5 s chord is within 0.16 m of the
arc (a 1 s chord within 0.63 m, and two UAVs' errors add up).

Doing that for every pair costs N^2 x horizon. Instead:

* Broad phase. Time is cut into blocks (60 s). Each flight is summarised per block by the exact
  axis-aligned bounding box of its continuous path in that block (lines and arcs have closed-form
  boxes), so the box also holds its fine samples and, being convex, the linear motion between them.
  If two boxes are more than r apart on either axis, the UAVs are more than r apart throughout the
  block. Box pairs within r on both axes are found with a grid hash per block: cells at least a box's
  width plus r wide, so the lower-left corners of two such boxes lie in the same or adjacent cells.
  Work and memory follow the number of boxes and of close pairs, never N^2.
* Narrow phase, for candidate (pair, block)s only, all in one vectorised pass. The pair's positions
  every coarse step (5 s) give a lower bound per interval: two UAVs d0 and d1 apart at its ends, closing
  at most at V_a + V_b, are never closer than (d0 + d1 - (V_a + V_b) h) / 2 within it. Only intervals
  that bound cannot clear are computed exactly, on the fine grid.

Conservative: a (pair, block) in which the pair comes within r (on the fine grid or continuously) has
boxes within r on both axes, so it is a candidate, and its close interval survives the screen; a
conflict is never missed.

The minimum separation is found with the same machinery and an expanding radius: the closest exact
approach among the candidates within r is the global minimum if it is at most r (every other pair stays
further than r apart); otherwise r grows (doubled, or to the closest approach found) and the search is
repeated, up to a cap (see closest_pair).

time_grid, track_along_path, holding_course and closest_approach are the brute-force reference: whole
tracks on a common grid, every pair compared.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from planner.path import Path, Pose, Segment

DEFAULT_TIME_STEP_S = 1.0
# Beyond this no pair is searched for the minimum separation: UAVs further apart than this are
# reported as "at least this far apart" (see closest_pair).
REPORT_RADIUS_CAP_M = 100_000.0
# Candidate rows handled at once, so memory stays bounded however crowded the sky.
_PAIR_CHUNK = 1 << 18
_NARROW_CHUNK = 1 << 13
# Boxes are grown by this much, against rounding (the narrow phase computes positions separately).
_BOX_SLACK_M = 0.01
# As in planner.path: below this curvature a segment is straight.
_STRAIGHT_CURVATURE_PER_M = 1e-12
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class SweepGrid:
    """The time steps of the sweep: block_s a whole number of coarse steps, each a whole number of fine steps."""

    fine_step_s: float = 0.5
    coarse_step_s: float = 5.0
    block_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("fine_step_s", "coarse_step_s", "block_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        for longer, shorter in (("block_s", "coarse_step_s"), ("coarse_step_s", "fine_step_s")):
            ratio = getattr(self, longer) / getattr(self, shorter)
            if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
                raise ValueError(
                    f"{longer} ({getattr(self, longer)}) must be a whole number of {shorter} ({getattr(self, shorter)})"
                )

    @property
    def fine_per_block(self) -> int:
        return round(self.block_s / self.fine_step_s)

    @property
    def coarse_per_block(self) -> int:
        return round(self.block_s / self.coarse_step_s)

    @property
    def fine_per_coarse(self) -> int:
        return round(self.coarse_step_s / self.fine_step_s)

    def block_count(self, airborne_until_s: float) -> int:
        """Blocks a flight airborne on [0, airborne_until_s] touches (its last instant closes the last one)."""
        return max(1, math.ceil(airborne_until_s / self.block_s - 1e-12))

    def box_extent_bound_m(self, speed_m_s: float) -> float:
        """No box of a flight at this speed is wider or taller than this: it flies speed * block_s in one."""
        return speed_m_s * self.block_s * (1.0 + 1e-9) + 2.0 * _BOX_SLACK_M + 1e-6


DEFAULT_GRID = SweepGrid()


# ----------------------------------------------------------------------------- flights and boxes


@dataclass(frozen=True)
class Flight:
    """One UAV flying `path` at speed_m_s from t = 0, airborne until airborne_until_s (inclusive)."""

    uav_id: int
    path: Path
    speed_m_s: float
    airborne_until_s: float

    @staticmethod
    def holding(uav_id: int, pose: Pose, speed_m_s: float, until_s: float) -> Flight:
        return Flight(uav_id, Path(pose, (Segment.line(speed_m_s * until_s + 1.0),)), speed_m_s, until_s)

    def positions(self, time_s: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        samples = self.path.sample(np.asarray(time_s, dtype=float) * self.speed_m_s)
        return samples.east_m, samples.north_m

    @functools.cached_property
    def segment_table(self) -> np.ndarray:
        """Per segment [start east, start north, start heading, curvature, start arc length]."""
        poses = self.path.segment_start_poses()
        segments = self.path.segments or (Segment.line(0.0),)
        offsets = np.cumsum([0.0] + [segment.length_m for segment in segments[:-1]])
        return np.array(
            [
                [pose.east_m, pose.north_m, pose.heading_rad, segment.curvature_per_m, offset]
                for pose, segment, offset in zip(poses, segments, offsets, strict=False)
            ]
        )


@dataclass(frozen=True)
class FlightBoxes:
    """Per time block of one flight (block j covers [j, j + 1] * block_s), a box containing every
    position it flies in that block while airborne."""

    east_min_m: np.ndarray
    east_max_m: np.ndarray
    north_min_m: np.ndarray
    north_max_m: np.ndarray

    @property
    def block_count(self) -> int:
        return self.east_min_m.size


def flight_boxes(flight: Flight, grid: SweepGrid = DEFAULT_GRID) -> FlightBoxes:
    """The bounding box of the continuous path in each block, exactly, grown by _BOX_SLACK_M.

    The path in a block is cut at segment ends into single lines and arcs. A line lies between its
    ends; an arc also reaches its circle's eastmost point where its heading sweeps through north (or
    south, turning right), and likewise for the other three sides.
    """
    table = flight.segment_table
    blocks = grid.block_count(flight.airborne_until_s)
    end_m = min(flight.speed_m_s * flight.airborne_until_s, flight.path.length_m)
    edges_m = np.minimum(np.arange(blocks + 1) * (grid.block_s * flight.speed_m_s), end_m)
    segment_starts_m = table[:, 4]
    cuts_m = np.union1d(edges_m, segment_starts_m[(segment_starts_m > 0.0) & (segment_starts_m < end_m)])
    start_m, stop_m = cuts_m[:-1], cuts_m[1:]
    piece_block = np.clip(np.searchsorted(edges_m, start_m, side="right") - 1, 0, blocks - 1)
    segment = np.clip(np.searchsorted(segment_starts_m, start_m, side="right") - 1, 0, table.shape[0] - 1)
    east_min, east_max, north_min, north_max = _piece_boxes(table[segment], start_m, stop_m)
    # Each block holds its edge positions too, so a block left with no piece (a zero-length end) has a box.
    edge_east, edge_north = _along_segments(
        table[np.clip(np.searchsorted(segment_starts_m, edges_m, side="right") - 1, 0, table.shape[0] - 1)], edges_m
    )
    box = [
        np.minimum(edge_east[:-1], edge_east[1:]),
        np.maximum(edge_east[:-1], edge_east[1:]),
        np.minimum(edge_north[:-1], edge_north[1:]),
        np.maximum(edge_north[:-1], edge_north[1:]),
    ]
    for column, values, reduce in zip(
        box, (east_min, east_max, north_min, north_max), (np.minimum, np.maximum, np.minimum, np.maximum), strict=True
    ):
        reduce.at(column, piece_block, values)
    return FlightBoxes(box[0] - _BOX_SLACK_M, box[1] + _BOX_SLACK_M, box[2] - _BOX_SLACK_M, box[3] + _BOX_SLACK_M)


def _piece_boxes(
    rows: np.ndarray, start_m: np.ndarray, stop_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bounding boxes of pieces [start_m, stop_m] (arc length along the path) of the segments in rows."""
    east_a, north_a = _along_segments(rows, start_m)
    east_b, north_b = _along_segments(rows, stop_m)
    east0, north0, heading0, curvature, offset = rows.T
    curved = np.abs(curvature) > _STRAIGHT_CURVATURE_PER_M
    signed_radius = 1.0 / np.where(curved, curvature, 1.0)
    heading_a = heading0 + curvature * (start_m - offset)
    heading_b = heading0 + curvature * (stop_m - offset)
    low, high = np.minimum(heading_a, heading_b), np.maximum(heading_a, heading_b)
    # On an arc, position = centre + signed_radius * (sin heading, -cos heading).
    centre_e = east0 - signed_radius * np.sin(heading0)
    centre_n = north0 + signed_radius * np.cos(heading0)
    radius = np.abs(signed_radius)
    left = curvature > 0

    def reached(heading_if_left: float, heading_if_right: float) -> np.ndarray:
        target = np.where(left, heading_if_left, heading_if_right)
        # (The casts here and below: numpy's stubs type arithmetic and comparisons of arrays of unknown dtype as Any.)
        return cast(np.ndarray, curved & (np.ceil((low - target) / TWO_PI) <= np.floor((high - target) / TWO_PI)))

    half_pi = math.pi / 2.0
    east_min = np.minimum(east_a, east_b)
    east_max = np.maximum(east_a, east_b)
    north_min = np.minimum(north_a, north_b)
    north_max = np.maximum(north_a, north_b)
    east_max = np.where(reached(half_pi, -half_pi), np.maximum(east_max, centre_e + radius), east_max)
    east_min = np.where(reached(-half_pi, half_pi), np.minimum(east_min, centre_e - radius), east_min)
    north_max = np.where(reached(math.pi, 0.0), np.maximum(north_max, centre_n + radius), north_max)
    north_min = np.where(reached(0.0, math.pi), np.minimum(north_min, centre_n - radius), north_min)
    return east_min, east_max, north_min, north_max


def _along_segments(rows: np.ndarray, arc_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions at arc lengths arc_m of the segments in rows ([..., 5] rows of a segment table): the
    closed forms of planner.path."""
    east0, north0, heading0, curvature, offset = (rows[..., column] for column in range(5))
    along = arc_m - offset
    straight = np.abs(curvature) <= _STRAIGHT_CURVATURE_PER_M
    safe_curvature = np.where(straight, 1.0, curvature)
    heading = heading0 + curvature * along
    east = np.where(
        straight, east0 + along * np.cos(heading0), east0 + (np.sin(heading) - np.sin(heading0)) / safe_curvature
    )
    north = np.where(
        straight, north0 + along * np.sin(heading0), north0 - (np.cos(heading) - np.cos(heading0)) / safe_curvature
    )
    return east, north


def boxes_within(a: FlightBoxes, b: FlightBoxes, radius_m: float) -> np.ndarray:
    """Blocks in which the boxes of a and b are within radius_m on both axes."""
    common = min(a.block_count, b.block_count)
    near = _near(
        a.east_min_m[:common],
        a.east_max_m[:common],
        a.north_min_m[:common],
        a.north_max_m[:common],
        b.east_min_m[:common],
        b.east_max_m[:common],
        b.north_min_m[:common],
        b.north_max_m[:common],
        radius_m,
    )
    return np.flatnonzero(near)


# A box per row: (east_min, east_max, north_min, north_max), m.
Box = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _box_rows(box: Box, rows: np.ndarray) -> Box:
    east_min, east_max, north_min, north_max = box
    return east_min[rows], east_max[rows], north_min[rows], north_max[rows]


def _near(
    ae0: np.ndarray,
    ae1: np.ndarray,
    an0: np.ndarray,
    an1: np.ndarray,
    be0: np.ndarray,
    be1: np.ndarray,
    bn0: np.ndarray,
    bn1: np.ndarray,
    radius_m: float,
) -> np.ndarray:
    return cast(
        np.ndarray,
        (ae0 - be1 <= radius_m) & (be0 - ae1 <= radius_m) & (an0 - bn1 <= radius_m) & (bn0 - an1 <= radius_m),
    )


def _box_gap_m(
    ae0: np.ndarray,
    ae1: np.ndarray,
    an0: np.ndarray,
    an1: np.ndarray,
    be0: np.ndarray,
    be1: np.ndarray,
    bn0: np.ndarray,
    bn1: np.ndarray,
) -> np.ndarray:
    """Euclidean distance between boxes: a lower bound on the distance between anything inside them."""
    gap_e = np.maximum(0.0, np.maximum(ae0 - be1, be0 - ae1))
    gap_n = np.maximum(0.0, np.maximum(an0 - bn1, bn0 - an1))
    return cast(np.ndarray, np.hypot(gap_e, gap_n))


@dataclass(frozen=True)
class Candidates:
    """(pair, block)s the broad phase cannot clear. flight_a < flight_b, indices into the flights given."""

    flight_a: np.ndarray
    flight_b: np.ndarray
    block: np.ndarray
    lower_bound_m: np.ndarray  # distance between the two boxes: no closer than this in that block

    def __len__(self) -> int:
        return self.block.size

    def take(self, rows: np.ndarray) -> Candidates:
        return Candidates(self.flight_a[rows], self.flight_b[rows], self.block[rows], self.lower_bound_m[rows])

    @staticmethod
    def empty() -> Candidates:
        none = np.empty(0, dtype=np.int64)
        return Candidates(none, none, none, np.empty(0))

    @staticmethod
    def concatenate(parts: Sequence[Candidates]) -> Candidates:
        if not parts:
            return Candidates.empty()
        return Candidates(
            *(
                np.concatenate([getattr(p, name) for p in parts])
                for name in ("flight_a", "flight_b", "block", "lower_bound_m")
            )
        )


class BoxIndex:
    """The boxes of many flights, hashed by (block, cell of the lower-left corner), for one radius.

    Flights are numbered by their position in the list given. max_extent_m bounds the width and height
    of any box queried later (with against); the boxes given are measured anyway.
    """

    def __init__(self, boxes: Sequence[FlightBoxes], radius_m: float, max_extent_m: float = 0.0):
        self.radius_m = float(radius_m)
        counts = np.array([b.block_count for b in boxes], dtype=np.int64)
        owner = np.repeat(np.arange(len(boxes), dtype=np.int64), counts)
        block = np.arange(owner.size, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
        columns = [
            np.concatenate([getattr(b, name) for b in boxes]) if boxes else np.empty(0)
            for name in ("east_min_m", "east_max_m", "north_min_m", "north_max_m")
        ]
        east_min, east_max, north_min, north_max = columns
        extent = max(
            float(max_extent_m),
            float(np.max(east_max - east_min, initial=0.0)),
            float(np.max(north_max - north_min, initial=0.0)),
        )
        # Two boxes within r with corners in cells two apart would need a box wider than the cell minus r.
        self.cell_m = (extent + self.radius_m) * (1.0 + 1e-6) + 1.0
        self._origin = (float(np.min(east_min, initial=0.0)), float(np.min(north_min, initial=0.0)))
        cell_e, cell_n = self._cells(east_min, north_min)
        self._shape = (
            int(np.max(block, initial=0)) + 1,
            int(np.max(cell_e, initial=0)) + 1,
            int(np.max(cell_n, initial=0)) + 1,
        )
        while math.prod(self._shape) >= 2**62:  # keys must fit in int64: coarser cells are still correct
            self.cell_m *= 2.0
            cell_e, cell_n = self._cells(east_min, north_min)
            self._shape = (self._shape[0], int(cell_e.max()) + 1, int(cell_n.max()) + 1)
        key = self._key(block, cell_e, cell_n)
        order = np.argsort(key, kind="stable")
        self._key_sorted = key[order]
        self.owner, self.block = owner[order], block[order]
        self._cell_e, self._cell_n = cell_e[order], cell_n[order]
        self._box: Box = (east_min[order], east_max[order], north_min[order], north_max[order])

    def __len__(self) -> int:
        return self.owner.size

    def _cells(self, east_m: np.ndarray, north_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.floor((east_m - self._origin[0]) / self.cell_m).astype(np.int64),
            np.floor((north_m - self._origin[1]) / self.cell_m).astype(np.int64),
        )

    def _key(self, block: np.ndarray, cell_e: np.ndarray, cell_n: np.ndarray) -> np.ndarray:
        return cast(np.ndarray, (block * self._shape[1] + cell_e) * self._shape[2] + cell_n)

    def _column_range(
        self, block: np.ndarray, cell_e: np.ndarray, cell_n_low: np.ndarray, cell_n_high: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """[start, stop) of the sorted rows in cells (block, cell_e, cell_n_low .. cell_n_high): one run
        of keys, since the north cell is the key's last digit. Empty outside the grid."""
        low, high = np.maximum(cell_n_low, 0), np.minimum(cell_n_high, self._shape[2] - 1)
        inside = (cell_e >= 0) & (cell_e < self._shape[1]) & (block >= 0) & (block < self._shape[0]) & (low <= high)
        start = np.searchsorted(self._key_sorted, self._key(block, cell_e, low), side="left")
        stop = np.searchsorted(self._key_sorted, self._key(block, cell_e, high), side="right")
        return start, np.where(inside, stop, start)

    def pairs(self, eligible: np.ndarray | None = None) -> Candidates:
        """Every (pair, block) of different flights whose boxes are within the radius, with at least one
        eligible flight of the two (all flights when eligible is None)."""
        rows = np.arange(len(self), dtype=np.int64)
        block, cell_e, cell_n = self.block, self._cell_e, self._cell_n
        # Half of the neighbourhood, so each pair of cells is visited once: the later rows of the same
        # cell, the cell to the north, and the three cells of the next column east.
        ranges = [
            (rows + 1, np.searchsorted(self._key_sorted, self._key_sorted, side="right")),
            self._column_range(block, cell_e, cell_n + 1, cell_n + 1),
            self._column_range(block, cell_e + 1, cell_n - 1, cell_n + 1),
        ]
        parts = [self._pairs_in(rows, start, stop, eligible) for start, stop in ranges]
        return Candidates.concatenate([part for part in parts if len(part)])

    def _pairs_in(
        self, query: np.ndarray, start: np.ndarray, stop: np.ndarray, eligible: np.ndarray | None
    ) -> Candidates:
        parts = []
        for query_rows, other_rows in _expand_ranges(query, start, stop):
            a, b = self.owner[query_rows], self.owner[other_rows]
            keep = a != b
            if eligible is not None:
                keep &= eligible[a] | eligible[b]
            box_a, box_b = _box_rows(self._box, query_rows), _box_rows(self._box, other_rows)
            keep &= _near(*box_a, *box_b, self.radius_m)
            if np.any(keep):
                lower = _box_gap_m(*_box_rows(box_a, keep), *_box_rows(box_b, keep))
                parts.append(
                    Candidates(np.minimum(a, b)[keep], np.maximum(a, b)[keep], self.block[query_rows][keep], lower)
                )
        return Candidates.concatenate(parts)

    def against(self, query: FlightBoxes, ignore: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(flight, block) of every indexed box within the radius of the query's box in the same block,
        skipping flights where ignore is True."""
        blocks = np.arange(min(query.block_count, self._shape[0]), dtype=np.int64)
        q_box: Box = (
            query.east_min_m[: blocks.size],
            query.east_max_m[: blocks.size],
            query.north_min_m[: blocks.size],
            query.north_max_m[: blocks.size],
        )
        cell_e, cell_n = self._cells(q_box[0], q_box[2])
        flights, found_blocks = [], []
        for de in (-1, 0, 1):
            start, stop = self._column_range(blocks, cell_e + de, cell_n - 1, cell_n + 1)
            for query_rows, other_rows in _expand_ranges(blocks, start, stop):
                keep = _near(*_box_rows(q_box, query_rows), *_box_rows(self._box, other_rows), self.radius_m)
                owner = self.owner[other_rows]
                if ignore is not None:
                    keep &= ~ignore[owner]
                flights.append(owner[keep])
                found_blocks.append(self.block[other_rows][keep])
        if not flights:
            return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
        return np.concatenate(flights), np.concatenate(found_blocks)


def _expand_ranges(query: np.ndarray, start: np.ndarray, stop: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Yield (query row, other row) arrays pairing query[i] with every row in [start[i], stop[i]),
    in chunks of at most _PAIR_CHUNK pairs."""
    counts = np.maximum(stop - start, 0)
    nonzero = np.flatnonzero(counts)
    query, start, counts = query[nonzero], start[nonzero], counts[nonzero]
    ends = np.cumsum(counts)
    first = 0
    while first < counts.size:
        last = max(first + 1, int(np.searchsorted(ends, (ends[first] - counts[first]) + _PAIR_CHUNK, side="right")))
        c = counts[first:last]
        offsets = np.arange(int(c.sum()), dtype=np.int64) - np.repeat(np.cumsum(c) - c, c)
        yield np.repeat(query[first:last], c), np.repeat(start[first:last], c) + offsets
        first = last


# ----------------------------------------------------------------------------- narrow phase


class _StackedPaths:
    """The segment tables of several flights end to end, so that positions along any of them can be
    computed in one vectorised pass (the same closed forms as Path.sample)."""

    def __init__(self, flights: Sequence[Flight]):
        tables = [flight.segment_table for flight in flights]
        sizes = np.array([table.shape[0] for table in tables], dtype=np.int64)
        self._table = np.concatenate(tables)
        self._first = np.cumsum(sizes) - sizes
        self._last = self._first + sizes - 1
        self._length_m = np.array([flight.path.length_m for flight in flights])
        self._speed_m_s = np.array([flight.speed_m_s for flight in flights])
        # Each path starts where the previous one ends (plus a metre), so one sorted array locates any
        # (path, arc length); the arc length within the segment is then taken from the local offset.
        self._base_m = np.cumsum(self._length_m + 1.0) - (self._length_m + 1.0)
        self._global_start_m = self._table[:, 4] + np.repeat(self._base_m, sizes)

    def positions(self, flight: np.ndarray, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions of flight[i] at time_s[i] (flight broadcast against time_s's trailing axis)."""
        flight = np.broadcast_to(flight, time_s.shape)
        s = np.clip(time_s * self._speed_m_s[flight], 0.0, self._length_m[flight])
        index = np.searchsorted(self._global_start_m, self._base_m[flight] + s, side="right") - 1
        index = np.clip(index, self._first[flight], self._last[flight])
        return _along_segments(self._table[index], s)


def block_closest_approaches(
    flights: Sequence[Flight],
    flight_a: np.ndarray,
    flight_b: np.ndarray,
    block: np.ndarray,
    grid: SweepGrid = DEFAULT_GRID,
    below_m: float = math.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact closest approach (distance, time) of each (flight_a[i], flight_b[i]) within block[i], on the
    fine grid closed by the first of the two leaving the air. Blocks must be ones both fly in.

    Only approaches closer than below_m are wanted: coarse intervals that provably stay at least that far
    apart are skipped, so a distance of below_m or more is only that of the rest of the block, or inf
    (time nan) when nothing was left.
    """
    flight_a, flight_b, block = (np.asarray(x, dtype=np.int64) for x in (flight_a, flight_b, block))
    distance_m, time_s = np.full(block.size, math.inf), np.full(block.size, math.nan)
    if not block.size:
        return distance_m, time_s
    involved, inverse = np.unique(np.concatenate([flight_a, flight_b]), return_inverse=True)
    stacked = _StackedPaths([flights[i] for i in involved])
    local_a, local_b = inverse[: block.size], inverse[block.size :]
    until_s = np.array([flights[i].airborne_until_s for i in involved])
    speed_m_s = np.array([flights[i].speed_m_s for i in involved])
    for first in range(0, block.size, _NARROW_CHUNK):
        rows = np.arange(first, min(first + _NARROW_CHUNK, block.size))
        a, b = local_a[rows], local_b[rows]
        common_until_s = np.minimum(until_s[a], until_s[b])
        start_s = block[rows] * grid.block_s
        if math.isfinite(below_m):
            rows, a, b, common_until_s, start_s = _coarse_screen(
                stacked, rows, a, b, common_until_s, start_s, speed_m_s[a] + speed_m_s[b], grid, below_m
            )
            step_s, steps = grid.coarse_step_s, grid.fine_per_coarse
            if not rows.size:
                continue
        else:
            step_s, steps = grid.block_s, grid.fine_per_block
        # Nodes past the first landing collapse onto it: it closes the grid, as a node of its own.
        offsets_s = np.arange(steps + 1) * grid.fine_step_s
        nodes_s = np.minimum(
            start_s[:, None] + offsets_s[None, :], np.minimum(start_s + step_s, common_until_s)[:, None]
        )
        east_a, north_a = stacked.positions(a[:, None], nodes_s)
        east_b, north_b = stacked.positions(b[:, None], nodes_s)
        found_m, found_s = _polyline_minimum(east_a - east_b, north_a - north_b, nodes_s)
        _keep_smallest(distance_m, time_s, rows, found_m, found_s)
    return distance_m, time_s


def _coarse_screen(
    stacked: _StackedPaths,
    rows: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    common_until_s: np.ndarray,
    start_s: np.ndarray,
    closing_m_s: np.ndarray,
    grid: SweepGrid,
    below_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The coarse intervals of each row in which the pair may come closer than below_m.

    Two UAVs closing at most at closing_m_s, d0 and d1 apart at the ends of an interval of length h, are
    never closer than (d0 + d1 - closing_m_s * h) / 2 within it; nor is their linear motion between fine
    nodes inside it, whose nodes are positions they really fly. Returns the surviving (row, interval)s,
    each interval as its start.
    """
    offsets_s = np.arange(grid.coarse_per_block + 1) * grid.coarse_step_s
    nodes_s = np.minimum(start_s[:, None] + offsets_s[None, :], common_until_s[:, None])
    east_a, north_a = stacked.positions(a[:, None], nodes_s)
    east_b, north_b = stacked.positions(b[:, None], nodes_s)
    apart_m = np.hypot(east_a - east_b, north_a - north_b)
    lower_m = (apart_m[:, :-1] + apart_m[:, 1:] - closing_m_s[:, None] * np.diff(nodes_s, axis=1)) / 2.0
    row, interval = np.nonzero(lower_m < below_m)
    return rows[row], a[row], b[row], common_until_s[row], nodes_s[row, interval]


def _keep_smallest(
    distance_m: np.ndarray, time_s: np.ndarray, rows: np.ndarray, found_m: np.ndarray, found_s: np.ndarray
) -> None:
    """distance_m[rows] = min(distance_m[rows], found_m), with the time of the minimum; rows may repeat."""
    order = np.lexsort((found_m, rows))
    rows, found_m, found_s = rows[order], found_m[order], found_s[order]
    first = np.ones(rows.size, dtype=bool)
    first[1:] = rows[1:] != rows[:-1]
    rows, found_m, found_s = rows[first], found_m[first], found_s[first]
    better = found_m < distance_m[rows]
    distance_m[rows[better]] = found_m[better]
    time_s[rows[better]] = found_s[better]


def _polyline_minimum(
    rel_east_m: np.ndarray, rel_north_m: np.ndarray, nodes_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the smallest norm of the piecewise-linear relative position through the nodes, and when."""
    e0, n0 = rel_east_m[:, :-1], rel_north_m[:, :-1]
    de, dn = rel_east_m[:, 1:] - e0, rel_north_m[:, 1:] - n0
    speed_sq = de * de + dn * dn
    moving = speed_sq > 0
    fraction = np.clip(-(e0 * de + n0 * dn) / np.where(moving, speed_sq, 1.0), 0.0, 1.0) * moving
    distance = np.hypot(e0 + fraction * de, n0 + fraction * dn)
    best = np.argmin(distance, axis=1)
    rows = np.arange(distance.shape[0])
    t0, t1 = nodes_s[rows, best], nodes_s[rows, best + 1]
    return distance[rows, best], t0 + fraction[rows, best] * (t1 - t0)


def pair_minima(
    flight_a: np.ndarray, flight_b: np.ndarray, distance_m: np.ndarray, time_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The smallest distance (and its time) per distinct pair: (flight_a, flight_b, distance, time)."""
    if not distance_m.size:
        return flight_a, flight_b, distance_m, time_s
    order = np.lexsort((time_s, distance_m, flight_b, flight_a))
    a, b = flight_a[order], flight_b[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = (a[1:] != a[:-1]) | (b[1:] != b[:-1])
    keep = order[first]
    return flight_a[keep], flight_b[keep], distance_m[keep], time_s[keep]


# ----------------------------------------------------------------------------- reports


@dataclass(frozen=True, slots=True)
class ClosestApproach:
    uav_a: int
    uav_b: int
    distance_m: float
    time_s: float


@dataclass(frozen=True)
class SeparationReport:
    # inf when fewer than two UAVs share the air; REPORT_RADIUS_CAP_M (closest None) when no pair comes
    # within it; nan when not computed
    min_distance_m: float
    closest: ClosestApproach | None
    conflicts: tuple[ClosestApproach, ...]  # pairs closer than the safe separation

    @property
    def is_safe(self) -> bool:
        return not self.conflicts


@dataclass(frozen=True)
class PairApproach:
    """A closest approach by flight index (into the flights given)."""

    flight_a: int
    flight_b: int
    distance_m: float
    time_s: float


def find_conflicts(
    flights: Sequence[Flight],
    boxes: Sequence[FlightBoxes],
    safe_m: float,
    eligible: np.ndarray | None = None,
    grid: SweepGrid = DEFAULT_GRID,
) -> list[PairApproach]:
    """Every pair (with an eligible flight, if given) closer than safe_m, closest first."""
    candidates = BoxIndex(boxes, safe_m).pairs(eligible)
    distance, time = block_closest_approaches(
        flights, candidates.flight_a, candidates.flight_b, candidates.block, grid, below_m=safe_m
    )
    a, b, distance, time = pair_minima(candidates.flight_a, candidates.flight_b, distance, time)
    close = np.flatnonzero(distance < safe_m)
    close = close[np.argsort(distance[close], kind="stable")]
    return [PairApproach(int(a[i]), int(b[i]), float(distance[i]), float(time[i])) for i in close]


@dataclass(frozen=True)
class ClosestPair:
    """The result of closest_pair. approach None: distance inf when fewer than two flights (or none
    eligible) exist, else no such pair comes within the cap and distance is the cap (a lower bound)."""

    approach: PairApproach | None
    distance_m: float
    candidates_examined: int  # (pair, block)s computed exactly, over all radii


def closest_pair(
    flights: Sequence[Flight],
    boxes: Sequence[FlightBoxes],
    start_radius_m: float,
    eligible: np.ndarray | None = None,
    cap_m: float = REPORT_RADIUS_CAP_M,
    max_extent_m: float = 0.0,
    grid: SweepGrid = DEFAULT_GRID,
) -> ClosestPair:
    """The exact closest pair (with at least one eligible flight, if given) over the whole flight.

    Every flight is airborne at t = 0, so any two share the air. At radius r, the closest approach found
    among the candidates is the global minimum if it is at most r; if not, r doubles (or grows to the
    approach found, if that is closer: the next round then surely ends), up to cap_m. Past the cap the
    swarm is reported as at least cap_m apart: the search would then cost more and tell nothing useful.
    """
    if len(flights) < 2 or (eligible is not None and not np.any(eligible)):
        return ClosestPair(None, math.inf, 0)
    radius_m = min(max(float(start_radius_m), 1.0), cap_m)
    examined = 0
    while True:
        candidates = BoxIndex(boxes, radius_m, max_extent_m).pairs(eligible)
        # Approaches up to 2r are computed exactly: enough to end this round or choose the next radius.
        best, computed = _best_by_branch_and_bound(flights, candidates, 2.0 * radius_m, grid)
        examined += computed
        if best is not None and best.distance_m <= radius_m:
            return ClosestPair(best, best.distance_m, examined)
        if radius_m >= cap_m:
            return ClosestPair(None, cap_m, examined)
        radius_m = min(2.0 * radius_m, best.distance_m if best is not None else math.inf, cap_m)


def _best_by_branch_and_bound(
    flights: Sequence[Flight], candidates: Candidates, below_m: float, grid: SweepGrid
) -> tuple[PairApproach | None, int]:
    """The closest approach below below_m among the candidates, taken in order of their box gaps, until
    the next gap is no smaller than the best found."""
    order = np.argsort(candidates.lower_bound_m, kind="stable")
    best: PairApproach | None = None
    computed, batch = 0, 256
    while computed < order.size:
        rows = order[computed : computed + batch]
        bound_m = best.distance_m if best is not None else below_m
        if candidates.lower_bound_m[rows[0]] >= bound_m:
            break
        chosen = candidates.take(rows)
        distance, time = block_closest_approaches(
            flights, chosen.flight_a, chosen.flight_b, chosen.block, grid, below_m=bound_m
        )
        index = int(np.argmin(distance))
        if distance[index] < bound_m:
            best = PairApproach(
                int(chosen.flight_a[index]), int(chosen.flight_b[index]), float(distance[index]), float(time[index])
            )
        computed += rows.size
        batch = min(2 * batch, _NARROW_CHUNK)
    return best, computed


# ----------------------------------------------------------------------------- brute-force reference


@dataclass(frozen=True, slots=True)
class FlightTrack:
    """Where one UAV is on a common time grid: positions while airborne, NaN after it leaves the air.

    A UAV is airborne on a prefix of the grid (from the epoch until its recovery), up to last_index.
    """

    uav_id: int
    east_m: np.ndarray
    north_m: np.ndarray
    last_index: int  # last grid index at which it is airborne (-1: never)


def time_grid(
    horizon_s: float, step_s: float = DEFAULT_TIME_STEP_S, including_s: npt.ArrayLike | None = None
) -> np.ndarray:
    """Instants from 0 to horizon_s at most step_s apart, plus every instant in including_s (within the
    horizon), such as recovery times: a UAV leaves the air at its recovery instant."""
    count = int(math.ceil(horizon_s / step_s - 1e-9))
    grid = np.arange(count + 1) * step_s
    grid[-1] = horizon_s
    if including_s is not None:
        extra = np.asarray(including_s, dtype=float)
        grid = np.union1d(grid, extra[(extra >= 0.0) & (extra <= horizon_s)])
    return grid


def track_along_path(
    uav_id: int, path: Path, speed_m_s: float, airborne_until_s: float, grid_s: np.ndarray
) -> FlightTrack:
    """The UAV flies path at speed_m_s and is airborne until airborne_until_s (inclusive)."""
    last = int(np.searchsorted(grid_s, airborne_until_s + 1e-9, side="right"))
    east = np.full(grid_s.shape, np.nan)
    north = np.full(grid_s.shape, np.nan)
    samples = path.sample(grid_s[:last] * speed_m_s)
    east[:last], north[:last] = samples.east_m, samples.north_m
    return FlightTrack(uav_id, east, north, last - 1)


def holding_course(uav_id: int, pose: Pose, speed_m_s: float, grid_s: np.ndarray) -> FlightTrack:
    path = Path(pose, (Segment.line(speed_m_s * float(grid_s[-1]) + 1.0),))
    return track_along_path(uav_id, path, speed_m_s, float(grid_s[-1]), grid_s)


def closest_approach(a: FlightTrack, b: FlightTrack, grid_s: np.ndarray) -> ClosestApproach:
    """Closest approach while both are airborne; distance inf if they never share the air."""
    rel_east = a.east_m - b.east_m
    rel_north = a.north_m - b.north_m
    e0, e1 = rel_east[:-1], rel_east[1:]
    n0, n1 = rel_north[:-1], rel_north[1:]
    both = np.isfinite(e0) & np.isfinite(e1)
    if not np.any(both):
        single = np.isfinite(rel_east)
        if not np.any(single):
            return ClosestApproach(a.uav_id, b.uav_id, math.inf, math.nan)
        distances = np.hypot(rel_east[single], rel_north[single])
        index = int(np.argmin(distances))
        return ClosestApproach(a.uav_id, b.uav_id, float(distances[index]), float(grid_s[single][index]))
    e0, e1, n0, n1 = e0[both], e1[both], n0[both], n1[both]
    de, dn = e1 - e0, n1 - n0
    speed_sq = de * de + dn * dn
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = np.where(speed_sq > 0, np.clip(-(e0 * de + n0 * dn) / speed_sq, 0.0, 1.0), 0.0)
    distances = np.hypot(e0 + fraction * de, n0 + fraction * dn)
    index = int(np.argmin(distances))
    t0 = grid_s[:-1][both][index]
    t1 = grid_s[1:][both][index]
    return ClosestApproach(a.uav_id, b.uav_id, float(distances[index]), float(t0 + fraction[index] * (t1 - t0)))
