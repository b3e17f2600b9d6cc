"""The `recovery` command line: exit codes, JSON shapes, and answers checked against the paper."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.schemas import PathModel, PlanModel
from tests.gcs.conftest import hand_made_scenario_data

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
TABLE1 = json.loads((EXAMPLES / "table1_cases.json").read_text())
TWO_PI_R_M = 2 * math.pi * 2000.0


def _run(capsys, argv):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _case_argv(case) -> list[str]:
    return case["command"].split()[1:]  # drop the program name "recovery"


def _integrate_end(path: dict) -> tuple[float, float, float]:
    """End pose of a path JSON, integrated here from the segments (compass degrees in, out)."""
    east, north = path["start"]["east_m"], path["start"]["north_m"]
    heading = math.radians(90.0 - path["start"]["heading_deg"])  # CCW from east, for the formulas
    for segment in path["segments"]:
        length = segment["length_m"]
        if segment["kind"] == "line":
            east, north = east + length * math.cos(heading), north + length * math.sin(heading)
            continue
        curvature = (1.0 if segment["turn"] == "left" else -1.0) / segment["radius_m"]
        new_heading = heading + curvature * length
        east += (math.sin(new_heading) - math.sin(heading)) / curvature
        north -= (math.cos(new_heading) - math.cos(heading)) / curvature
        heading = new_heading
    return east, north, (90.0 - math.degrees(heading)) % 360.0


def _heading_gap_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


# ---------------------------------------------------------------- recovery path


@pytest.mark.parametrize("case", TABLE1["cases"], ids=[case["index"] for case in TABLE1["cases"]])
def test_path_coverage_matches_table2(capsys, case):
    code, out, _ = _run(capsys, _case_argv(case))
    assert code == 0
    result = json.loads(out)
    assert set(result) >= {"dubins_length_m", "word", "line_length_m", "coverage", "homotopy_coverage"}
    assert "path" not in result
    loops, bump = result["homotopy_coverage"]["2"], result["homotopy_coverage"]["1"]
    assert loops[0][0] == pytest.approx(TWO_PI_R_M, abs=1e-6) and loops[-1][1] is None
    paper_lo_m, paper_hi_m = case["paper_table2"]["homotopy1_extra_length_m"]
    assert bump[0][0] == paper_lo_m
    assert bump[-1][1] == pytest.approx(paper_hi_m, abs=100.0)
    # These cases have long straight segments: together the constructions cover every extra length.
    assert result["coverage"] == [[0.0, None]]


def test_path_case_a_specifically(capsys):
    """The brief's check: Table 1 (a), "2" from 2*pi*2000 m, "1" ends within 100 m of 19630 m."""
    argv = ["path", "--start", "-25000", "0", "315", "--goal", "12500", "0", "45", "--turn-radius-m", "2000"]
    code, out, _ = _run(capsys, argv)
    coverage = json.loads(out)["homotopy_coverage"]
    assert code == 0
    assert coverage["2"][0][0] == pytest.approx(2 * math.pi * 2000, abs=1e-6)
    assert abs(coverage["1"][0][1] - 19630.0) <= 100.0


@pytest.mark.parametrize("extra_m", [0.0, 5000.0, 15000.0, 40000.0])
def test_path_of_exact_length_ends_at_goal(capsys, extra_m):
    base = ["path", "--start", "-25000", "0", "315", "--goal", "12500", "0", "45", "--turn-radius-m", "2000"]
    _, out, _ = _run(capsys, base)
    length_m = json.loads(out)["dubins_length_m"] + extra_m
    code, out, err = _run(capsys, [*base, "--length-m", repr(length_m)])
    assert code == 0, err
    path = json.loads(out)["path"]
    PathModel.model_validate(path)
    assert sum(segment["length_m"] for segment in path["segments"]) == pytest.approx(length_m, abs=1e-3)
    assert path["length_m"] == pytest.approx(length_m, abs=1e-3)
    assert all(segment.get("radius_m") is None or segment["radius_m"] >= 2000.0 - 1e-6 for segment in path["segments"])
    east, north, heading = _integrate_end(path)
    assert math.hypot(east - 12500.0, north - 0.0) < 1e-3
    assert _heading_gap_deg(heading, 45.0) < 1e-6
    assert path["homotopy"] in {"dubins", "1", "2", "3"}


def test_path_in_the_coverage_gap_is_exit_2_naming_the_band(capsys):
    # 5 km straight between aligned poses: homotopy 1 adds at most ~400 m, homotopy 2 starts at 2*pi*R.
    base = ["path", "--start", "0", "0", "90", "--goal", "5000", "0", "90", "--turn-radius-m", "2000"]
    code, out, _ = _run(capsys, base)
    coverage = json.loads(out)["coverage"]
    assert code == 0 and len(coverage) == 2 and coverage[1] == [pytest.approx(TWO_PI_R_M), None]
    code, out, err = _run(capsys, [*base, "--length-m", "10000"])
    assert code == 2 and out == ""
    assert "uncovered band" in err and f"{coverage[0][1]:.1f} m" in err and f"{TWO_PI_R_M:.1f} m" in err


