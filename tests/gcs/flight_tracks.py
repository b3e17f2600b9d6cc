"""A generated flight of a plan, for the execution report's tests and bench/bench_execution.py.

A plan (gcs.synthetic swarms, or examples/two_mothers_60.json) is flown on paper: each mother on her planned
route (straight back along her start heading before the epoch), each planned UAV straight into its path's start
before the epoch, then along its path at the plan's speed, shifted sideways and in time by a random offset per
UAV, until its capture report 2 s (plus noise) before its planned time; some captures are left out (the UAV flies
on straight: missed). A UAV not planned loiters on a circle of its turn radius. Samples come at `rate_hz` of
vehicle time, as the simulator's GLOBAL_POSITION_INT does (5 Hz), and the source answers as the link's
TrackRecorder does: the samples up to the vehicles' clock now, which the test or bench moves on (`advance_to`).
"""

from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

from gcs.api.models import PlanRecord
from gcs.convert import (
    fleet_plan_to_model,
    path_from_model,
    plan_to_model,
    scenario_to_fleet_problem,
    scenario_to_problem,
    segment_to_model,
    system_id_of,
)
from gcs.scenario_io import parse_scenario
from gcs.schemas import ScenarioModel
from gcs.services.fleet_link import CaptureReport, TrackSample
from gcs.services.live_problem import frame_of
from gcs.synthetic import SyntheticSwarm, synthetic_scenario
from planner.fleet_solve import plan_fleet
from planner.path import Path
from planner.route import route_ahead
from planner.solve import plan_recovery

ROOT = FilePath(__file__).resolve().parents[2]
EPOCH_UTC_S = 1_700_000_000.0
MOTHER_SYSTEM_IDS = (250, 251, 252)


def swarm_scenario(uav_count: int, mother_count: int, seed: int = 0, route_factor: float = 1.6) -> ScenarioModel:
    """gcs.synthetic's swarm; with two or more mothers, mother k flies the corridor from k/M of the way along the
    part the UAVs are beside (as tools/make_examples.py makes examples/two_mothers_60.json). route_factor: see
    SyntheticSwarm (above 60 UAVs the default route leaves the local plane's 500 km)."""
    swarm = SyntheticSwarm(uav_count, seed, route_factor=route_factor)
    scenario = synthetic_scenario(swarm)
    document = scenario.model_dump(mode="json", exclude={"events"})
    document["uavs"] = [{**uav, "system_id": uav["id"]} for uav in document["uavs"]]
    if mother_count == 1:
        return parse_scenario(document)
    assert scenario.mother is not None
    route = path_from_model(scenario.mother.route)
    routes = [route_ahead(route, swarm.scattered_fraction * route.length_m * k / mother_count) for k in range(1, 3)]
    document.pop("mother")
    document["mothers"] = [
        {
            "system_id": MOTHER_SYSTEM_IDS[k],
            "speed_m_s": swarm.mother_speed_m_s,
            "route": {
                "start": document_pose(path),
                "segments": [segment_to_model(s).model_dump(mode="json", exclude_none=True) for s in path.segments],
            },
        }
        for k, path in enumerate([route, *routes][:mother_count])
    ]
    return parse_scenario(document)


def document_pose(path: Path) -> dict[str, float]:
    return {
        "east_m": path.start.east_m,
        "north_m": path.start.north_m,
        "heading_deg": (90.0 - math.degrees(path.start.heading_rad)) % 360.0,
    }


def example_scenario(name: str) -> ScenarioModel:
    return parse_scenario(json.loads((ROOT / "examples" / name).read_text()))


def plan_record(scenario: ScenarioModel, lead_time_s: float, plan_id: str = "generated") -> PlanRecord:
    """The scenario planned as a live plan whose epoch is EPOCH_UTC_S."""
    if scenario.mothers is None:
        plan = plan_to_model(plan_recovery(scenario_to_problem(scenario)), scenario)
    else:
        plan = fleet_plan_to_model(plan_fleet(scenario_to_fleet_problem(scenario)), scenario)
    return PlanRecord(
        id=plan_id,
        source="live",
        created_utc_s=EPOCH_UTC_S - lead_time_s,
        epoch_utc_s=EPOCH_UTC_S,
        lead_time_s=lead_time_s,
        scenario=scenario,
        plan=plan,
    )


@dataclass(frozen=True)
class FlightNoise:
    """How the UAVs fly their plan: each UAV's sideways offset (m) and lateness (s) are drawn normal with these
    deviations; `missed_fraction` of the captures never come; the capture reports come `capture_early_s` before
    the planned time, give or take `capture_jitter_s`."""

    cross_track_m: float = 60.0
    late_s: float = 3.0
    missed_fraction: float = 0.1
    capture_early_s: float = 2.0
    capture_jitter_s: float = 0.5


