"""Shortest Dubins paths (all six words), vectorised over many start/goal pairs at once.

Formulas follow Shkel & Lumelsky (2001) in the normalised frame (distances divided by the turn
radius, x axis along the start->goal line). Two classic numerical failures are handled on purpose:

* exactly tangent CSC paths give p^2 a hair below zero; it is clamped to 0 within a tolerance
  instead of declaring the word infeasible;
* a turn that should be 0 can come out of mod 2*pi as 2*pi - 1e-16, adding a spurious full
  circle; turns within a tolerance of 2*pi are folded to 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from planner.path import Path, Pose, Segment

TWO_PI = 2.0 * math.pi

# Word order used for every array axis of size 6 in this module.
WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
CSC_WORDS = frozenset({"LSL", "RSR", "LSR", "RSL"})

# Normalised (radius = 1) tolerances: p^2 > -_P_SQ_TOL counts as tangent; a turn this close to
# 2*pi counts as no turn. Both are far below a millimetre at any practical radius.
_P_SQ_TOL = 1e-9
_FULL_TURN_TOL = 1e-9
_ACOS_TOL = 1e-12


def _mod2pi(angle: np.ndarray) -> np.ndarray:
    # floor-based modulo: several times faster than np.mod on large float arrays.
    wrapped = angle - TWO_PI * np.floor(angle * (1.0 / TWO_PI))
    return np.where((wrapped > TWO_PI - _FULL_TURN_TOL) | (wrapped < 0.0), 0.0, wrapped)


@dataclass(frozen=True)
class DubinsWords:
    """All six Dubins words between broadcast start/goal arrays.

    lengths_m: (6, ...) total length per word, inf where the word does not exist.
    turns: (6, ..., 3) normalised segment parameters (t, p, q): first and last are turn angles in
    radians; the middle is the straight length / radius for CSC words or the middle turn angle for CCC.
    """

    lengths_m: np.ndarray
    params: np.ndarray
    turn_radius_m: float

    # numpy's stubs type a reduction along an axis as Any; it is an array (a numpy scalar, which acts as a 0-d
    # array, when the words were computed for scalars).
    @property
    def shortest_index(self) -> np.ndarray:
        return cast(np.ndarray, np.argmin(self.lengths_m, axis=0))

    @property
    def shortest_length_m(self) -> np.ndarray:
        return cast(np.ndarray, np.min(self.lengths_m, axis=0))

    @property
    def line_lengths_m(self) -> np.ndarray:
        """(6, ...) straight-segment length per word (0 for CCC words and missing words)."""
        lines = self.params[..., 1] * self.turn_radius_m
        lines = np.where(np.isfinite(self.lengths_m), lines, 0.0)
        lines[4:] = 0.0
        return lines


def dubins_words(
    start_east_m: npt.ArrayLike,
    start_north_m: npt.ArrayLike,
    start_heading_rad: npt.ArrayLike,
    goal_east_m: npt.ArrayLike,
    goal_north_m: npt.ArrayLike,
    goal_heading_rad: npt.ArrayLike,
    turn_radius_m: float,
) -> DubinsWords:
    """Every Dubins word between (broadcast) starts and goals. Headings are CCW from east, radians."""
    if not turn_radius_m > 0:
        raise ValueError(f"turn radius must be positive, got {turn_radius_m}")
    dx = np.asarray(goal_east_m, dtype=float) - np.asarray(start_east_m, dtype=float)
    dy = np.asarray(goal_north_m, dtype=float) - np.asarray(start_north_m, dtype=float)
    th0 = np.asarray(start_heading_rad, dtype=float)
    th1 = np.asarray(goal_heading_rad, dtype=float)
    dx, dy, th0, th1 = np.broadcast_arrays(dx, dy, th0, th1)

    distance = np.hypot(dx, dy)
    d = distance / turn_radius_m
    theta = np.arctan2(dy, dx)
    # sin/cos of alpha = th0 - theta and beta = th1 - theta by angle-difference identities, which
    # costs multiplications instead of four more transcendental calls on the large arrays.
    safe = np.where(distance > 0.0, distance, 1.0)
    cos_theta = np.where(distance > 0.0, dx / safe, 1.0)
    sin_theta = np.where(distance > 0.0, dy / safe, 0.0)
    s0, c0, s1, c1 = np.sin(th0), np.cos(th0), np.sin(th1), np.cos(th1)
    sa = s0 * cos_theta - c0 * sin_theta
    ca = c0 * cos_theta + s0 * sin_theta
    sb = s1 * cos_theta - c1 * sin_theta
    cb = c1 * cos_theta + s1 * sin_theta
    a = th0 - theta
    b = th1 - theta
    c_ab = ca * cb + sa * sb
    d_sq = d * d

    params = np.full((6,) + d.shape + (3,), np.nan)
    with np.errstate(invalid="ignore"):
        # Shared angles: RLR uses RSR's atan2 and LRL the negated LSL one.
        phi_lsl = np.arctan2(cb - ca, d + sa - sb)
        phi_rsr = np.arctan2(ca - cb, d - sa + sb)
        # LSL
        p_sq = 2.0 + d_sq - 2.0 * c_ab + 2.0 * d * (sa - sb)
        _store(params[0], p_sq > -_P_SQ_TOL, _mod2pi(phi_lsl - a), np.sqrt(np.maximum(p_sq, 0.0)), _mod2pi(b - phi_lsl))
        # RSR
        p_sq = 2.0 + d_sq - 2.0 * c_ab + 2.0 * d * (sb - sa)
        _store(params[1], p_sq > -_P_SQ_TOL, _mod2pi(a - phi_rsr), np.sqrt(np.maximum(p_sq, 0.0)), _mod2pi(phi_rsr - b))
        # LSR
        p_sq = -2.0 + d_sq + 2.0 * c_ab + 2.0 * d * (sa + sb)
        p = np.sqrt(np.maximum(p_sq, 0.0))
        tmp = np.arctan2(-ca - cb, d + sa + sb) + np.arctan2(2.0, p)
        _store(params[2], p_sq > -_P_SQ_TOL, _mod2pi(tmp - a), p, _mod2pi(tmp - b))
        # RSL
        p_sq = -2.0 + d_sq + 2.0 * c_ab - 2.0 * d * (sa + sb)
        p = np.sqrt(np.maximum(p_sq, 0.0))
        tmp = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
        _store(params[3], p_sq > -_P_SQ_TOL, _mod2pi(a - tmp), p, _mod2pi(b - tmp))
        # RLR
        cos_p = (6.0 - d_sq + 2.0 * c_ab + 2.0 * d * (sa - sb)) / 8.0
        ok = np.abs(cos_p) <= 1.0 + _ACOS_TOL
        p = _mod2pi(TWO_PI - np.arccos(np.clip(cos_p, -1.0, 1.0)))
        t = _mod2pi(a - phi_rsr + p / 2.0)
        _store(params[4], ok, t, p, _mod2pi(a - b - t + p))
        # LRL
        cos_p = (6.0 - d_sq + 2.0 * c_ab + 2.0 * d * (sb - sa)) / 8.0
        ok = np.abs(cos_p) <= 1.0 + _ACOS_TOL
        p = _mod2pi(TWO_PI - np.arccos(np.clip(cos_p, -1.0, 1.0)))
        t = _mod2pi(-a + phi_lsl + p / 2.0)
        _store(params[5], ok, t, p, _mod2pi(b - a - t + p))

    lengths = np.sum(params, axis=-1) * turn_radius_m
    lengths = np.where(np.isnan(lengths), np.inf, lengths)
    return DubinsWords(lengths, params, float(turn_radius_m))


def _store(out: np.ndarray, ok: np.ndarray, t: np.ndarray, p: np.ndarray, q: np.ndarray) -> None:
    out[..., 0] = np.where(ok, t, np.nan)
    out[..., 1] = np.where(ok, p, np.nan)
    out[..., 2] = np.where(ok, q, np.nan)


@dataclass(frozen=True)
class DubinsPath:
    """One Dubins word between two poses, as a path value."""

    word: str
    start: Pose
    turn_radius_m: float
    params: tuple[float, float, float]  # normalised (t, p, q), see DubinsWords

    @property
    def length_m(self) -> float:
        # Summed in the same order as DubinsWords.lengths_m (np.sum over the last axis), so the windows
        # and the path builder see bit-identical lengths at the edges of a construction's range.
        return sum(self.params) * self.turn_radius_m

    @property
    def line_length_m(self) -> float:
        return self.params[1] * self.turn_radius_m if self.word in CSC_WORDS else 0.0

    def segments(self) -> tuple[Segment, Segment, Segment]:
        first, middle, last = (
            self._segment(letter, value) for letter, value in zip(self.word, self.params, strict=True)
        )
        return first, middle, last

    def _segment(self, letter: str, value: float) -> Segment:
        if letter == "S":
            return Segment.line(value * self.turn_radius_m)
        return Segment.arc(self.turn_radius_m, value if letter == "L" else -value)

    def to_path(self) -> Path:
        return Path(self.start, self.segments())


def dubins_word_paths(start: Pose, goal: Pose, turn_radius_m: float) -> list[DubinsPath]:
    """Every existing word from start to goal, shortest first."""
    return dubins_word_paths_many([start], [goal], turn_radius_m)[0]


def dubins_word_paths_many(starts: list[Pose], goals: list[Pose], turn_radius_m: float) -> list[list[DubinsPath]]:
    """dubins_word_paths for many pairs with one vectorised computation."""
    words = dubins_words(
        [s.east_m for s in starts],
        [s.north_m for s in starts],
        [s.heading_rad for s in starts],
        [g.east_m for g in goals],
        [g.north_m for g in goals],
        [g.heading_rad for g in goals],
        turn_radius_m,
    )
    order = np.argsort(words.lengths_m, axis=0, kind="stable")
    finite = np.isfinite(words.lengths_m)
    params = words.params.tolist()
    radius = float(turn_radius_m)
    out = []
    for column, start in enumerate(starts):
        out.append(
            [
                DubinsPath(WORDS[index], start, radius, tuple(params[index][column]))
                for index in order[:, column].tolist()
                if finite[index, column]
            ]
        )
    return out


def shortest_dubins_path(start: Pose, goal: Pose, turn_radius_m: float) -> DubinsPath:
    return dubins_word_paths(start, goal, turn_radius_m)[0]
