"""Paths of an exact length between two poses: Dubins paths stretched by homotopic constructions.

The extra length e = L - D_w over a Dubins word w (its straight segment has length l) is produced by:

* "1" (the paper's homotopy 1): the straight segment becomes a bump of arcs +mu/theta, -mu/2theta,
  +mu/theta with sin(theta) = mu*l/4. e(theta) = l*theta/sin(theta) - l grows from 0 to its maximum at
  mu = min(1/R, 4/l): (pi/2 - 1)*l when l >= 4R, else 4R*asin(l/4R) - l.
* "2" (the paper's homotopy 2): k full circles of radius r in [R, 2R] inserted at a point of the
  straight segment (at the start of the path for CCC words). e = 2*pi*k*r covers [2*pi*R, inf).
* "3" (ours, closes the paper's coverage gap for l >= 4R): a bump of quarter arcs at radius R with two
  straight legs of length d: +90 deg, d, -180 deg, d, +90 deg. It spans 4R of the straight segment and
  adds e = (2*pi - 4)*R + 2d, covering [(2*pi - 4)*R, inf). For l >= 4R, "1" reaches (pi/2-1)*l >=
  (2*pi-4)*R, so "1" and "3" together cover every extra length.

Every Dubins word (not only the shortest) is a base for these constructions, which fills part of
the remaining gap for short straight segments (l < 4R). What is still not covered is reported, and
never approximated: a returned path always has the requested length.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal, cast

import numpy as np
import numpy.typing as npt
from scipy.optimize import brentq

from planner.dubins import CSC_WORDS, DubinsPath, DubinsWords, dubins_word_paths
from planner.errors import PlannerError, UncoveredLengthError
from planner.path import Path, Pose, Segment

TWO_PI = 2.0 * math.pi
# The constructions as integer codes, for the vectorised predicate (construction_for_extra), and as the names a
# path carries (ShapedPath.homotopy, the plan's JSON): "dubins" is a path that needed no stretch.
HOMOTOPY_NONE = 0
HOMOTOPY_BUMP = 1
HOMOTOPY_LOOPS = 2
HOMOTOPY_LEGGED_BUMP = 3
Homotopy = Literal["dubins", "1", "2", "3"]
HOMOTOPY_NAMES: dict[int, Homotopy] = {HOMOTOPY_BUMP: "1", HOMOTOPY_LOOPS: "2", HOMOTOPY_LEGGED_BUMP: "3"}

# A path's length and end pose are checked to these tolerances before it is returned.
LENGTH_TOLERANCE_M = 1e-3
END_POSITION_TOLERANCE_M = 1e-3
END_HEADING_TOLERANCE_RAD = 1e-6


def bump_max_extra_m(line_length_m: npt.ArrayLike, turn_radius_m: float) -> np.ndarray:
    """Largest extra length homotopy 1 can add to a straight segment (vectorised)."""
    line = np.asarray(line_length_m, dtype=float)
    ratio = np.clip(line / (4.0 * turn_radius_m), 0.0, 1.0)
    return np.where(
        line >= 4.0 * turn_radius_m, (math.pi / 2.0 - 1.0) * line, 4.0 * turn_radius_m * np.arcsin(ratio) - line
    )


def construction_for_extra(extra_m: npt.ArrayLike, line_length_m: npt.ArrayLike, turn_radius_m: float) -> np.ndarray:
    """Which construction makes this extra length on a word with this straight length (vectorised).

    Returns HOMOTOPY_NONE (0) where no construction can, else 1, 2 or 3, preferring the paper's "1",
    then "2", then "3". This single predicate defines both the time windows and the path builder, so a
    window never holds a time the builder cannot fly.
    """
    extra = np.asarray(extra_m, dtype=float)
    line = np.asarray(line_length_m, dtype=float)
    non_negative = extra >= 0.0
    by_bump = non_negative & (extra <= bump_max_extra_m(line, turn_radius_m))
    by_loops = extra >= TWO_PI * turn_radius_m
    by_legged = (line >= 4.0 * turn_radius_m) & (extra >= (TWO_PI - 4.0) * turn_radius_m)
    return np.where(
        by_bump,
        HOMOTOPY_BUMP,
        np.where(by_loops, HOMOTOPY_LOOPS, np.where(by_legged, HOMOTOPY_LEGGED_BUMP, HOMOTOPY_NONE)),
    )


def feasible_lengths(words: DubinsWords, path_length_m: npt.ArrayLike) -> np.ndarray:
    """Whether a path of exactly path_length_m exists, given all Dubins words (vectorised)."""
    lines = words.line_lengths_m
    extras = np.asarray(path_length_m, dtype=float) - words.lengths_m
    codes = construction_for_extra(np.where(np.isfinite(extras), extras, -1.0), lines, words.turn_radius_m)
    return cast(np.ndarray, np.any(codes != HOMOTOPY_NONE, axis=0))  # numpy's stubs: a reduction is Any


# ----------------------------------------------------------------------------- coverage


@dataclass(frozen=True)
class LengthCoverage:
    """Which extra lengths (over the shortest Dubins path) can be flown between two poses."""

    dubins_length_m: float
    word: str
    line_length_m: float
    intervals_m: tuple[tuple[float, float], ...]  # union over everything; hi may be inf
    by_construction: dict[str, tuple[tuple[float, float], ...]]

    def covers(self, extra_m: float) -> bool:
        return any(lo <= extra_m <= hi for lo, hi in self.intervals_m)

    def gap_around(self, extra_m: float) -> tuple[float, float]:
        """The uncovered band that contains extra_m (extra_m must not be covered)."""
        lo, hi = 0.0, math.inf
        for a, b in self.intervals_m:
            if b < extra_m:
                lo = max(lo, b)
            elif a > extra_m:
                hi = min(hi, a)
        return lo, hi


Intervals = tuple[tuple[float, float], ...]  # (lo, hi) bands of extra length, m; hi may be inf


def _merge(intervals: Iterable[tuple[float, float]]) -> Intervals:
    merged: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if merged and lo <= merged[-1][1] + 1e-9:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return tuple((lo, hi) for lo, hi in merged)


def _word_intervals(base_extra_m: float, line_m: float, turn_radius_m: float) -> dict[str, Intervals]:
    out: dict[str, Intervals] = {
        "1": ((base_extra_m, base_extra_m + float(bump_max_extra_m(line_m, turn_radius_m))),),
        "2": ((base_extra_m + TWO_PI * turn_radius_m, math.inf),),
    }
    out["3"] = ((base_extra_m + (TWO_PI - 4.0) * turn_radius_m, math.inf),) if line_m >= 4.0 * turn_radius_m else ()
    return out


def length_coverage(start: Pose, goal: Pose, turn_radius_m: float) -> LengthCoverage:
    """Coverage of extra lengths. by_construction keys "1", "2", "3" are on the shortest word;
    "other_words" is the union of all constructions on the other Dubins words."""
    words = _words_or_error(start, goal, turn_radius_m)
    shortest = words[0]
    base = shortest.length_m
    by_construction = {
        key: _merge(value) for key, value in _word_intervals(0.0, shortest.line_length_m, turn_radius_m).items()
    }
    others: list[tuple[float, float]] = []
    for word in words[1:]:
        for intervals in _word_intervals(word.length_m - base, word.line_length_m, turn_radius_m).values():
            others.extend(intervals)
    by_construction["other_words"] = _merge(others)
    union = _merge([iv for intervals in by_construction.values() for iv in intervals])
    return LengthCoverage(base, shortest.word, shortest.line_length_m, union, by_construction)


# ----------------------------------------------------------------------------- construction


@dataclass(frozen=True, slots=True)
class PathVariant:
    """The free choices of a construction: they change the shape, never the length or the ends.

    side: +1 bumps and loops to the left of the straight segment, -1 to the right.
    position: where along the straight segment a loop or legged bump sits, 0 (start) .. 1 (end).
    option: which (Dubins word, construction) pair makes the length, in construction_options' order: 0 is the
    shortest word that can and the paper's preferred construction on it; others approach the goal from
    another side or stretch the path another way, which is what separates two UAVs whose default paths
    cross.
    tight_loops: loops ("2") in as many turns as fit at radius >= R (the paper's k = ceil(e / 4 pi R) makes
    them as wide as 2R): a long loiter then takes the smallest disc, which keeps it clear of its neighbours'.
    """

    side: int = 1
    position: float = 0.5
    option: int = 0
    tight_loops: bool = False


@dataclass(frozen=True)
class ShapedPath:
    path: Path
    homotopy: Homotopy
    base_word: str
    extra_m: float
    variant: PathVariant


def path_of_length(
    start: Pose, goal: Pose, turn_radius_m: float, length_m: float, variant: PathVariant = PathVariant()
) -> ShapedPath:
    """A curvature-bounded path from start to goal of exactly length_m, or UncoveredLengthError."""
    return shape_from_words(_words_or_error(start, goal, turn_radius_m), goal, turn_radius_m, length_m, variant)


def _words_or_error(start: Pose, goal: Pose, turn_radius_m: float) -> list[DubinsPath]:
    words = dubins_word_paths(start, goal, turn_radius_m)
    if not words:
        raise PlannerError(
            f"no Dubins path could be computed from {start} to {goal} with a {turn_radius_m:g} m "
            "turn radius: the radius or the coordinates are out of the numerically usable range"
        )
    return words


def construction_options(
    words: list[DubinsPath], length_m: float, turn_radius_m: float
) -> list[tuple[DubinsPath, int]]:
    """Every (word, construction) pair that makes exactly length_m: first each word that can (shortest first)
    with its preferred construction (construction_for_extra), then the other constructions that also cover
    the extra length on each word. Option 1 is thus another word where there is one: another first turn."""
    preferred: list[tuple[DubinsPath, int]] = []
    alternatives: list[tuple[DubinsPath, int]] = []
    for word in words:
        extra = length_m - word.length_m
        code = int(construction_for_extra(extra, word.line_length_m, turn_radius_m))
        if code == HOMOTOPY_NONE:
            continue
        preferred.append((word, code))
        covers = {
            HOMOTOPY_LOOPS: extra >= TWO_PI * turn_radius_m,
            HOMOTOPY_LEGGED_BUMP: word.word in CSC_WORDS
            and word.line_length_m >= 4.0 * turn_radius_m
            and extra >= (TWO_PI - 4.0) * turn_radius_m,
        }
        alternatives.extend((word, other) for other, covered in covers.items() if covered and other != code)
    return preferred + alternatives


def shape_from_words(
    words: list[DubinsPath], goal: Pose, turn_radius_m: float, length_m: float, variant: PathVariant = PathVariant()
) -> ShapedPath:
    """path_of_length, given every Dubins word from the start to goal (shortest first). A variant whose option
    does not exist for this length raises UncoveredLengthError like an uncovered length (option 0 exists
    whenever the length can be flown at all)."""
    start = words[0].start
    options = construction_options(words, length_m, turn_radius_m)
    if variant.option < len(options):
        word, code = options[variant.option]
        shaped = _build(word, length_m - word.length_m, code, turn_radius_m, variant)
        verify_path(shaped.path, goal, turn_radius_m, length_m)
        return shaped
    if options:
        raise UncoveredLengthError(
            f"this length has {len(options)} construction option(s); option {variant.option} does not exist",
            length_m - words[0].length_m,
            (0.0, 0.0),
        )
    coverage = length_coverage(start, goal, turn_radius_m)
    extra = length_m - coverage.dubins_length_m
    if extra < 0:
        raise UncoveredLengthError(
            f"{length_m:.1f} m is shorter than the shortest Dubins path ({coverage.dubins_length_m:.1f} m)",
            extra,
            (-math.inf, 0.0),
        )
    band = coverage.gap_around(extra)
    raise UncoveredLengthError(
        f"no construction makes {length_m:.1f} m: the extra length {extra:.1f} m lies in the uncovered band "
        f"({band[0]:.1f} m, {band[1]:.1f} m) over the shortest Dubins path ({coverage.word}, "
        f"{coverage.dubins_length_m:.1f} m)",
        extra,
        band,
    )


def _build(word: DubinsPath, extra_m: float, code: int, turn_radius_m: float, variant: PathVariant) -> ShapedPath:
    first, middle, last = word.segments()
    side = 1.0 if variant.side >= 0 else -1.0
    line_m = word.line_length_m
    if extra_m <= 1e-9 and code == HOMOTOPY_BUMP:
        return ShapedPath(word.to_path().without_empty_segments(), "dubins", word.word, 0.0, variant)
    if code == HOMOTOPY_BUMP:
        stretched = _bump(line_m, extra_m, turn_radius_m, side)
    elif code == HOMOTOPY_LOOPS:
        loops = _loops(extra_m, turn_radius_m, side, variant.tight_loops)
        if word.word in CSC_WORDS:
            before = line_m * variant.position
            stretched = (Segment.line(before), loops, Segment.line(line_m - before))
        else:
            # CCC words have no straight segment: loop at the start pose, before the first arc.
            return _finish(word, (loops, first, middle, last), HOMOTOPY_NAMES[code], extra_m, variant)
    elif code == HOMOTOPY_LEGGED_BUMP:
        stretched = _legged_bump(line_m, extra_m, turn_radius_m, side, variant.position)
    else:
        raise PlannerError(f"internal: unknown construction {code}")
    return _finish(word, (first, *stretched, last), HOMOTOPY_NAMES[code], extra_m, variant)


def _finish(
    word: DubinsPath, segments: tuple[Segment, ...], homotopy: Homotopy, extra_m: float, variant: PathVariant
) -> ShapedPath:
    path = Path(word.start, tuple(segments)).without_empty_segments()
    return ShapedPath(path, homotopy, word.word, float(extra_m), variant)


def _bump(line_m: float, extra_m: float, turn_radius_m: float, side: float) -> tuple[Segment, ...]:
    theta_max = math.pi / 2.0 if line_m >= 4.0 * turn_radius_m else math.asin(line_m / (4.0 * turn_radius_m))
    target = 1.0 + extra_m / line_m

    def excess(theta: float) -> float:
        return theta / math.sin(theta) - target

    if excess(theta_max) <= 0.0:
        theta = theta_max  # at the very end of the range; the length check below guards rounding
    else:
        theta = brentq(excess, 1e-12, theta_max, xtol=1e-15, rtol=1e-15, maxiter=200)
    curvature = 4.0 * math.sin(theta) / line_m
    curvature = min(curvature, 1.0 / turn_radius_m)
    quarter = theta / curvature
    return (
        Segment(side * curvature, quarter),
        Segment(-side * curvature, 2.0 * quarter),
        Segment(side * curvature, quarter),
    )


def _loops(extra_m: float, turn_radius_m: float, side: float, tight: bool = False) -> Segment:
    if tight:
        turns = max(1, math.floor(extra_m / (TWO_PI * turn_radius_m) + 1e-12))
    else:
        turns = max(1, math.ceil(extra_m / (2.0 * TWO_PI * turn_radius_m) - 1e-12))
    radius = extra_m / (TWO_PI * turns)
    radius = min(max(radius, turn_radius_m), 2.0 * turn_radius_m)
    return Segment(side / radius, extra_m)


def _legged_bump(
    line_m: float, extra_m: float, turn_radius_m: float, side: float, position: float
) -> tuple[Segment, ...]:
    radius = turn_radius_m
    leg = max(0.0, (extra_m - (TWO_PI - 4.0) * radius) / 2.0)
    spare = max(0.0, line_m - 4.0 * radius)
    before = spare * min(max(position, 0.0), 1.0)
    return (
        Segment.line(before),
        Segment.arc(radius, side * math.pi / 2.0),
        Segment.line(leg),
        Segment.arc(radius, -side * math.pi),
        Segment.line(leg),
        Segment.arc(radius, side * math.pi / 2.0),
        Segment.line(spare - before),
    )


def verify_path(path: Path, goal: Pose, turn_radius_m: float, length_m: float) -> None:
    """Raise PlannerError unless path ends at goal, has length_m and respects the turn radius."""
    if abs(path.length_m - length_m) > LENGTH_TOLERANCE_M:
        raise PlannerError(f"internal: built path is {path.length_m:.4f} m, wanted {length_m:.4f} m")
    if path.max_abs_curvature_per_m > (1.0 / turn_radius_m) * (1.0 + 1e-9):
        raise PlannerError("internal: built path turns tighter than the minimum turn radius")
    end = path.end
    if end.distance_to_m(goal) > END_POSITION_TOLERANCE_M:
        raise PlannerError(f"internal: built path ends {end.distance_to_m(goal):.4f} m from its goal")
    heading_error = abs(math.remainder(end.heading_rad - goal.heading_rad, TWO_PI))
    if heading_error > END_HEADING_TOLERANCE_RAD:
        raise PlannerError(f"internal: built path ends {heading_error:.2e} rad off the goal heading")