def test_path_shorter_than_dubins_is_exit_2(capsys):
    code, out, err = _run(
        capsys,
        [
            "path",
            "--start",
            "0",
            "0",
            "90",
            "--goal",
            "5000",
            "0",
            "90",
            "--turn-radius-m",
            "2000",
            "--length-m",
            "4000",
        ],
    )
    assert code == 2 and out == "" and "shorter than the shortest path" in err


@pytest.mark.parametrize("bad", [["--turn-radius-m", "0"], ["--turn-radius-m", "-5"], ["--turn-radius-m", "nan"]])
def test_path_bad_arguments_exit_2(capsys, bad):
    with pytest.raises(SystemExit) as caught:
        main(["path", "--start", "0", "0", "90", "--goal", "5000", "0", "90", *bad])
    assert caught.value.code == 2
    assert "--turn-radius-m" in capsys.readouterr().err


# ---------------------------------------------------------------- recovery plan


@pytest.fixture
def scenario_file(tmp_path) -> Path:
    file = tmp_path / "scenario.json"
    file.write_text(json.dumps(hand_made_scenario_data()))
    return file


def test_plan_writes_a_valid_plan_to_stdout(capsys, scenario_file):
    code, out, err = _run(capsys, ["plan", str(scenario_file)])
    assert code == 0, err
    plan = PlanModel.model_validate_json(out)
    assert plan.uav_count == 3 and plan.name == "hand-made"
    assert set(plan.sequence) <= {1, 2} and plan.recovered == len(plan.sequence) >= 1
    far_behind = next(uav for uav in plan.uavs if uav.id == 3)
    assert not far_behind.recovered and far_behind.reason and far_behind.windows_s == []
    for uav in plan.uavs:
        if uav.recovered:
            assert uav.path.length_m == pytest.approx(100.0 * uav.recovery_time_s, abs=1e-3)
            east, north, heading = _integrate_end(uav.path.model_dump())
            assert math.hypot(east - uav.recovery_pose.east_m, north - uav.recovery_pose.north_m) < 1e-3
            assert _heading_gap_deg(heading, uav.recovery_pose.heading_deg) < 1e-6
            assert any(a - 1e-9 <= uav.recovery_time_s <= b + 1e-9 for a, b in uav.windows_s)
    assert "recovered" in err  # the one-line summary goes to stderr, so stdout stays pure JSON


def test_plan_with_output_and_plots(capsys, scenario_file, tmp_path):
    import matplotlib.image

    out_file, plot_dir = tmp_path / "plan.json", tmp_path / "plots"
    code, out, err = _run(capsys, ["plan", str(scenario_file), "-o", str(out_file), "--plot", str(plot_dir)])
    assert code == 0, err
    assert out == ""
    PlanModel.model_validate_json(out_file.read_text())
    for name in ("paths.png", "timeline.png", "distance.png"):
        assert matplotlib.image.imread(plot_dir / name).ndim == 3


def test_plan_where_nobody_can_be_recovered(capsys, tmp_path):
    data = hand_made_scenario_data()
    data["uavs"] = [data["uavs"][2]]  # only the UAV far behind the mother
    file = tmp_path / "hopeless.json"
    file.write_text(json.dumps(data))
    code, out, err = _run(capsys, ["plan", str(file)])
    assert code == 0, err
    plan = PlanModel.model_validate_json(out)
    assert plan.recovered == 0 and plan.sequence == [] and plan.objective == 0.0
    assert plan.solver.status == "infeasible" and plan.uavs[0].reason


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d["uavs"].append(dict(d["uavs"][0])), "uavs[3].id"),
        (lambda d: d.update(uavs=[]), "uavs"),
        (lambda d: d["mother"].update(speed_m_s=0), "mother.speed_m_s"),
        (lambda d: d.update(color="red"), "color"),
    ],
)
def test_plan_bad_scenario_is_exit_2_naming_the_field(capsys, tmp_path, change, field):
    data = hand_made_scenario_data()
    change(data)
    file = tmp_path / "bad.json"
    file.write_text(json.dumps(data))
    code, out, err = _run(capsys, ["plan", str(file)])
    assert code == 2 and out == ""
    assert f"{field}: " in err


def test_plan_missing_file_is_exit_2(capsys, tmp_path):
    code, _, err = _run(capsys, ["plan", str(tmp_path / "nope.json")])
    assert code == 2 and "cannot read" in err


