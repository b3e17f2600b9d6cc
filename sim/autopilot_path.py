"""The geometric path a mission leg asks for, in the local plane: what a flight-dynamics autopilot tracks.

The kinematic model flies the navigator's turn-rate command directly; an autopilot flying real dynamics
(sim.autopilot) needs the path itself, as ArduPlane's L1 controller takes prev_WP/next_WP or a loiter
centre and radius. Metres, east/north of the simulator's origin.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class LinePath:
    """The infinite line through start towards end, flown in that direction."""

    start_east_m: float
    start_north_m: float
    end_east_m: float
    end_north_m: float


@dataclass(frozen=True, slots=True)
class CirclePath:
    """The circle about centre, flown clockwise (seen from above) or counter-clockwise."""

    centre_east_m: float
    centre_north_m: float
    radius_m: float
    clockwise: bool


FlightPath = LinePath | CirclePath
