"""`make fidelity`: the demo flown six ways, side by side in demo-out/fidelity.json.

examples/swarm10_maneuvering.json through tools/demo.py (simulator, service, live plan, upload over MAVLink),
on the kinematic model and on JSBSim (sim.jsbsim_dynamics), each in calm air and in a steady 10 m/s wind
(from the north), the windy runs once holding airspeeds and once holding the planned ground speeds
(tools/demo.py --ground-speed). The planner plans in calm air every time; in the wind it is flown open loop, as
`make demo` flies it (no auto-replan). `--closed-loop` adds windy runs again with the service's closed loop on
(tools/demo.py --auto-replan).

Per run: the planned recoveries and the captures, the error at the planned instant (median and worst), along and
across the mother's heading (median and worst in size), the capture time error against the planned instant (the
simulator's log), the plan's recovery order. Each run makes its own live plan from telemetry: `same_plan` says
whether its order and planned times (within 1 s) are those of the first run's.

The issue's target, checked and printed: on JSBSim in calm air every planned UAV is captured, the error at the
planned instant median <= 15 m and worst <= 40 m; with the closed loop, >= 90 % of the recoverable UAVs captured.
Exit code 0 when the targets of the runs made are met.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

from demo import CLOSED_LOOP_TARGET_RATE, ROOT, SCENARIO, DemoError, fmt, run

from sim.dynamics import DYNAMICS_JSBSIM, DYNAMICS_KINEMATIC

WIND_M_S = 10.0
WIND_FROM_DEG = 0.0
TARGET_MEDIAN_M = 15.0
TARGET_WORST_M = 40.0
SAME_PLAN_TOLERANCE_S = 1.0
# Every run asks for its plan at this simulated time: in calm air both models have flown the same straight lines
# until then, so they plan from the same states (in wind the telemetry, and so the plan, is the wind's).
PLAN_AT_SIM_S = 10.0


@dataclass(frozen=True)
class FidelityRun:
    """One way of flying the demo."""

    name: str
    dynamics: str
    wind_m_s: float | None
    auto_replan: bool = False
    ground_speed: bool = False  # every aircraft holds its planned ground speed (tools/demo.py --ground-speed)
    mothers_hold_airspeed: bool = False  # with ground_speed: the mothers hold their airspeed all the same


RUNS = (
    FidelityRun("kinematic, calm", DYNAMICS_KINEMATIC, None),
    FidelityRun("kinematic, 10 m/s", DYNAMICS_KINEMATIC, WIND_M_S),
    FidelityRun("jsbsim, calm", DYNAMICS_JSBSIM, None),
    FidelityRun("jsbsim, 10 m/s", DYNAMICS_JSBSIM, WIND_M_S),
    FidelityRun("kinematic, 10 m/s, ground speed", DYNAMICS_KINEMATIC, WIND_M_S, ground_speed=True),
    # JSBSim's C-130 cannot make good 150 m/s into 10 m/s of wind (152 m/s at most, sim.jsbsim_models): she holds
    # her airspeed, the UAVs their ground speed.
    FidelityRun(
        "jsbsim, 10 m/s, UAV ground speed", DYNAMICS_JSBSIM, WIND_M_S, ground_speed=True, mothers_hold_airspeed=True
    ),
)
CLOSED_LOOP_RUNS = (
    FidelityRun("kinematic, 10 m/s, auto-replan", DYNAMICS_KINEMATIC, WIND_M_S, auto_replan=True),
    FidelityRun("jsbsim, 10 m/s, auto-replan", DYNAMICS_JSBSIM, WIND_M_S, auto_replan=True),
    FidelityRun(
        "kinematic, 10 m/s, ground speed, auto-replan",
        DYNAMICS_KINEMATIC,
        WIND_M_S,
        auto_replan=True,
        ground_speed=True,
    ),
)


def _demo_args(flight: FidelityRun, scenario: str, out: FilePath) -> argparse.Namespace:
    """tools/demo.py's command line for this run."""
    return argparse.Namespace(
        scenario=scenario,
        speedup=None,
        lead_time_s=None,
        out=str(out),
        dynamics=flight.dynamics,
        wind_m_s=flight.wind_m_s,
        wind_from_deg=WIND_FROM_DEG if flight.wind_m_s is not None else None,
        auto_replan=flight.auto_replan,
        ground_speed=flight.ground_speed,
        mothers_hold_airspeed=flight.mothers_hold_airspeed,
        turn_radius_fraction=None,
        plan_at_sim_s=PLAN_AT_SIM_S,
        fidelity=False,
        faults=False,
    )


