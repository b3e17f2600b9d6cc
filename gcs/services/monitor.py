"""The execution monitor's rules: how far a UAV is from its planned path now, and what state that puts it in.

Pure functions over the plan and one telemetry fix, so that the rules are tested on closed-form geometry and
the execution report (gcs.services.execution) applies them to live telemetry.

- The along-track error is a time: the UAV's position projected on its planned path, against where the
  plan puts it now (arc length V * (now - epoch)), divided by V. Positive: ahead of its schedule.
- The cross-track error is the distance to the planned path at that projection. Positive: to the right.
- States, first match wins: `captured` (a capture report), `missed` (not captured missed_after_s after its
  planned time), `lost` (telemetry stale), `awaiting_epoch` (its latest fix is before the plan's epoch),
  `off_plan` (a mode other than AUTO, or beyond the off-plan thresholds), `deviating` (beyond the deviating
  thresholds), else `on_track`.
- Before the epoch a UAV is not on its path yet: the plan starts it at the path's start at the epoch, and until
  then it flies its track from before the plan (a lead of minutes: its own mission, turns included, or a
  loiter), in whatever mode it was in (uploaded without start, or its upload not reached yet), or in AUTO to
  its first item. Judged against the path there, a UAV coming in from the side of its start heading was
  off_plan for the whole lead (a false alarm). So before the epoch it is judged only on what can be judged:
  its capture and its link (`lost`); its mode and its path are judged from the epoch on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from planner.path import Path

MonitorState = Literal["awaiting_epoch", "on_track", "deviating", "off_plan", "lost", "captured", "missed"]
# The flight mode in which an autopilot flies its uploaded mission (ArduPilot, and the simulator).
MISSION_MODE = "AUTO"
# How far along the path, each way from where the plan puts the UAV now, its projection is looked for; and
# the spacing of that search (the projection is then refined between the two nearest samples).
_SEARCH_HALF_WIDTH_M = 5000.0
_SEARCH_SPACING_M = 10.0


@dataclass(frozen=True)
class MonitorThresholds:
    """When a UAV is `deviating` or `off_plan` (RECOVERY_MONITOR_* settings)."""

    deviating_time_s: float = 5.0
    deviating_cross_track_m: float = 100.0
    off_plan_time_s: float = 30.0
    off_plan_cross_track_m: float = 500.0
    # Not captured this long after its planned time: missed. Captures come about 2 s early (the capture
    # radius over the closing speed), so 15 s is a miss, not a late report.
    missed_after_s: float = 15.0
    # The mother this far across her planned route, or this far ahead or behind on it, has left it: the
    # meeting points are off by as much (half a UAV turn radius; a quarter of the default commit window).
    mother_off_route_m: float = 1000.0
    mother_off_schedule_s: float = 15.0

    def mother_on_route(self, deviation: PathDeviation) -> bool:
        return (
            abs(deviation.cross_track_m) <= self.mother_off_route_m
            and abs(deviation.along_track_time_s) <= self.mother_off_schedule_s
        )


@dataclass(frozen=True)
class PathDeviation:
    along_track_time_s: float  # positive: ahead of the plan
    cross_track_m: float  # positive: right of the planned path


def path_deviation(path: Path, speed_m_s: float, elapsed_s: float, east_m: float, north_m: float) -> PathDeviation:
    """The UAV at (east_m, north_m), elapsed_s after the epoch, against its planned path flown at speed_m_s.

    Before the epoch and after the path's end the plan holds the UAV at the path's start or end pose, so the
    along-track error keeps growing there, as it should for a UAV that is late or early."""
    planned_m = min(max(speed_m_s * elapsed_s, 0.0), path.length_m)
    low_m = max(planned_m - _SEARCH_HALF_WIDTH_M, 0.0)
    high_m = min(planned_m + _SEARCH_HALF_WIDTH_M, path.length_m)
    count = max(int(math.ceil((high_m - low_m) / _SEARCH_SPACING_M)), 1) + 1
    samples = path.sample(np.linspace(low_m, high_m, count))
    arc, east, north = samples.arc_length_m, samples.east_m, samples.north_m
    nearest = int(np.argmin(np.hypot(east - east_m, north - north_m)))
    projected_m = float(arc[nearest])
    # Refine on the chord to the next sample (or the previous one at the end): the point's projection on it.
    other = nearest + 1 if nearest + 1 < count else nearest - 1
    if other >= 0:
        chord_east, chord_north = east[other] - east[nearest], north[other] - north[nearest]
        span = chord_east * chord_east + chord_north * chord_north
        if span > 0:
            offset = (east_m - east[nearest]) * chord_east + (north_m - north[nearest]) * chord_north
            fraction = min(max(float(offset / span), 0.0), 1.0)
            projected_m += fraction * float(arc[other] - arc[nearest])
    at = path.sample(np.array([projected_m]))
    heading = float(at.heading_rad[0])  # planner convention: counter-clockwise from east
    d_east, d_north = east_m - float(at.east_m[0]), north_m - float(at.north_m[0])
    cross = d_east * math.sin(heading) - d_north * math.cos(heading)
    return PathDeviation(along_track_time_s=(projected_m - planned_m) / speed_m_s, cross_track_m=cross)


def monitor_state(
    *,
    captured: bool,
    missed: bool,
    stale: bool,
    mode: str | None,
    deviation: PathDeviation | None,
    thresholds: MonitorThresholds,
    before_epoch: bool = False,
) -> MonitorState:
    """The state of one planned UAV (module docstring); before_epoch: its latest fix is before the plan's epoch
    (then its mode and deviation are not judged)."""
    if captured:
        return "captured"
    if missed:
        return "missed"
    if stale:
        return "lost"
    if before_epoch:
        return "awaiting_epoch"
    if mode is not None and mode != MISSION_MODE:
        return "off_plan"
    if deviation is None:
        return "on_track"
    late_s, cross_m = abs(deviation.along_track_time_s), abs(deviation.cross_track_m)
    if late_s > thresholds.off_plan_time_s or cross_m > thresholds.off_plan_cross_track_m:
        return "off_plan"
    if late_s > thresholds.deviating_time_s or cross_m > thresholds.deviating_cross_track_m:
        return "deviating"
    return "on_track"