def test_plan_unwritable_output_is_exit_2(capsys, scenario_file, tmp_path):
    code, _, err = _run(capsys, ["plan", str(scenario_file), "-o", str(tmp_path / "no" / "such" / "dir.json")])
    assert code == 2 and "cannot write" in err


def test_console_script_prints_no_traceback_for_user_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"uavs": []')
    result = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "plan", str(bad)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "not valid JSON" in result.stderr


def test_plan_surfaces_planner_refusals_as_exit_2(capsys, scenario_file, monkeypatch):
    from planner.errors import PlannerError, ProblemError

    def refuse(problem):
        raise ProblemError("parameters.sample_spacing_m", "is too coarse for this route")

    monkeypatch.setattr("gcs.plan_scenario.plan_recovery", refuse)
    code, out, err = _run(capsys, ["plan", str(scenario_file)])
    assert code == 2 and out == "" and "recovery.sample_spacing_m: is too coarse" in err

    def give_up(problem):
        raise PlannerError("the exact solver is limited to 20 UAVs")

    monkeypatch.setattr("gcs.plan_scenario.plan_recovery", give_up)
    code, out, err = _run(capsys, ["plan", str(scenario_file)])
    assert code == 2 and out == "" and "limited to 20 UAVs" in err


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--start", "0", "0", "0", "--goal", "1000", "0", "90", "--turn-radius-m", "1e-300"], "--turn-radius-m"),
        (["--start", "1e300", "0", "0", "--goal", "0", "0", "0", "--turn-radius-m", "2000"], "--start"),
        (["--start", "0", "0", "0", "--goal", "0", "2e7", "0", "--turn-radius-m", "2000"], "--goal"),
    ],
)
def test_path_out_of_range_geometry_is_exit_2_naming_the_argument(capsys, argv, field):
    code, out, err = _run(capsys, ["path", *argv])
    assert code == 2 and out == "" and field in err and "Traceback" not in err


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.setdefault("uav", {}).update(turn_radius_m=1e-200), "uav.turn_radius_m"),
        (lambda d: d.setdefault("recovery", {}).update(sample_spacing_m=0.001), "recovery.sample_spacing_m"),
        (lambda d: d["uavs"][0].update(east_m=1e12), "uavs[0].east_m"),
        (lambda d: d["mother"].update(speed_m_s=0.003), "mother.speed_m_s"),
        (lambda d: d["mother"].update(speed_m_s=1e-300), "mother.speed_m_s"),
        (lambda d: d.setdefault("recovery", {}).update(sample_spacing_m=1e7), "recovery.sample_spacing_m"),
        (lambda d: d.update(uavs=[dict(d["uavs"][0], id=i + 1) for i in range(2001)]), "uavs"),
    ],
)
def test_plan_out_of_range_scenarios_are_exit_2_naming_the_field(capsys, tmp_path, edit, field):
    data = hand_made_scenario_data()
    edit(data)
    file = tmp_path / "scenario.json"
    file.write_text(json.dumps(data))
    code, out, err = _run(capsys, ["plan", str(file)])
    assert code == 2 and out == "" and field in err and "Traceback" not in err


# ---------------------------------------------------------------- recovery upload: stdout holds one thing


@pytest.mark.sitl
@pytest.mark.timeout(60)
def test_upload_prints_json_on_stdout_and_the_table_on_stderr_or_the_table_alone_with_json_file(capsys, tmp_path):
    from tests.links.sim_fixtures import ORIGIN, running_simulator

    plan = tmp_path / "plan.json"
    plan.write_text(
        json.dumps(
            {
                "origin": ORIGIN,
                "uav": {"speed_m_s": 100.0},
                "uavs": [
                    {
                        "id": 1,
                        "recovered": True,
                        "path": {
                            "start": {"east_m": 0.0, "north_m": 0.0, "heading_deg": 45.0},
                            "segments": [{"kind": "line", "length_m": 5000.0}],
                        },
                    }
                ],
            }
        )
    )
    with running_simulator(1) as simulator:
        connect = ["--connect", f"udpout:127.0.0.1:{simulator.addresses()[0].port}", "--no-start"]
        code, out, err = _run(capsys, ["upload", str(plan), *connect])
        assert code == 0, err
        results = json.loads(out)["results"]  # all of stdout is the JSON
        assert [(r["uav"], r["ok"]) for r in results] == [(1, True)]
        assert err.splitlines()[0].split()[:3] == ["sysid", "uav", "result"]
        results_file = tmp_path / "results.json"
        code, out, err = _run(capsys, ["upload", str(plan), *connect, "--json", str(results_file)])
        assert code == 0, err
        assert out.splitlines()[0].split()[:3] == ["sysid", "uav", "result"] and "{" not in out
        assert json.loads(results_file.read_text())["results"][0]["ok"] is True
