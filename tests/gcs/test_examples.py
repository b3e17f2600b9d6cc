"""The bundled examples: they load through the schema, match the paper's tables, and plan as intended."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.convert import path_from_model
from gcs.scenario_io import load_problem
from gcs.schemas import PlanModel, PoseModel

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"
PAPER_TABLES = REPO / "tests" / "reference" / "paper_tables.json"  # the paper's tables
SWARM_FILES = sorted(EXAMPLES.glob("swarm*.json"))


def test_all_six_swarm_examples_are_there():
    assert [f.name for f in SWARM_FILES] == sorted(
        f"swarm{n}_{route}.json" for n in (10, 20, 30) for route in ("straight", "maneuvering")
    )


@pytest.mark.parametrize("file", SWARM_FILES, ids=[f.stem for f in SWARM_FILES])
def test_example_loads_and_converts(file):
    scenario, problem = load_problem(file)
    size = int(file.stem.removeprefix("swarm").split("_")[0])
    assert len(problem.uavs) == size and problem.uav_ids == tuple(range(1, size + 1))
    assert scenario.name == file.stem
    assert "converted" in scenario.description and "ours" in scenario.description
    route = problem.mother_route
    samples = route.sample_every(scenario.recovery.sample_spacing_m)
    assert len(samples.arc_length_m) >= 3000
    assert min((s.radius_m for s in route.segments if not s.is_line), default=math.inf) >= 5000.0
    # Mostly within or near the paper's 200 km x 200 km area.
    inside = (samples.east_m > -20e3) & (samples.east_m < 220e3) & (samples.north_m > -20e3)
    if "maneuvering" in file.stem:
        inside &= samples.north_m < 220e3
        assert any(not s.is_line for s in route.segments)
        assert inside.all()
    else:
        assert len(route.segments) == 1 and route.segments[0].is_line
        assert inside.mean() > 0.6


@pytest.mark.parametrize("file", SWARM_FILES, ids=[f.stem for f in SWARM_FILES])
def test_example_uavs_are_the_paper_table4_rows(file):
    rows = json.loads(PAPER_TABLES.read_text())["table4_swarm"]
    _, problem = load_problem(file)
    for uav, row in zip(problem.uavs, rows, strict=False):
        assert uav.uav_id == row["id"]
        assert uav.pose.east_m == pytest.approx(row["x_km"] * 1000.0, abs=1e-6)
        assert uav.pose.north_m == pytest.approx(row["y_km"] * 1000.0, abs=1e-6)
        # The planner's heading is CCW from east, like the paper's: the compass round trip is lossless.
        gap = (uav.pose.heading_rad - math.radians(row["heading_deg_ccw_from_east"])) % (2 * math.pi)
        assert min(gap, 2 * math.pi - gap) < 1e-9


def _check(*extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(REPO / "tools" / "make_examples.py"), "--check", *extra],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )


def test_generator_output_is_committed_and_deterministic():
    result = _check()
    assert result.returncode == 0, result.stderr
    # --check says what it compared and the verdict, one line per file and a summary.
    for file in [*SWARM_FILES, EXAMPLES / "table1_cases.json", EXAMPLES / "two_mothers_60.json"]:
        assert f"up to date: {file}" in result.stdout
    assert "all 8 files match" in result.stdout


def test_check_names_a_stale_or_missing_file_and_fails(tmp_path):
    for file in EXAMPLES.glob("*.json"):
        (tmp_path / file.name).write_text(file.read_text())
    edited = tmp_path / "swarm10_straight.json"
    edited.write_text(edited.read_text().replace('"system_id": 250', '"system_id": 200'))
    (tmp_path / "table1_cases.json").unlink()
    result = _check("--out", str(tmp_path))
    assert result.returncode == 1
    assert f"out of date: {edited}" in result.stdout and f"missing: {tmp_path / 'table1_cases.json'}" in result.stdout
    assert f"up to date: {tmp_path / 'swarm30_maneuvering.json'}" in result.stdout
    assert "2 of 8 files differ" in result.stderr


@pytest.mark.parametrize("file", SWARM_FILES, ids=[f.stem for f in SWARM_FILES])
def test_examples_name_the_mother_as_the_simulator_and_the_service_do(file):
    from gcs.core.config import Settings
    from sim.config import DEFAULT_MOTHER_SYSTEM_ID

    scenario, _ = load_problem(file)
    assert scenario.mother.system_id == DEFAULT_MOTHER_SYSTEM_ID == Settings.model_fields["mother_system_id"].default


def test_table1_cases():
    data = json.loads((EXAMPLES / "table1_cases.json").read_text())
    start = PoseModel.model_validate(data["start"])
    assert (start.east_m, start.north_m, start.heading_deg) == (-25000.0, 0.0, 315.0)  # 135 deg CCW
    assert [case["index"] for case in data["cases"]] == list("abcdefgh")
    for case in data["cases"]:
        goal = PoseModel.model_validate(case["goal"])
        assert goal.heading_deg == pytest.approx((90.0 - case["paper_ccw_heading_deg"]) % 360.0)
        assert goal.east_m in (12500.0, 25000.0) and goal.north_m == 0.0
        assert case["paper_table2"]["homotopy2_min_extra_length_m"] == 12560.0
        assert case["command"].startswith("recovery path --start -25000 0 315 --goal ")


def _plan(file: Path, tmp_path: Path) -> PlanModel:
    out = tmp_path / f"{file.stem}.plan.json"
    result = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "plan", str(file), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=REPO,
    )
    assert result.returncode == 0, result.stderr
    return PlanModel.model_validate_json(out.read_text())


@pytest.mark.slow
@pytest.mark.parametrize("file", SWARM_FILES, ids=[f.stem for f in SWARM_FILES])
def test_recovery_plan_on_example(file, tmp_path):
    plan = _plan(file, tmp_path)
    size = int(file.stem.removeprefix("swarm").split("_")[0])
    without_window = sum(not uav.windows_s for uav in plan.uavs)
    if "maneuvering" in file.stem:
        # The paper's Figure 11: the manoeuvring mother recovers every UAV.
        assert plan.recovered == size and without_window == 0
    else:
        # The paper's Figure 11: 4 of the first 10 UAVs have no window (10 of 30 with 30 UAVs).
        if size in (10, 30):
            assert without_window == {10: 4, 30: 10}[size]
        assert 0 < plan.recovered <= size - without_window
    assert plan.solver.status in ("optimal", "feasible")
    assert plan.min_separation_m is None or plan.min_separation_m >= plan.recovery.safe_separation_m
    route = path_from_model(plan.mother.route)
    for uav in plan.uavs:
        if not uav.recovered:
            assert uav.reason
            continue
        assert uav.path.length_m == pytest.approx(plan.uav.speed_m_s * uav.recovery_time_s, abs=1e-3)
        mother = route.sample(np.array([plan.mother.speed_m_s * uav.recovery_time_s]))
        assert (
            math.hypot(mother.east_m[0] - uav.recovery_pose.east_m, mother.north_m[0] - uav.recovery_pose.north_m)
            < 1e-3
        )
