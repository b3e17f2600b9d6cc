"""Effect of wind on the rendezvous: a calm-air plan flown in calm air, and in a steady 10 m/s wind from several
directions (and with gusts), by the kinematic simulator.

Plans the scenario (default examples/swarm10_maneuvering.json) as `recovery plan` does, encodes each recovered
UAV's path as the service uploads it (gcs.services.missions, profile `arc`), installs the missions in the
simulator's UAVs at the epoch (in process: no MAVLink, no service, so no closed loop: what the open-loop plan
does in wind), flies flat out and reports, per wind: the captures, and per UAV the error at the planned instant
(the UAV's position against its planned meeting point, along and across the mother's heading there, as
gcs.services.execution defines it) and the capture's time error (the capture against the planned time). The
peer beside each windy run is the calm one, same plan, same code. The planner ignores wind (as the paper does).

Usage: .venv/bin/python bench/bench_wind.py [--scenario FILE] [--wind-m-s 10] [--from-deg 0 90 180 270]
[--gusts moderate] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path as FilePath
from typing import Any

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.plan_scenario import plan_scenario  # noqa: E402
from gcs.scenario_io import load_scenario as load_plan_scenario  # noqa: E402
from gcs.schemas import PlanModel  # noqa: E402
from gcs.services.missions import MissionSettings, build_mission  # noqa: E402
from sim import mission_items as mi  # noqa: E402
from sim.config import SimConfig  # noqa: E402
from sim.kinematics import step  # noqa: E402
from sim.scenario import SimScenario, load_scenario  # noqa: E402
from sim.simulator import Simulator  # noqa: E402
from sim.wind import NO_WIND, DrydenGusts, WindField, WindVelocity  # noqa: E402

SCENARIO = ROOT / "examples" / "swarm10_maneuvering.json"
FLIGHT_MARGIN_S = 60.0


@dataclass(frozen=True)
class UavOutcome:
    uav_id: int
    planned_time_s: float
    captured: bool
    capture_time_error_s: float | None
    error_m: float | None
    along_m: float | None
    across_m: float | None


@dataclass(frozen=True)
class WindRun:
    wind: WindField
    outcomes: tuple[UavOutcome, ...]
    wall_s: float

    @property
    def captured(self) -> int:
        return sum(outcome.captured for outcome in self.outcomes)


def sim_items(items: tuple[Any, ...]) -> tuple[mi.MissionItem, ...]:
    """The links' encoded items as the simulator stores an accepted upload (item 0 current, as ground stations)."""
    return tuple(
        mi.MissionItem(
            seq,
            item.frame,
            item.command,
            1 if seq == 0 else 0,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            item.x,
            item.y,
            item.z,
        )
        for seq, item in enumerate(items)
    )


def install(simulator: Simulator, uav_id: int, items: tuple[mi.MissionItem, ...]) -> None:
    """Install the mission as an accepted upload, flown from the leg after its start waypoint: installed at the
    epoch, the UAV is at that waypoint already (up to the degE7 rounding, possibly a centimetre behind it, and
    flying to it would turn it about), as the simulator flies the mothers' routes from their first leg."""
    navigator = simulator.aircraft[uav_id].navigator
    navigator.replace_mission(items)
    start = next(index for index, item in enumerate(items) if item.command == mi.NAV_WAYPOINT)
    for item in items[:start]:
        if item.command == mi.DO_CHANGE_SPEED:
            simulator.aircraft[uav_id].set_speed(item.param2)
    navigator.set_current(start + 1)


