"""Capture of UAVs by the mother aircraft, and the event log of captures and near misses.

A UAV is captured when, within one simulation step, its closest approach to the mother is within
the capture radius, its heading is within the heading tolerance of the mother's, and the mother is
free. Closest approach is computed on the straight relative motion during the step, so a fast pass
cannot jump over the capture zone between two steps. After a capture the mother is busy for the
service time. An encounter (the UAV inside the near-miss radius) that ends without a capture is a
near miss, logged at its closest approach with the reason it failed.

With several mothers each is free or busy on her own (her own service time), and each encounter is one UAV's
with one mother. A UAV whose mission names its mother (a DO_FOLLOW item, sim.mission_items.planned_mother_id) is
captured by her only: meeting another is no capture, and is logged as a near miss "planned for mother N". A UAV
whose mission names none may be captured by any (as with one mother).

Injected faults (sim.faults) are logged here too, as they happen. A capture that an injected capture_failed
makes fail is logged as `capture_failed` (with its miss distance, heading error and reason); the mother stays
free, and that UAV cannot be captured again until it has left the near-miss radius (the failed encounter is
over), nor is that encounter logged again as a near miss.

Headings are air-relative (sim.kinematics), so in wind the rule still compares where the noses point, not the
courses over the ground: the capture happens in the air mass, where the relative velocity of the two aircraft is
the difference of their air velocities. On one ground track in a crosswind they crab by different angles (10 m/s
across: 5.7 deg at 100 m/s, 3.8 deg at 150 m/s), far less than the tolerance.

Defaults: capture radius 100 m (1 s of the 50 m/s closing speed of the paper's 100 and 150 m/s),
heading tolerance 15 deg, near-miss radius 1000 m.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path as FilePath
from typing import Any

from sim.kinematics import KinematicState

DEFAULT_CAPTURE_RADIUS_M = 100.0
DEFAULT_HEADING_TOLERANCE_DEG = 15.0
DEFAULT_NEAR_MISS_RADIUS_M = 1000.0
# How often a captured UAV repeats its capture report, one with each of its next heartbeats: one lost
# STATUSTEXT must not make a ground station take a capture for a miss.
CAPTURE_REPORT_REPEATS = 5


def capture_report(mother_system_id: int, utc_s: float) -> str:
    """The STATUSTEXT a captured UAV sends, and repeats (CAPTURE_REPORT_REPEATS): who caught it and when, in vehicle
    UTC seconds, so that any copy gives the ground station the capture's own instant. At most 50 characters."""
    return f"Captured by mother {mother_system_id} at {utc_s:.3f}"


@dataclass(frozen=True, slots=True)
class CaptureRules:
    capture_radius_m: float = DEFAULT_CAPTURE_RADIUS_M
    heading_tolerance_deg: float = DEFAULT_HEADING_TOLERANCE_DEG
    near_miss_radius_m: float = DEFAULT_NEAR_MISS_RADIUS_M
    service_time_s: float = 60.0


@dataclass(frozen=True, slots=True)
class RecoveryEvent:
    # "capture", "near_miss", "capture_failed", or an injected fault: "uav_loiter", "uav_loiter_end",
    # "mother_reroute", "uav_join" (sim.faults).
    kind: str
    uav_id: int  # the mother's system id for a mother_reroute
    time_s: float
    miss_distance_m: float | None  # None for an injected fault that is no encounter
    heading_error_deg: float | None
    mother_busy: bool
    reason: str  # "" for a capture; otherwise why it was not one, or what the injected fault did
    # The mother's system id in an encounter (capture, near miss, capture failed); None for an injected fault, and
    # when `check` was given none.
    mother_id: int | None = None

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class _Approach:
    time_s: float
    distance_m: float
    heading_error_deg: float
    mother_busy: bool
    planned_mother_id: int | None  # when it names another mother than this encounter's: no capture


# An encounter: (UAV id, mother id).
_Pair = tuple[int, int | None]


def closest_approach(
    uav_before: KinematicState, uav_after: KinematicState, mother_before: KinematicState, mother_after: KinematicState
) -> tuple[float, float]:
    """(fraction of the step in [0, 1], distance) of the closest approach, relative motion taken straight."""
    rel0_e = uav_before.east_m - mother_before.east_m
    rel0_n = uav_before.north_m - mother_before.north_m
    d_e = (uav_after.east_m - mother_after.east_m) - rel0_e
    d_n = (uav_after.north_m - mother_after.north_m) - rel0_n
    span = d_e * d_e + d_n * d_n
    fraction = 0.0 if span <= 0 else min(max(-(rel0_e * d_e + rel0_n * d_n) / span, 0.0), 1.0)
    return fraction, math.hypot(rel0_e + fraction * d_e, rel0_n + fraction * d_n)


def heading_error_deg(uav: KinematicState, mother: KinematicState) -> float:
    return abs(math.degrees(math.remainder(uav.heading_rad - mother.heading_rad, 2.0 * math.pi)))


