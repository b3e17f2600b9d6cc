"""Path-following guidance: the turn rate that brings the vehicle onto a line or a circle.

Both laws are vector fields: far from the path the desired course points at it, close to it the
course blends into the path's own direction over a convergence distance L (a couple of minimum turn
radii). The heading error is turned into a turn rate with gain 4v/L, which critically damps the
linearised cross-track dynamics (e'' + K e' + (vK/L) e = 0 with K = 4v/L). On a circle the turn
rate of the circle itself is fed forward, so a vehicle on the circle stays on it with no error.
The kinematics clamp the result to the vehicle's own turn-rate limit.

In wind (sim.wind) the path is the planned GROUND path: the vector field gives the desired course over the
ground, and the vehicle heads for it crabbed into the wind (sim.kinematics.heading_for_course), as an L1
controller does with its ground-speed vector. On a circle the feed-forward is the heading rate that holds the
ground circle in this wind: the course turns at Vg / R, and the heading with it at Vg^2 / (R Va), where Vg is
the ground speed along the circle and Va the airspeed component along it (d heading / d course = Vg / Va). That
rate varies round the circle (fastest downwind), while the vehicle's limit bounds the heading's (air-relative)
rate: a circle planned at the limit in calm air cannot be held downwind, at constant bank or at any bank within
the limit; the vehicle then drifts outside and the cross-track term brings it back upwind. That is what a real
aircraft does, so the model keeps it rather than hide it. In calm air every figure is exactly as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.kinematics import (
    KinematicState,
    VehicleLimits,
    air_speed_along_course_m_s,
    ground_speed_on_course_m_s,
    heading_for_course,
)


@dataclass(frozen=True, slots=True)
class GuidanceTuning:
    # Convergence distance L, in minimum turn radii of the vehicle.
    convergence_turn_radii: float = 1.0


def _convergence_m(limits: VehicleLimits, tuning: GuidanceTuning) -> float:
    return tuning.convergence_turn_radii * limits.min_turn_radius_m


def _turn_rate_for_course(state: KinematicState, desired_course_rad: float, convergence_m: float) -> float:
    """The turn rate towards the heading that makes good the desired ground course (crabbed into the wind)."""
    error = math.remainder(heading_for_course(state, desired_course_rad) - state.heading_rad, 2.0 * math.pi)
    return 4.0 * state.speed_m_s / convergence_m * error


def line_turn_rate(
    state: KinematicState,
    start_east_m: float,
    start_north_m: float,
    end_east_m: float,
    end_north_m: float,
    limits: VehicleLimits,
    tuning: GuidanceTuning,
) -> float:
    """Follow the infinite line through start -> end, in that direction."""
    convergence = _convergence_m(limits, tuning)
    course = math.atan2(end_north_m - start_north_m, end_east_m - start_east_m)
    # Signed cross-track error, positive when the vehicle is left of the line.
    left_m = -(state.east_m - start_east_m) * math.sin(course) + (state.north_m - start_north_m) * math.cos(course)
    return _turn_rate_for_course(state, course - math.atan(left_m / convergence), convergence)


def circle_turn_rate(
    state: KinematicState,
    centre_east_m: float,
    centre_north_m: float,
    radius_m: float,
    clockwise: bool,
    limits: VehicleLimits,
    tuning: GuidanceTuning,
) -> float:
    """Orbit the circle in the given direction."""
    convergence = _convergence_m(limits, tuning)
    direction = -1.0 if clockwise else 1.0
    bearing = math.atan2(state.north_m - centre_north_m, state.east_m - centre_east_m)
    outside_m = math.hypot(state.east_m - centre_east_m, state.north_m - centre_north_m) - radius_m
    course = bearing + direction * (0.5 * math.pi + math.atan(outside_m / convergence))
    # Feed the circle's own turn rate forward near the circle only; far away it would bias the approach.
    feed_forward_weight = max(0.0, 1.0 - abs(outside_m) / convergence)
    tangent_course = bearing + direction * 0.5 * math.pi
    ground_speed = ground_speed_on_course_m_s(state, tangent_course)
    air_along = air_speed_along_course_m_s(state, tangent_course)
    course_to_heading = ground_speed / air_along if air_along > 0 else 1.0
    feed_forward = direction * ground_speed / radius_m * course_to_heading * feed_forward_weight
    return feed_forward + _turn_rate_for_course(state, course, convergence)
