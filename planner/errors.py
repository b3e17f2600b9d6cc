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


class FleetExactLimitError(PlannerError, ValueError):
    """The swarm is too large for the exact solver of several mothers, whose work grows as (M+1)^N."""

    def __init__(self, uav_count: int, mother_count: int, max_uavs: int):
        super().__init__(
            f"the exact solver for {mother_count} mothers is limited to {max_uavs} UAVs and this swarm has "
            f"{uav_count}: it tries every way of giving each UAV to a mother or to none ((M+1)^N = "
            f"{float(mother_count + 1) ** uav_count:.3g} of them). Use method 'auto' (local search with a proven "
            "bound), or fewer UAVs."
        )
        self.uav_count = uav_count
        self.mother_count = mother_count
        self.max_uavs = max_uavs
