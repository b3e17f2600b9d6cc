"""The execution report that keeps tracks and paths between looks (the watcher's ExecutionCache) equals the
straightforward one that converts every track afresh at every look (tests/gcs/execution_reference.py, the
previous implementation), look after look through a generated flight: random plans of gcs.synthetic swarms for
one and two mothers, flown with random offsets, lateness, missed captures, modes and stale links, watched from
before the epoch to after the last recovery, with a replan's lineage of two plans.

Tolerances: both compute the same numbers from the same samples in the same order, so every figure must agree
to 1e-9 (m, s) and every state, status and flag exactly."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gcs.api.models import PlanRecord, UavExecution
from gcs.convert import system_id_of
from gcs.services.execution import ExecutionCache, LineageExecution, lineage_execution
from gcs.services.monitor import MonitorThresholds
from tests.gcs import execution_reference
from tests.gcs.flight_tracks import FlightNoise, GeneratedFlight, plan_record, swarm_scenario
from tests.gcs.service_helpers import view

THRESHOLDS = MonitorThresholds()
# Wide enough that some UAVs are on track, some deviating, some off plan.
NOISE = FlightNoise(cross_track_m=120.0, late_s=6.0, missed_fraction=0.25)
FLOAT_FIELDS = [name for name, field in UavExecution.model_fields.items() if "float" in str(field.annotation)]


def _vehicles(record: PlanRecord, rng: np.random.Generator) -> dict:
    """Live states: most UAVs in AUTO and heard, some in LOITER, some stale, some not heard at all."""
    vehicles = {}
    for entry in record.plan.uavs:
        draw = rng.uniform()
        if draw < 0.1:
            continue
        mode = "LOITER" if draw < 0.2 else "AUTO"
        vehicles[system_id_of(entry)] = dataclasses.replace(view(system_id_of(entry)), mode=mode, stale=draw > 0.9)
    return vehicles


def _replan_of(record: PlanRecord, after_s: float) -> PlanRecord:
    """A second plan of the lineage: made after_s after the first's epoch, for the first half of its UAVs (the
    others stay with the first plan)."""
    assert record.epoch_utc_s is not None
    half = record.plan.uavs[: len(record.plan.uavs) // 2]
    plan = record.plan.model_copy(update={"uavs": half})
    return record.model_copy(
        update={"id": "replan", "epoch_utc_s": record.epoch_utc_s + after_s, "lead_time_s": 30.0, "plan": plan}
    )


def _assert_same(fast: LineageExecution, reference: execution_reference.LineageExecution, when: str) -> None:
    assert (fast.plan_id, fast.epoch_utc_s) == (reference.plan_id, reference.epoch_utc_s), when
    assert fast.vehicle_time_s == pytest.approx(reference.vehicle_time_s, abs=1e-9), when
    assert fast.mother == reference.mother and fast.mothers == reference.mothers, when
    assert [(plan_id, uav.id) for plan_id, uav in fast.uavs] == [(plan_id, uav.id) for plan_id, uav in reference.uavs]
    for (_, got), (_, expected) in zip(fast.uavs, reference.uavs, strict=True):
        got_values, expected_values = got.model_dump(), expected.model_dump()
        for name in FLOAT_FIELDS:
            assert got_values.pop(name) == pytest.approx(expected_values.pop(name), abs=1e-9), (when, got.id, name)
        assert got_values == expected_values, (when, got.id)


@pytest.mark.timeout(120)
@pytest.mark.parametrize(("uav_count", "mother_count", "seed"), [(10, 1, 3), (14, 2, 5)])
def test_the_kept_report_equals_the_reference_look_after_look(uav_count, mother_count, seed):
    record = plan_record(swarm_scenario(uav_count, mother_count, seed), lead_time_s=120.0)
    assert record.plan.recovered >= 3
    end_s = float(record.plan.completion_time_s) + 40.0
    flight = GeneratedFlight(record, end_s, rate_hz=2.0, seed=seed, noise=NOISE, service_mother_id=250)
    rng = np.random.default_rng(seed)
    vehicles = _vehicles(record, rng)
    replan = _replan_of(record, after_s=0.4 * end_s)
    cache = ExecutionCache(flight)
    # Looks at irregular steps, from before the epoch to after the last recovery; the replan joins half-way.
    now_s = -110.0
    states: set[str] = set()
    looks = 0
    while now_s < end_s:
        flight.advance_to(now_s)
        lineage = [replan, record] if now_s > 0.4 * end_s - 30.0 else [record]
        fast = lineage_execution(lineage, cache, 250, vehicles, THRESHOLDS)
        cache.end_look()
        reference = execution_reference.lineage_execution(lineage, flight, 250, vehicles, THRESHOLDS)
        _assert_same(fast, reference, f"{now_s:.1f} s")
        states |= {uav.state for _, uav in fast.uavs if uav.state is not None}
        looks += 1
        now_s += float(rng.uniform(0.5, 1.5)) * max(end_s / 25.0, 5.0)
    assert looks >= 20
    # The flight went through the monitor's states, so the comparison covered their computations.
    assert {"captured", "on_track"} <= states and states & {"deviating", "off_plan"}


@pytest.mark.timeout(60)
def test_a_report_without_a_cache_equals_the_reference():
    record = plan_record(swarm_scenario(6, 1, 1), lead_time_s=60.0)
    end_s = float(record.plan.completion_time_s)
    flight = GeneratedFlight(record, end_s + 20.0, rate_hz=1.0, seed=1, noise=NOISE)
    for now_s in (-30.0, 0.5 * end_s, end_s + 20.0):
        flight.advance_to(now_s)
        fast = lineage_execution([record], flight, 250, {}, THRESHOLDS)
        _assert_same(fast, execution_reference.lineage_execution([record], flight, 250, {}, THRESHOLDS), str(now_s))
