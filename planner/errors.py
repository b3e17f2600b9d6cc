"""Typed planner errors. Each carries a message a user can act on."""

from __future__ import annotations


class PlannerError(Exception):
    """Base class of every error the planner raises on purpose."""


class ProblemError(PlannerError, ValueError):
    """The problem is malformed. `field` names the offending input, e.g. 'uavs[3].uav_id'."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


class UncoveredLengthError(PlannerError, ValueError):
    """No construction can produce a path of the requested length between these two poses.

    `uncovered_band_m` is the (lo, hi) band of extra lengths around the request that no construction
    covers (hi may be math.inf only in theory; in practice it is finite).
    """

    def __init__(self, message: str, requested_extra_m: float, uncovered_band_m: tuple[float, float]):
        super().__init__(message)
        self.requested_extra_m = requested_extra_m
        self.uncovered_band_m = uncovered_band_m
