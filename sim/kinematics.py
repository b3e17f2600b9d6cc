"""A curvature-bounded unicycle at constant speed: the aircraft's only physics.

State is in the local plane: metres, heading in radians counter-clockwise from east (the planner's
convention; compass degrees appear only at the MAVLink boundary). The turn rate is limited to
speed / min_turn_radius, the vehicle's own limit (with a reference speed: the bank that turn needs at that speed,
see VehicleLimits). Each step integrates the commanded (clamped) turn
rate exactly over dt, so the vehicle moves along the arc it can really fly and tracking errors of the
guidance law remain visible.

Wind (sim.wind): the vehicle flies in the air mass. Its heading, speed and turn rate are air-relative (what it
commands and what its limits bound); the wind, taken constant over a step, adds its drift: ground velocity = air
velocity + wind. The state keeps the wind it last flew in, as an autopilot keeps its wind estimate, so that
telemetry can report course and ground speed and the guidance can crab (an ideal estimator). With no wind
(the default) every figure is exactly what it was before wind existed: the drift added is 0.0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from planner.problem import MAX_SPEED_M_S
from sim.wind import CALM, WindVelocity

# Below this turn rate a step is integrated as a straight line (avoids dividing by ~0).
_STRAIGHT_TURN_RATE_RAD_S = 1e-12
# The fastest speed a command may set: the planner's own airspeed bound (it refuses faster scenarios), so
# a hostile DO_CHANGE_SPEED or TRIM_ARSPD_CM cannot fling a vehicle into overflow.
MAX_COMMANDED_SPEED_M_S = MAX_SPEED_M_S


def commandable_speed(speed_m_s: float) -> bool:
    """Whether a commanded speed can be flown: finite, positive, at most MAX_COMMANDED_SPEED_M_S."""
    return math.isfinite(speed_m_s) and 0.0 < speed_m_s <= MAX_COMMANDED_SPEED_M_S


@dataclass(frozen=True, slots=True)
class VehicleLimits:
    """min_turn_radius_m is the tightest turn at reference_speed_m_s. Without a reference speed the radius holds
    at every speed (turn rate speed / radius). With one, the limit is the bank that turn needs, as an aircraft's
    is: a lateral acceleration of reference^2 / radius, so the turn rate is that over the speed and the radius
    grows with the square of the speed. Both are the same at the reference speed, bit for bit; they differ when
    the airspeed moves away from it, e.g. holding a ground speed in wind (sim.aircraft), where the vehicle flies
    slower through the air downwind, just where a ground circle needs its fastest turn."""

    min_turn_radius_m: float
    climb_rate_m_s: float = 5.0
    reference_speed_m_s: float | None = None

    def max_turn_rate_rad_s(self, speed_m_s: float) -> float:
        reference = self.reference_speed_m_s
        if reference is None or speed_m_s <= 0:
            return speed_m_s / self.min_turn_radius_m
        return (reference / self.min_turn_radius_m) * (reference / speed_m_s)


@dataclass(frozen=True, slots=True)
class KinematicState:
    east_m: float
    north_m: float
    heading_rad: float  # air-relative: where the nose points
    speed_m_s: float  # airspeed
    up_m: float = 0.0
    turn_rate_rad_s: float = 0.0
    climb_rate_m_s: float = 0.0
    # The wind the vehicle flew in during its last step (sim.wind), m/s; 0 in calm air.
    wind_east_m_s: float = 0.0
    wind_north_m_s: float = 0.0

    @property
    def ground_east_m_s(self) -> float:
        return self.speed_m_s * math.cos(self.heading_rad) + self.wind_east_m_s

    @property
    def ground_north_m_s(self) -> float:
        return self.speed_m_s * math.sin(self.heading_rad) + self.wind_north_m_s

    @property
    def in_calm_air(self) -> bool:
        return self.wind_east_m_s == 0 and self.wind_north_m_s == 0

    @property
    def ground_speed_m_s(self) -> float:
        if self.in_calm_air:
            return self.speed_m_s
        return math.hypot(self.ground_east_m_s, self.ground_north_m_s)

    @property
    def course_rad(self) -> float:
        """The direction of motion over the ground (counter-clockwise from east); the heading when not moving."""
        if self.in_calm_air:
            return self.heading_rad
        return math.atan2(self.ground_north_m_s, self.ground_east_m_s)


def _wind_across_and_along(state: KinematicState, course_rad: float) -> tuple[float, float]:
    """The state's wind, across (positive to the left of) and along a ground course."""
    cos_course, sin_course = math.cos(course_rad), math.sin(course_rad)
    across = -state.wind_east_m_s * sin_course + state.wind_north_m_s * cos_course
    along = state.wind_east_m_s * cos_course + state.wind_north_m_s * sin_course
    return across, along