class GeneratedFlight:
    """A TrackSource (gcs.services.execution) over a plan flown on paper up to `end_s` after the epoch; it
    answers up to its clock now (advance_to), as the recorder would have heard it by then."""

    def __init__(
        self,
        record: PlanRecord,
        end_s: float,
        rate_hz: float = 5.0,
        seed: int = 0,
        noise: FlightNoise | None = None,
        service_mother_id: int = 250,
    ):
        assert record.epoch_utc_s is not None
        noise = noise or FlightNoise()
        rng = np.random.default_rng(seed)
        plan = record.plan
        self._epoch = record.epoch_utc_s
        frame = frame_of(plan.origin)
        lead_s = record.lead_time_s or 0.0
        times_s = np.arange(-lead_s, end_s + 1e-9, 1.0 / rate_hz)
        self._tracks: dict[int, list[TrackSample]] = {}
        self._times: dict[int, list[float]] = {}
        self._captures: list[CaptureReport] = []

        def keep(system_id: int, t: np.ndarray, east: np.ndarray, north: np.ndarray, heading_rad: np.ndarray, speed):
            lat, lon, _ = frame.to_geodetic(east, north)
            compass = (90.0 - np.degrees(heading_rad)) % 360.0
            samples = [
                TrackSample(float(self._epoch + ti), float(la), float(lo), float(h), float(speed))
                for ti, la, lo, h in zip(t, np.atleast_1d(lat), np.atleast_1d(lon), compass, strict=True)
            ]
            self._tracks[system_id] = samples
            self._times[system_id] = [s.utc_s for s in samples]

        def flown(path: Path, speed_m_s: float, t: np.ndarray):
            """Along the path from the epoch, straight on its start heading before it, straight on after it."""
            s = speed_m_s * t
            at = path.sample(s)
            east, north, heading = at.east_m.copy(), at.north_m.copy(), at.heading_rad.copy()
            before, after = s < 0, s > path.length_m
            start, end = path.start, path.end
            east[before] = start.east_m + s[before] * math.cos(start.heading_rad)
            north[before] = start.north_m + s[before] * math.sin(start.heading_rad)
            beyond = s[after] - path.length_m
            east[after] = end.east_m + beyond * math.cos(end.heading_rad)
            north[after] = end.north_m + beyond * math.sin(end.heading_rad)
            heading[after] = end.heading_rad
            return east, north, heading

        mothers = (
            [(m.system_id, path_from_model(m.route), m.speed_m_s) for m in plan.mothers]
            if plan.mothers is not None
            else [
                (
                    (plan.mother.system_id if plan.mother else None) or service_mother_id,
                    path_from_model(plan.mother.route),  # type: ignore[union-attr]
                    plan.mother.speed_m_s,  # type: ignore[union-attr]
                )
            ]
        )
        for system_id, route, speed_m_s in mothers:
            east, north, heading = flown(route, speed_m_s, times_s)
            keep(system_id, times_s, east, north, heading, speed_m_s)
        speed = plan.uav.speed_m_s
        for entry in plan.uavs:
            sid = system_id_of(entry)
            cross_m = rng.normal(0.0, noise.cross_track_m)
            late_s = rng.normal(0.0, noise.late_s)
            if entry.path is None:
                # Not planned: it loiters, a left circle of the turn radius from its start pose.
                radius_m = plan.uav.turn_radius_m
                heading0 = math.radians(90.0 - entry.start.heading_deg)
                heading = heading0 + speed * times_s / radius_m
                east = entry.start.east_m + radius_m * (np.sin(heading) - math.sin(heading0))
                north = entry.start.north_m - radius_m * (np.cos(heading) - math.cos(heading0))
                keep(sid, times_s, east, north, heading, speed)
                continue
            path = path_from_model(entry.path)
            east, north, heading = flown(path, speed, times_s - late_s)
            # Sideways: to the right of the course, which is (sin, -cos) of a heading counter-clockwise from east.
            east, north = east + cross_m * np.sin(heading), north - cross_m * np.cos(heading)
            until = len(times_s)
            planned_s = entry.recovery_time_s
            if entry.recovered and planned_s is not None and rng.uniform() >= noise.missed_fraction:
                capture_s = planned_s - noise.capture_early_s + rng.uniform(-1.0, 1.0) * noise.capture_jitter_s
                if capture_s <= end_s:
                    self._captures.append(CaptureReport(sid, self._epoch + capture_s, f"captured by mother {sid}"))
                    until = int(np.searchsorted(times_s, capture_s, side="right"))
            keep(sid, times_s[:until], east[:until], north[:until], heading[:until], speed)
        self._captures.sort(key=lambda c: c.utc_s)
        self._now_utc_s = self._epoch + end_s

    def advance_to(self, now_s: float) -> None:
        """The vehicles' clock now, in s from the epoch: what is later is not heard yet."""
        self._now_utc_s = self._epoch + now_s

    def track(self, system_id: int, since_utc_s: float = -math.inf) -> list[TrackSample]:
        times = self._times.get(system_id, [])
        low = bisect.bisect_left(times, since_utc_s)
        high = bisect.bisect_right(times, self._now_utc_s)
        return self._tracks[system_id][low:high] if high > low else []

    def captures(self) -> list[CaptureReport]:
        return [c for c in self._captures if c.utc_s <= self._now_utc_s]

    def vehicle_now_utc_s(self, system_id: int) -> float | None:
        return self._now_utc_s if system_id in self._tracks else None