def _median_and_worst(values: list[float]) -> tuple[float | None, float | None]:
    """Median and worst of the sizes (absolute values), or None, None."""
    sizes = [abs(value) for value in values]
    if not sizes:
        return None, None
    return round(statistics.median(sizes), 2), round(max(sizes), 2)


def summarise(flight: FidelityRun, exit_code: int, report: dict[str, Any], plan: dict[str, Any]) -> dict[str, Any]:
    """One row of fidelity.json from the demo's report.json and plan.json."""
    uavs = report["uavs"]
    along = [u["along_track_error_m"] for u in uavs if u["along_track_error_m"] is not None]
    across = [u["cross_track_error_m"] for u in uavs if u["cross_track_error_m"] is not None]
    along_median, along_worst = _median_and_worst(along)
    across_median, across_worst = _median_and_worst(across)
    order = sorted((u for u in plan["uavs"] if u["recovered"]), key=lambda u: u["recovery_time_s"])
    row = {
        "name": flight.name,
        "dynamics": flight.dynamics,
        "wind": report["wind"],
        "auto_replan": flight.auto_replan,
        "speed_type": report["speed_type"],
        "mother_speed_type": report["mother_speed_type"],
        "speedup": report["speedup"],
        "demo_exit_code": exit_code,
        "planned": report["recovered_planned"],
        "captured": sum(1 for u in uavs if u["planned_recovered"] and u["sim_capture_distance_m"] is not None),
        "captured_heard_by_service": report["captured"],
        "error_at_planned_instant_median_m": report["error_at_planned_instant_median_m"],
        "error_at_planned_instant_worst_m": report["error_at_planned_instant_worst_m"],
        "along_track_error_median_m": along_median,
        "along_track_error_worst_m": along_worst,
        "cross_track_error_median_m": across_median,
        "cross_track_error_worst_m": across_worst,
        "capture_time_error_median_s": report["capture_time_error_median_s"],
        "capture_time_error_worst_s": report["capture_time_error_worst_s"],
        "plan_order": [u["id"] for u in order],
        "plan_times_s": [round(u["recovery_time_s"], 2) for u in order],
        "wall_time_s": report["wall_time_s"],
        "uavs": uavs,
    }
    if "closed_loop" in report:
        row["closed_loop"] = report["closed_loop"]
    return row


def _same_plan(row: dict[str, Any], first: dict[str, Any]) -> bool:
    return row["plan_order"] == first["plan_order"] and all(
        abs(a - b) <= SAME_PLAN_TOLERANCE_S for a, b in zip(row["plan_times_s"], first["plan_times_s"], strict=True)
    )