def fly(plan: PlanModel, scenario: SimScenario, wind: WindField) -> WindRun:
    """Fly the plan's missions from the epoch (sim time 0) in this wind; the outcome of each planned UAV."""
    started = time.perf_counter()
    planned = {uav.id: uav for uav in plan.uavs if uav.recovered and uav.recovery_time_s is not None}
    config = SimConfig(replace(scenario, wind=wind), link_urls=("udpin:127.0.0.1:0",), speedup=0.0)
    simulator = Simulator(config)
    try:
        for uav_id in planned:
            install(simulator, uav_id, sim_items(build_mission(plan, uav_id, MissionSettings()).items))
        # Each UAV's position at its planned instant, interpolated between the steps around it; and its last
        # airborne state, with its time.
        at_instant: dict[int, tuple[float, float]] = {}
        previous = {uav_id: (0.0, simulator.aircraft[uav_id].state) for uav_id in planned}
        end_s = max(uav.recovery_time_s or 0.0 for uav in planned.values()) + FLIGHT_MARGIN_S
        while simulator.time_s < end_s:
            start_s = simulator.time_s
            simulator.step()
            for uav_id, entry in planned.items():
                state = simulator.aircraft[uav_id].state
                due_s = entry.recovery_time_s or 0.0
                if uav_id not in at_instant and start_s <= due_s <= simulator.time_s:
                    before_s, before = previous[uav_id]
                    aircraft = simulator.aircraft[uav_id]
                    if aircraft.captured:
                        # Caught a moment early (the mother closes to the capture radius, about 2 s before the
                        # planned instant): carried on from its last airborne state at its turn rate, in its wind
                        # (on a 2 km arc a straight extrapolation would be 9 m off across after 2 s).
                        drift = WindVelocity(before.wind_east_m_s, before.wind_north_m_s)
                        carried = step(
                            before, before.turn_rate_rad_s, before.up_m, aircraft.limits, due_s - before_s, drift
                        )
                        at_instant[uav_id] = (carried.east_m, carried.north_m)
                    else:
                        fraction = (due_s - start_s) / (simulator.time_s - start_s)
                        at_instant[uav_id] = (
                            before.east_m + fraction * (state.east_m - before.east_m),
                            before.north_m + fraction * (state.north_m - before.north_m),
                        )
                if not simulator.aircraft[uav_id].captured:
                    previous[uav_id] = (simulator.time_s, state)
        captures = {event.uav_id: event for event in simulator.recovery.events if event.kind == "capture"}
    finally:
        simulator.close()
    outcomes = []
    for uav_id, entry in sorted(planned.items()):
        capture = captures.get(uav_id)
        pose = entry.recovery_pose
        error = along = across = None
        if uav_id in at_instant and pose is not None:
            d_east, d_north = at_instant[uav_id][0] - pose.east_m, at_instant[uav_id][1] - pose.north_m
            heading = math.radians(pose.heading_deg)  # compass: along = (sin, cos), right = (cos, -sin)
            along = d_east * math.sin(heading) + d_north * math.cos(heading)
            across = d_east * math.cos(heading) - d_north * math.sin(heading)
            error = math.hypot(d_east, d_north)
        planned_time_s = entry.recovery_time_s or 0.0
        time_error = capture.time_s - planned_time_s if capture is not None else None
        outcomes.append(UavOutcome(uav_id, planned_time_s, capture is not None, time_error, error, along, across))
    return WindRun(wind, tuple(outcomes), time.perf_counter() - started)


def summary(run: WindRun) -> dict[str, Any]:
    def figures(name: str, values: list[float | None], signed: bool) -> dict[str, float | None]:
        """The median (of the signed values, or of the magnitudes) and the worst (largest magnitude, signed)."""
        present = [value for value in values if value is not None]
        if not present:
            return {f"{name}_median": None, f"{name}_worst": None}
        median = statistics.median(present if signed else [abs(value) for value in present])
        return {f"{name}_median": median, f"{name}_worst": max(present, key=abs)}

    outcomes = run.outcomes
    return {
        "wind": run.wind.describe(),
        "captured": run.captured,
        "planned": len(outcomes),
        **figures("error_at_planned_instant_m", [o.error_m for o in outcomes], signed=False),
        **figures("along_track_error_m", [o.along_m for o in outcomes], signed=True),
        **figures("cross_track_error_m", [o.across_m for o in outcomes], signed=True),
        **figures("capture_time_error_s", [o.capture_time_error_s for o in outcomes], signed=True),
        "wall_s": run.wall_s,
        "uavs": [o.__dict__ for o in outcomes],
    }


def fmt(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=FilePath, default=SCENARIO)
    parser.add_argument("--wind-m-s", type=float, default=10.0)
    parser.add_argument("--from-deg", type=float, nargs="*", default=[0.0, 90.0, 180.0, 270.0])
    parser.add_argument("--gusts", choices=("light", "moderate", "severe"), help="also fly the first wind with gusts")
    parser.add_argument("--json", type=FilePath, help="write the figures here")
    args = parser.parse_args()

    started = time.perf_counter()
    plan = plan_scenario(load_plan_scenario(args.scenario), str(args.scenario))
    print(f"plan: {plan.recovered}/{plan.uav_count} recovered, planned in {time.perf_counter() - started:.1f} s")
    scenario = load_scenario(args.scenario)
    winds = [NO_WIND] + [WindField(args.wind_m_s, from_deg) for from_deg in args.from_deg]
    if args.gusts and args.from_deg:
        winds.append(WindField(args.wind_m_s, args.from_deg[0], DrydenGusts.of_intensity(args.gusts, seed=1)))
    results = []
    print("open loop: the calm-air plan's missions, flown as uploaded; medians and (signed) worst over the UAVs")
    print(
        f"{'wind':<46} {'captured':>9} {'error at planned instant':>25} {'along track':>19} {'capture time error':>21}"
    )
    print(f"{'':<57} {'median':>12} {'worst':>12} {'median':>9} {'worst':>9} {'median':>10} {'worst':>10}")
    for wind in winds:
        result = summary(fly(plan, scenario, wind))
        results.append(result)
        print(
            f"{result['wind']:<46} {result['captured']:>4}/{result['planned']:<4}"
            f" {fmt(result['error_at_planned_instant_m_median']):>10} m"
            f" {fmt(result['error_at_planned_instant_m_worst']):>10} m"
            f" {fmt(result['along_track_error_m_median']):>7} m {fmt(result['along_track_error_m_worst']):>7} m"
            f" {fmt(result['capture_time_error_s_median']):>8} s {fmt(result['capture_time_error_s_worst']):>8} s"
            f"   ({result['wall_s']:.1f} s wall)",
            flush=True,
        )
    if args.json is not None:
        args.json.write_text(json.dumps({"scenario": str(args.scenario), "runs": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
