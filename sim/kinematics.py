"""A curvature-bounded unicycle at constant speed: the aircraft's only physics.

State is in the local plane: metres, heading in radians counter-clockwise from east (the planner's
convention; compass degrees appear only at the MAVLink boundary). The turn rate is limited to
speed / min_turn_radius, the vehicle's own limit. Each step integrates the commanded (clamped) turn
rate exactly over dt, so the vehicle moves along the arc it can really fly and tracking errors of the
guidance law remain visible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from planner.problem import MAX_SPEED_M_S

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
    min_turn_radius_m: float
    climb_rate_m_s: float = 5.0

    def max_turn_rate_rad_s(self, speed_m_s: float) -> float:
        return speed_m_s / self.min_turn_radius_m


@dataclass(frozen=True, slots=True)
class KinematicState:
    east_m: float
    north_m: float
    heading_rad: float
    speed_m_s: float
    up_m: float = 0.0
    turn_rate_rad_s: float = 0.0
    climb_rate_m_s: float = 0.0


def step(
    state: KinematicState, commanded_turn_rate_rad_s: float, commanded_up_m: float, limits: VehicleLimits, dt_s: float
) -> KinematicState:
    """The state after dt_s with the commanded turn rate, clamped to the vehicle's limit."""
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
        east,
        north,
        math.remainder(new_heading, 2.0 * math.pi),
        speed,
        state.up_m + climb_step,
        turn_rate,
        climb_step / dt_s,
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
    )