def targets(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The issue's targets for the runs made: what was asked, what was measured, met or not."""
    checks = []
    for row in rows:
        if row["dynamics"] == DYNAMICS_JSBSIM and row["wind"]["speed_m_s"] == 0 and not row["auto_replan"]:
            median, worst = row["error_at_planned_instant_median_m"], row["error_at_planned_instant_worst_m"]
            met = (
                row["captured"] == row["planned"]
                and median is not None
                and worst is not None
                and median <= TARGET_MEDIAN_M
                and worst <= TARGET_WORST_M
            )
            checks.append(
                {
                    "run": row["name"],
                    "target": f"every planned UAV captured; median <= {TARGET_MEDIAN_M:g} m, worst <= "
                    f"{TARGET_WORST_M:g} m at the planned instant",
                    "measured": f"{row['captured']}/{row['planned']} captured; median {fmt(median)} m, worst "
                    f"{fmt(worst)} m",
                    "met": met,
                }
            )
        if "closed_loop" in row:
            loop = row["closed_loop"]
            checks.append(
                {
                    "run": row["name"],
                    "target": f">= {CLOSED_LOOP_TARGET_RATE:.0%} of the recoverable UAVs captured",
                    "measured": f"{loop['captured']}/{loop['recoverable']} ({loop['capture_rate']:.0%})",
                    "met": loop["capture_rate"] >= CLOSED_LOOP_TARGET_RATE,
                }
            )
    return checks


def print_table(rows: list[dict[str, Any]]) -> None:
    print(
        f"{'run':<46} {'captured':>9} {'error median':>13} {'worst':>7} {'along med':>10} {'worst':>7}"
        f" {'across med':>11} {'worst':>7} {'t err med (s)':>14} {'worst':>7} {'same plan':>10}"
    )
    for row in rows:
        captured = f"{row['captured']}/{row['planned']}"
        if "closed_loop" in row:
            loop = row["closed_loop"]
            captured = f"{loop['captured']}/{loop['recoverable']}*"
        print(
            f"{row['name']:<46} {captured:>9} {fmt(row['error_at_planned_instant_median_m']):>13}"
            f" {fmt(row['error_at_planned_instant_worst_m']):>7} {fmt(row['along_track_error_median_m']):>10}"
            f" {fmt(row['along_track_error_worst_m']):>7} {fmt(row['cross_track_error_median_m']):>11}"
            f" {fmt(row['cross_track_error_worst_m']):>7} {fmt(row['capture_time_error_median_s'], 2):>14}"
            f" {fmt(row['capture_time_error_worst_s'], 2):>7} {'yes' if row['same_plan'] else 'no':>10}"
        )
    print(
        "(errors in m at the first plan's planned instant, from telemetry, along and across the mother's heading; "
        "t err: capture time less planned time, the simulator's log; *: closed loop, captured of the UAVs the plans "
        "in force recover)"
    )


def run_fidelity(scenario: str, out: FilePath, closed_loop: bool = False) -> int:
    """Fly the runs (the closed-loop ones too if asked), write <out>/fidelity.json, print the table and the
    targets; 0 when the targets of the runs made are met."""
    flights = RUNS + (CLOSED_LOOP_RUNS if closed_loop else ())
    rows: list[dict[str, Any]] = []
    failed: list[dict[str, str]] = []
    for flight in flights:
        run_out = out / "fidelity" / flight.name.replace(", ", "-").replace(" ", "").replace("/", "")
        print(f"\n=== {flight.name} ===", flush=True)
        try:
            exit_code = run(_demo_args(flight, scenario, run_out))
        except DemoError as error:
            # One run that could not fly (a wait timed out) is reported; the others still are.
            print(f"{flight.name}: the demo failed: {error}", file=sys.stderr)
            failed.append({"name": flight.name, "error": str(error)})
            continue
        report = json.loads((run_out / "report.json").read_text())
        plan = json.loads((run_out / "plan.json").read_text())
        rows.append(summarise(flight, exit_code, report, plan))
    for row in rows:
        row["same_plan"] = _same_plan(row, rows[0])
    checks = targets(rows)
    document = {
        "scenario": scenario,
        "wind_from_deg": WIND_FROM_DEG,
        "targets": checks,
        "runs": rows,
        "failed_runs": failed,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "fidelity.json").write_text(json.dumps(document, indent=2) + "\n")
    print()
    print_table(rows)
    for check in checks:
        print(f"{'met' if check['met'] else 'NOT met'}: {check['run']}: {check['target']} ({check['measured']})")
    for failure in failed:
        print(f"FAILED: {failure['name']}: {failure['error']}")
    print(f"wrote {out / 'fidelity.json'}")
    return 0 if not failed and all(check["met"] for check in checks) else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(SCENARIO), help="default: examples/swarm10_maneuvering.json")
    parser.add_argument("--out", default=None, help="where to write (default: demo-out/)")
    parser.add_argument(
        "--closed-loop", action="store_true", help="also the two windy runs with the service's auto-replan on"
    )
    args = parser.parse_args()
    out = FilePath(args.out) if args.out else ROOT / "demo-out"
    return run_fidelity(args.scenario, out, args.closed_loop)


if __name__ == "__main__":
    sys.exit(main())
