"""The mother's route predicted from her telemetry, for when her autopilot holds no usable mission.

Constant-turn extrapolation: her speed and turn rate fitted over the last fit_window_s of her track (a least-
squares line through her unwrapped course), flown on from her latest position for horizon_s. It is exact
while she holds a straight line or a steady turn, and wrong from her next change of turn on: a plan made on it
must be replanned as she flies (the description of such a plan says so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.angles import wrap_to_2pi
from planner.path import Path, Pose, Segment

DEFAULT_HORIZON_S = 900.0
DEFAULT_FIT_WINDOW_S = 30.0
# Below this turn rate she is flying straight: a line, not an arc of a radius beyond 1000 km at 150 m/s.
_STRAIGHT_TURN_RATE_RAD_S = 1.5e-4
_MIN_SAMPLES = 3


class RoutePredictionError(ValueError):
    """Too little track to fit a speed and a turn rate."""


@dataclass(frozen=True)
class PredictedRoute:
    path: Path  # planner convention: local metres, heading counter-clockwise from east
    start_utc_s: float  # vehicle time of the latest sample, where the path starts
    speed_m_s: float
    turn_rate_rad_s: float  # planner convention: positive turns left
    horizon_s: float


def predict_route(
    times_s: np.ndarray,
    east_m: np.ndarray,
    north_m: np.ndarray,
    horizon_s: float = DEFAULT_HORIZON_S,
    fit_window_s: float = DEFAULT_FIT_WINDOW_S,
) -> PredictedRoute:
    """Her route over horizon_s from the latest of her samples (vehicle times, local positions, oldest first)."""
    keep = times_s >= times_s[-1] - fit_window_s if len(times_s) else np.zeros(0, dtype=bool)
    t, e, n = times_s[keep], east_m[keep], north_m[keep]
    if len(t) < _MIN_SAMPLES or t[-1] - t[0] <= 0:
        raise RoutePredictionError(
            f"the mother's track holds {len(t)} samples over the last {fit_window_s:g} s: at least {_MIN_SAMPLES} "
            "spread in time are needed to predict her route"
        )
    d_t, d_e, d_n = np.diff(t), np.diff(e), np.diff(n)
    moving = d_t > 0
    d_t, d_e, d_n = d_t[moving], d_e[moving], d_n[moving]
    chord_m = np.hypot(d_e, d_n)
    speed_m_s = float(chord_m.sum() / d_t.sum())
    if speed_m_s <= 1.0:
        raise RoutePredictionError(f"the mother is not moving ({speed_m_s:.1f} m/s): no route to predict")
    # Chord headings stand at the chords' mid-times; their slope is the turn rate.
    headings = np.unwrap(np.arctan2(d_n, d_e))
    mid_t = (t[:-1] + t[1:])[moving] / 2.0
    if len(headings) >= 2 and mid_t[-1] > mid_t[0]:
        turn_rate, intercept = np.polyfit(mid_t - mid_t[-1], headings, 1)
    else:
        turn_rate, intercept = 0.0, float(headings[-1])
    turn_rate = float(turn_rate)
    straight = abs(turn_rate) < _STRAIGHT_TURN_RATE_RAD_S
    # Her heading at the latest sample: the fitted line carried on from the last chord's mid-time.
    heading_rad = float(intercept) + turn_rate * float(t[-1] - mid_t[-1])
    start = Pose(float(e[-1]), float(n[-1]), float(wrap_to_2pi(heading_rad)))
    length_m = speed_m_s * horizon_s
    if straight:
        segment = Segment.line(length_m)
    else:
        segment = Segment.arc(
            speed_m_s / abs(turn_rate), math.copysign(length_m * abs(turn_rate) / speed_m_s, turn_rate)
        )
    return PredictedRoute(
        path=Path(start, (segment,)),
        start_utc_s=float(t[-1]),
        speed_m_s=speed_m_s,
        turn_rate_rad_s=0.0 if straight else turn_rate,
        horizon_s=horizon_s,
    )