class RecoveryMonitor:
    """Decides captures step by step and keeps the event log (in memory, optionally mirrored to a file).

    `service_times_s` gives mothers (by system id) a service time of their own; the others have the rules'.
    """

    def __init__(
        self,
        rules: CaptureRules,
        log_path: str | FilePath | None = None,
        service_times_s: Mapping[int | None, float] | None = None,
    ):
        self.rules = rules
        self.log_path = FilePath(log_path) if log_path is not None else None
        self._service_times_s: dict[int | None, float] = dict(service_times_s or {})
        # Per mother: until when she is busy with the UAV she captured last.
        self._busy_until_s: dict[int | None, float] = {}
        self.events: list[RecoveryEvent] = []
        self._encounters: dict[_Pair, _Approach] = {}
        # Injected capture_failed faults armed, per UAV: how many of its next captures fail.
        self._failures_armed: dict[int, int] = {}
        # Encounters in which the capture failed: no capture until that encounter is over.
        self._failed_encounters: set[_Pair] = set()
        if self.log_path is not None:
            self._write(self.log_path)

    @property
    def mother_busy_until_s(self) -> float:
        """Until when the mother is busy (with several: the latest of them); -inf before any capture."""
        return max(self._busy_until_s.values(), default=-math.inf)

    def busy_until_s(self, mother_id: int | None = None) -> float:
        """Until when this mother is busy; -inf before her first capture."""
        return self._busy_until_s.get(mother_id, -math.inf)

    def check(
        self,
        uav_id: int,
        uav_before: KinematicState,
        uav_after: KinematicState,
        mother_before: KinematicState,
        mother_after: KinematicState,
        step_start_s: float,
        dt_s: float,
        mother_id: int | None = None,
        planned_mother_id: int | None = None,
    ) -> bool:
        """Record this step of one airborne UAV with one mother; True if she captures it now.

        mother_id is hers (None: the only mother); planned_mother_id the one the UAV's mission names (None: any).
        """
        pair = (uav_id, mother_id)
        fraction, distance_m = closest_approach(uav_before, uav_after, mother_before, mother_after)
        rules = self.rules
        if distance_m > rules.near_miss_radius_m:
            self._failed_encounters.discard(pair)
            encounter = self._encounters.pop(pair, None)
            if encounter is not None:
                self._log_near_miss(pair, encounter)
            return False
        if pair in self._failed_encounters:
            return False
        time_s = step_start_s + fraction * dt_s
        heading_error = heading_error_deg(uav_after, mother_after)
        busy = time_s < self.busy_until_s(mother_id)
        hers = planned_mother_id is None or planned_mother_id == mother_id
        in_reach = distance_m <= rules.capture_radius_m and heading_error <= rules.heading_tolerance_deg
        if in_reach and not busy and hers:
            self._encounters.pop(pair, None)
            if self._failures_armed.get(uav_id, 0) > 0:
                self._failures_armed[uav_id] -= 1
                self._failed_encounters.add(pair)
                reason = "injected fault (capture_failed): the capture mechanism missed; the UAV flies on"
                self._append(
                    RecoveryEvent("capture_failed", uav_id, time_s, distance_m, heading_error, False, reason, mother_id)
                )
                return False
            self._busy_until_s[mother_id] = time_s + self._service_time_s(mother_id)
            # Captured: its encounters with other mothers end here, unlogged (it is no longer flying).
            for other in [key for key in self._encounters if key[0] == uav_id]:
                del self._encounters[other]
            self._append(RecoveryEvent("capture", uav_id, time_s, distance_m, heading_error, False, "", mother_id))
            return True
        best = self._encounters.get(pair)
        if best is None or distance_m < best.distance_m:
            self._encounters[pair] = _Approach(
                time_s, distance_m, heading_error, busy, None if hers else planned_mother_id
            )
        return False

    def _service_time_s(self, mother_id: int | None) -> float:
        return self._service_times_s.get(mother_id, self.rules.service_time_s)

    def arm_capture_failure(self, uav_id: int) -> None:
        """Make the next capture of this UAV fail (one more, if some are armed already)."""
        self._failures_armed[uav_id] = self._failures_armed.get(uav_id, 0) + 1

    def log_fault(self, kind: str, uav_id: int, time_s: float, reason: str) -> None:
        """Record an injected fault as it happens (sim.faults)."""
        self._append(RecoveryEvent(kind, uav_id, time_s, None, None, False, reason))

    def _log_near_miss(self, pair: _Pair, approach: _Approach) -> None:
        uav_id, mother_id = pair
        reasons = []
        if approach.planned_mother_id is not None:
            reasons.append(f"planned for mother {approach.planned_mother_id}")
        if approach.distance_m > self.rules.capture_radius_m:
            reasons.append("outside capture radius")
        if approach.heading_error_deg > self.rules.heading_tolerance_deg:
            reasons.append("heading error too large")
        if approach.mother_busy:
            reasons.append("mother busy")
        self._append(
            RecoveryEvent(
                "near_miss",
                uav_id,
                approach.time_s,
                approach.distance_m,
                approach.heading_error_deg,
                approach.mother_busy,
                ", ".join(reasons),
                mother_id,
            )
        )

    def _append(self, event: RecoveryEvent) -> None:
        self.events.append(event)
        if self.log_path is not None:
            self._write(self.log_path)

    def _write(self, path: FilePath) -> None:
        # Rewritten whole after each event (there are few): the file is always a complete JSON document.
        document = {"rules": asdict(self.rules), "events": [event.to_json() for event in self.events]}
        temporary = path.with_suffix(path.suffix + ".tmp")
        temporary.write_text(json.dumps(document, indent=2))
        temporary.replace(path)


def load_event_log(path: str | FilePath) -> list[RecoveryEvent]:
    document = json.loads(FilePath(path).read_text())
    return [RecoveryEvent(**entry) for entry in document["events"]]