def heading_for_course(state: KinematicState, course_rad: float) -> float:
    """The heading that makes good this ground course in the state's wind: the course less the crab angle
    asin(crosswind / airspeed). A crosswind at or above the airspeed cannot be crabbed out: the vehicle then heads
    straight across it (the best it can do). In calm air, the course itself."""
    across, _along = _wind_across_and_along(state, course_rad)
    ratio = min(max(across / state.speed_m_s, -1.0), 1.0) if state.speed_m_s > 0 else 0.0
    return course_rad - math.asin(ratio)


def air_speed_along_course_m_s(state: KinematicState, course_rad: float) -> float:
    """The airspeed's component along this ground course when the vehicle holds it crabbed: sqrt(airspeed^2 -
    crosswind^2) (0 when the crosswind reaches the airspeed). In calm air, the airspeed."""
    across, _along = _wind_across_and_along(state, course_rad)
    return math.sqrt(max(state.speed_m_s * state.speed_m_s - across * across, 0.0))


def ground_speed_on_course_m_s(state: KinematicState, course_rad: float) -> float:
    """How fast the vehicle moves along this ground course when it holds it (crabbed) in the state's wind: the
    airspeed along it plus the wind along it, at least 0. In calm air, the airspeed."""
    _across, along = _wind_across_and_along(state, course_rad)
    return max(air_speed_along_course_m_s(state, course_rad) + along, 0.0)


def airspeed_for_ground_speed_m_s(state: KinematicState, ground_speed_m_s: float) -> float:
    """The airspeed that makes good this ground speed along the state's course in its wind: |Vg - wind| for the
    ground velocity Vg of that speed on the course (an ideal wind estimate). In calm air, the ground speed."""
    if state.in_calm_air:
        return ground_speed_m_s
    course = state.course_rad
    return math.hypot(
        ground_speed_m_s * math.cos(course) - state.wind_east_m_s,
        ground_speed_m_s * math.sin(course) - state.wind_north_m_s,
    )


def step(
    state: KinematicState,
    commanded_turn_rate_rad_s: float,
    commanded_up_m: float,
    limits: VehicleLimits,
    dt_s: float,
    wind: WindVelocity = CALM,
) -> KinematicState:
    """The state after dt_s with the commanded turn rate, clamped to the vehicle's limit, in this wind (constant
    over the step): the air-relative arc, plus the wind's drift."""
    max_rate = limits.max_turn_rate_rad_s(state.speed_m_s)
    turn_rate = min(max(commanded_turn_rate_rad_s, -max_rate), max_rate)
    speed = state.speed_m_s
    heading = state.heading_rad
    if abs(turn_rate) <= _STRAIGHT_TURN_RATE_RAD_S:
        east = state.east_m + speed * dt_s * math.cos(heading)
        north = state.north_m + speed * dt_s * math.sin(heading)
        new_heading = heading
    else:
        new_heading = heading + turn_rate * dt_s
        radius = speed / turn_rate
        east = state.east_m + radius * (math.sin(new_heading) - math.sin(heading))
        north = state.north_m - radius * (math.cos(new_heading) - math.cos(heading))
    climb_step = min(max(commanded_up_m - state.up_m, -limits.climb_rate_m_s * dt_s), limits.climb_rate_m_s * dt_s)
    return KinematicState(
        east + wind.east_m_s * dt_s,
        north + wind.north_m_s * dt_s,
        math.remainder(new_heading, 2.0 * math.pi),
        speed,
        state.up_m + climb_step,
        turn_rate,
        climb_step / dt_s,
        wind.east_m_s,
        wind.north_m_s,
    )


def with_speed(state: KinematicState, speed_m_s: float) -> KinematicState:
    return KinematicState(
        state.east_m,
        state.north_m,
        state.heading_rad,
        speed_m_s,
        state.up_m,
        state.turn_rate_rad_s,
        state.climb_rate_m_s,
        state.wind_east_m_s,
        state.wind_north_m_s,
    )


def with_wind(state: KinematicState, wind: WindVelocity) -> KinematicState:
    """The same state, carrying this wind (what the vehicle's wind estimate says now)."""
    return KinematicState(
        state.east_m,
        state.north_m,
        state.heading_rad,
        state.speed_m_s,
        state.up_m,
        state.turn_rate_rad_s,
        state.climb_rate_m_s,
        wind.east_m_s,
        wind.north_m_s,
    )
