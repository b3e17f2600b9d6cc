"""The execution monitor's look (gcs.services.execution.lineage_execution, what the watcher computes every 0.25 s
and the live stream shares) at 10, 60 and 200 UAVs, one and two mothers, against the previous implementation
in the same run (tests/gcs/execution_reference.py: every track converted afresh at every look).

Each case is a plan of a gcs.synthetic swarm (60 UAVs with two mothers: examples/two_mothers_60.json; 200 UAVs
on the 60-UAV swarm's 864 km route, which keeps them in the local plane's 500 km) with a
lead of LEAD_S, flown on paper by tests/gcs/flight_tracks.py (the mothers on their routes, the UAVs on their
paths with random offsets, captures before the planned times), telemetry at RATE_HZ of vehicle time as the
simulator sends it. The looks are taken AT_S after the epoch, each STEP_S of vehicle time after the one
before (the watcher's period at 10x), with every UAV heard in AUTO. Printed per case: the kept look (the
watcher's, with its ExecutionCache warm), the first look of a cache (after a start or a restart), the previous
implementation's look, and that the reports are the same.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path as FilePath

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.api.models import PlanRecord  # noqa: E402
from gcs.convert import system_id_of  # noqa: E402
from gcs.services.execution import ExecutionCache, LineageExecution, lineage_execution  # noqa: E402
from gcs.services.fleet_link import ROLE_UAV, VehicleView  # noqa: E402
from gcs.services.monitor import MonitorThresholds  # noqa: E402
from tests.gcs import execution_reference  # noqa: E402
from tests.gcs.flight_tracks import (  # noqa: E402
    GeneratedFlight,
    example_scenario,
    plan_record,
    swarm_scenario,
)

CASES = ((10, 1), (10, 2), (60, 1), (60, 2), (200, 1), (200, 2))
LEAD_S = 240.0
RATE_HZ = 5.0
AT_S = 1000.0
STEP_S = 2.5
LOOKS = 12
REFERENCE_LOOKS = 3
PERIOD_S = 0.25
THRESHOLDS = MonitorThresholds()


def case_record(uav_count: int, mother_count: int) -> PlanRecord:
    if (uav_count, mother_count) == (60, 2):
        return plan_record(example_scenario("two_mothers_60.json"), LEAD_S)
    # Above 60 UAVs the synthetic route would leave the local plane (500 km): the swarm is denser on the
    # 60-UAV swarm's route instead.
    route_factor = 1.6 * min(1.0, 60 / uav_count)
    return plan_record(swarm_scenario(uav_count, mother_count, route_factor=route_factor), LEAD_S)


def heard_in_auto(record: PlanRecord) -> dict[int, VehicleView]:
    def uav(system_id: int) -> VehicleView:
        return VehicleView(
            system_id=system_id,
            role=ROLE_UAV,
            mode="AUTO",
            armed=True,
            lat_deg=0.0,
            lon_deg=0.0,
            alt_m=100.0,
            heading_deg=0.0,
            ground_speed_m_s=100.0,
            pose_utc_s=None,
            age_s=0.1,
            received=1,
            lost=0,
            loss_fraction=0.0,
            mission_current_seq=None,
            mission_total_items=None,
        )

    return {system_id_of(entry): uav(system_id_of(entry)) for entry in record.plan.uavs}


def same_report(fast: LineageExecution, reference: execution_reference.LineageExecution) -> bool:
    """Every figure equal (the same numbers from the same samples: tests/gcs/test_execution_reference.py)."""
    return (fast.mother, fast.mothers) == (reference.mother, reference.mothers) and [
        uav.model_dump() for _, uav in fast.uavs
    ] == [uav.model_dump() for _, uav in reference.uavs]


def run_case(uav_count: int, mother_count: int, at_s: float) -> dict[str, float | int | bool]:
    record = case_record(uav_count, mother_count)
    steps = LOOKS + REFERENCE_LOOKS + 2
    flight = GeneratedFlight(record, at_s + steps * STEP_S, rate_hz=RATE_HZ, seed=0)
    vehicles = heard_in_auto(record)
    now_s = at_s
    flight.advance_to(now_s)
    started = time.perf_counter()
    cache = ExecutionCache(flight)
    lineage_execution([record], cache, 250, vehicles, THRESHOLDS)
    cache.end_look()
    first_s = time.perf_counter() - started
    kept_s = []
    for _ in range(LOOKS):
        now_s += STEP_S
        flight.advance_to(now_s)
        started = time.perf_counter()
        fast = lineage_execution([record], cache, 250, vehicles, THRESHOLDS)
        cache.end_look()
        kept_s.append(time.perf_counter() - started)
    reference_s = []
    same = True
    for _ in range(REFERENCE_LOOKS):
        now_s += STEP_S
        flight.advance_to(now_s)
        started = time.perf_counter()
        reference = execution_reference.lineage_execution([record], flight, 250, vehicles, THRESHOLDS)
        reference_s.append(time.perf_counter() - started)
        fast = lineage_execution([record], cache, 250, vehicles, THRESHOLDS)
        cache.end_look()
        same = same and same_report(fast, reference)
    samples = sum(len(flight.track(system_id_of(entry), -float("inf"))) for entry in record.plan.uavs)
    return {
        "samples": samples,
        "kept_s": statistics.median(kept_s),
        "kept_worst_s": max(kept_s),
        "first_s": first_s,
        "reference_s": statistics.median(reference_s),
        "same": same,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--at-s", type=float, default=AT_S, help="the look, in s after the epoch")
    args = parser.parse_args(argv)
    print(
        f"execution look {args.at_s:.0f} s after the epoch (lead {LEAD_S:.0f} s, telemetry {RATE_HZ:g} Hz, a look "
        f"every {STEP_S:g} s of vehicle time); the watcher's period is {PERIOD_S:g} s"
    )
    print(
        f"{'UAVs':>5} {'mothers':>7} {'samples':>9} {'kept look':>10} {'worst':>8} {'first look':>11} "
        f"{'previous':>9} {'ratio':>6}  same"
    )
    all_same = True
    for uav_count, mother_count in CASES:
        row = run_case(uav_count, mother_count, args.at_s)
        all_same = all_same and bool(row["same"])
        print(
            f"{uav_count:>5} {mother_count:>7} {row['samples']:>9} {1000 * row['kept_s']:>8.1f}ms "
            f"{1000 * row['kept_worst_s']:>6.1f}ms {1000 * row['first_s']:>9.1f}ms "
            f"{1000 * row['reference_s']:>7.1f}ms {row['reference_s'] / row['kept_s']:>5.0f}x  {row['same']}",
            flush=True,
        )
    return 0 if all_same else 1


if __name__ == "__main__":
    raise SystemExit(main())
