"""Faults injected into a flying swarm at given simulated times: the scenario's `events` list, as values.

Five kinds (parsed and validated by sim.scenario, applied by sim.simulator at the first step that starts at or
after `at_s`; events with the same `at_s` in the order they are listed):
- UavLoiter: the UAV switches to LOITER (as a SET_MODE to LOITER would) for duration_s, then back to AUTO,
  restarting its current mission item from where it is (as ArduPilot does when AUTO is re-entered). If a ground
  station changed its mode meanwhile, the end of the fault leaves that mode alone.
- MotherReroute: the rest of the mother's route is replaced, from her pose at that instant, by these segments;
  her mission (what a ground station downloads) becomes the new route, and MISSION_CURRENT reports it. With
  several mothers, `system_id` names the one rerouted (default: the first).
- CaptureFailed: the next capture of that UAV after at_s fails (one failure per event): it is logged as a
  `capture_failed` event with the miss distance and a reason, and the UAV keeps flying its mission.
- UavJoin: new UAVs appear where given, send telemetry on the links with their own system ids, and take
  missions like the others.
- UavLinkLoss: the UAV's radio goes quiet for duration_s, both ways, on every link: it sends nothing and what is
  sent to it is lost, while it keeps flying its mission (as an autopilot out of range does, its failsafe not
  set). At the end it is heard again, where it has flown meanwhile.

Each applied fault is logged in the simulator's event log (sim.recovery), with its kind, time and UAV id (the
mother's system id for a reroute), so a test can compare when a fault was injected with when it was detected.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from planner.path import Segment

UAV_LOITER = "uav_loiter"
MOTHER_REROUTE = "mother_reroute"
CAPTURE_FAILED = "capture_failed"
UAV_JOIN = "uav_join"
UAV_LINK_LOSS = "uav_link_loss"
EVENT_KINDS = (UAV_LOITER, MOTHER_REROUTE, CAPTURE_FAILED, UAV_JOIN, UAV_LINK_LOSS)
# The event log's kind for the end of a uav_loiter fault (the UAV back in AUTO).
UAV_LOITER_END = "uav_loiter_end"
# The event log's kind for the end of a uav_link_loss fault (the UAV heard again).
UAV_LINK_LOSS_END = "uav_link_loss_end"


@dataclass(frozen=True, slots=True)
class UavStart:
    uav_id: int
    east_m: float
    north_m: float
    heading_deg: float


@dataclass(frozen=True, slots=True)
class UavLoiter:
    at_s: float
    uav_id: int
    duration_s: float
    field: str  # where it was given, e.g. "events[2]", for messages that name it

    @property
    def kind(self) -> str:
        return UAV_LOITER


@dataclass(frozen=True, slots=True)
class MotherReroute:
    at_s: float
    segments: tuple[Segment, ...]
    field: str
    system_id: int | None = None  # the mother rerouted; None: the first (the only one, with one mother)

    @property
    def kind(self) -> str:
        return MOTHER_REROUTE

    def mother_index(self, mother_system_ids: Sequence[int]) -> int:
        """Which of the mothers (their system ids, in order) this reroutes: the one named, else the first.
        ValueError if it names none of them (sim.config refuses such a scenario)."""
        return 0 if self.system_id is None else list(mother_system_ids).index(self.system_id)


@dataclass(frozen=True, slots=True)
class CaptureFailed:
    at_s: float
    uav_id: int
    field: str

    @property
    def kind(self) -> str:
        return CAPTURE_FAILED


@dataclass(frozen=True, slots=True)
class UavJoin:
    at_s: float
    uavs: tuple[UavStart, ...]
    field: str

    @property
    def kind(self) -> str:
        return UAV_JOIN


@dataclass(frozen=True, slots=True)
class UavLinkLoss:
    at_s: float
    uav_id: int
    duration_s: float
    field: str

    @property
    def kind(self) -> str:
        return UAV_LINK_LOSS


FaultEvent = UavLoiter | MotherReroute | CaptureFailed | UavJoin | UavLinkLoss
