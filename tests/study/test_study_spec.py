"""The study spec: its mistakes are named by field and exit 2; its expansion into runs is stable; a run that
raises is an error row, not a lost one."""

from __future__ import annotations

import csv
import json
import tempfile
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.scenario_io import load_scenario
from gcs.study.executors import SchedulerUnreachableError, open_executor
from gcs.study.scenarios import perturb_scenario
from gcs.study.spec import load_study
from tests.study.study_helpers import example, write_spec

GOOD = {
    "name": "good",
    "scenarios": [
        {"name": "swarm10_straight", "file": example("swarm10_straight")},
        {"name": "gen6", "generated": {"uav_count": 6, "seeds": {"start": 3, "count": 2}}},
    ],
    "methods": [{"name": "auto", "solver": {"method": "auto"}}],
    "seeds": {"start": 0, "count": 2},
}


def _study_cli(capsys, *args: str) -> tuple[int, str]:
    code = main(["study", *args, "--workers", "1", "--no-progress"])
    return code, capsys.readouterr().err


def _with(**changes):
    return {**GOOD, **changes}


@pytest.mark.timeout(30)
@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        (
            _with(methods=[{"name": "genetic", "solver": {"method": "genetic"}}]),
            "methods[0].solver.method: Input should be 'ga', 'exact' or 'auto'",
        ),
        (
            _with(scenarios=[{"name": "missing", "file": "nope.json"}]),
            "scenarios[0].file: nope.json: cannot read the file",
        ),
        (_with(seeds={"start": 0, "count": 0}), "seeds.count: Input should be greater than or equal to 1"),
        (_with(seeds={"start": 0}), "seeds.count: required field is missing"),
        (
            _with(scenarios=[{"name": "both", "file": "a.json", "generated": {"uav_count": 5, "seeds": {"count": 1}}}]),
            "scenarios[0].file: give exactly one of `file`, `generated` or `perturbed` (got file and generated)",
        ),
        (
            _with(methods=[{"name": "a", "solver": {"method": "auto"}}, {"name": "a", "solver": {}}]),
            "methods[1].name: duplicate name 'a' (also methods[0])",
        ),
        (
            _with(methods=[{"name": "ga", "solver": {"method": "ga", "seed": 4}}]),
            "methods[0].solver.seed: each run's seed comes from the study's `seeds`",
        ),
        (
            _with(methods=[{"name": "exact", "solver": {"method": "exact", "exact_max_uavs": 8}}]),
            "methods[0].solver.method: exact solves at most solver.exact_max_uavs = 8 UAVs, and scenario "
            "'swarm10_straight' has 10",
        ),
        (
            _with(scenarios=[{"name": "g#1", "generated": {"uav_count": 5, "seeds": {"count": 1}}}]),
            "scenarios[0].name:",
        ),
        (_with(batch_tagret_s=3), "batch_tagret_s: unknown field"),
    ],
)
def test_a_bad_spec_is_named_by_field_and_exits_2(tmp_path, capsys, spec, expected):
    code, err = _study_cli(capsys, str(write_spec(tmp_path, spec)), "--out", str(tmp_path / "out"))
    assert code == 2
    assert expected in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing was started


@pytest.mark.timeout(30)
def test_a_bad_scenario_file_is_named_under_its_field(tmp_path, capsys):
    scenario = json.loads(Path(example("swarm10_straight")).read_text())
    scenario["uavs"][3]["id"] = scenario["uavs"][0]["id"]
    (tmp_path / "dup.json").write_text(json.dumps(scenario))
    spec = _with(
        scenarios=[
            {
                "name": "j",
                "perturbed": {"file": "dup.json", "position_sigma_m": 1, "heading_sigma_deg": 1, "seeds": {"count": 1}},
            }
        ]
    )
    code, err = _study_cli(capsys, str(write_spec(tmp_path, spec)), "--out", str(tmp_path / "out"))
    assert code == 2
    assert "scenarios[0].perturbed.file: dup.json: uavs[3].id: duplicate UAV id 1 (also uavs[0].id)" in err


@pytest.mark.timeout(60)
def test_another_spec_in_the_same_directory_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    code, _ = _study_cli(capsys, str(write_spec(tmp_path, GOOD)), "--out", str(out))
    assert code == 0
    before = sorted(path.name for path in (out / "batches").iterdir())
    other = write_spec(tmp_path, _with(seeds={"start": 0, "count": 3}), "other.json")
    code, err = _study_cli(capsys, str(other), "--out", str(out))
    assert code == 2
    assert f"{out} holds the results of a different study spec" in err and "give another --out directory" in err
    assert sorted(path.name for path in (out / "batches").iterdir()) == before  # nothing of it was touched
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "thesis.tex").write_text("mine")
    code, err = _study_cli(capsys, str(other), "--out", str(tmp_path / "notes"))
    assert code == 2 and "is not empty and holds no study.json" in err


@pytest.mark.timeout(30)
def test_workers_and_scheduler_together_are_refused(tmp_path, capsys):
    code = main(
        [
            "study",
            str(write_spec(tmp_path, GOOD)),
            "--out",
            str(tmp_path / "o"),
            "--workers",
            "2",
            "--scheduler",
            "tcp://127.0.0.1:1",
        ]
    )
    assert code == 2 and "--workers is for the local cluster" in capsys.readouterr().err


@pytest.mark.timeout(30)
def test_no_scheduler_at_the_address_is_a_clear_error():
    with pytest.raises(SchedulerUnreachableError) as raised, open_executor("tcp://127.0.0.1:9", connect_timeout_s=1.0):
        pass
    assert "no Dask scheduler answers at tcp://127.0.0.1:9" in str(raised.value)
    assert "start one with `dask scheduler`" in str(raised.value)


def test_the_runs_come_in_the_spec_order():
    with tempfile.TemporaryDirectory() as folder:
        study = load_study(write_spec(Path(folder), {**GOOD, "methods": [{"name": "b"}, {"name": "a"}]}))
    keys = [(run.key.scenario, run.key.method, run.key.seed) for run in study.runs()]
    assert keys[:4] == [
        ("swarm10_straight", "b", 0),
        ("swarm10_straight", "b", 1),
        ("swarm10_straight", "a", 0),
        ("swarm10_straight", "a", 1),
    ]
    assert [key[0] for key in keys[4::4]] == ["gen6#3", "gen6#4"] and len(keys) == study.run_count == 12


def test_the_digest_follows_the_scenario_files_content_not_their_place(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    text = Path(example("swarm10_straight")).read_text()
    assert '"heading_deg": 216.32' in text
    spec = _with(scenarios=[{"name": "s", "file": "s.json"}])
    for folder in ("a", "b"):
        (tmp_path / folder / "s.json").write_text(text)
    first, moved = (load_study(write_spec(tmp_path / f, spec)) for f in ("a", "b"))
    assert first.digest == moved.digest
    (tmp_path / "b" / "s.json").write_text(text.replace('"heading_deg": 216.32', '"heading_deg": 217.32', 1))
    assert load_study(tmp_path / "b" / "spec.json").digest != first.digest
    assert load_study(write_spec(tmp_path / "a", {**spec, "batch_target_s": 1.0})).digest == first.digest


def test_a_perturbation_moves_each_uav_by_its_seeded_normal_draws():
    import numpy as np

    base = load_scenario(example("swarm10_maneuvering"))
    moved = perturb_scenario(base, 500.0, 5.0, seed=11)
    offsets = np.random.default_rng(11).standard_normal((10, 3))
    east = np.array([u.east_m for u in moved.uavs]) - [u.east_m for u in base.uavs]
    heading = (np.array([u.heading_deg for u in moved.uavs]) - [u.heading_deg for u in base.uavs] + 180) % 360 - 180
    np.testing.assert_allclose(east, 500.0 * offsets[:, 0], atol=1e-6)
    np.testing.assert_allclose(heading, 5.0 * offsets[:, 2], atol=1e-6)
    assert moved.mother == base.mother and [u.id for u in moved.uavs] == [u.id for u in base.uavs]


@pytest.mark.timeout(60)
def test_a_run_that_raises_is_an_error_row_with_its_message(tmp_path, capsys):
    # The paper's GA plans one mother: the planner refuses it for two (a ProblemError), run by run.
    spec = _with(
        scenarios=[{"name": "two", "file": example("two_mothers_60")}, GOOD["scenarios"][1]],
        methods=[{"name": "ga", "solver": {"method": "ga", "generations": 20}}],
    )
    code, err = _study_cli(capsys, str(write_spec(tmp_path, spec)), "--out", str(tmp_path / "out"))
    assert code == 0 and "2 runs failed" in err
    with (tmp_path / "out" / "results.csv").open() as file:
        rows = list(csv.DictReader(file))
    assert [(row["scenario"], row["status"], row["objective"]) for row in rows[:2]] == [("two", "error", "")] * 2
    assert rows[0]["uav_count"] == "60" and all(row["status"] != "error" for row in rows[2:]) and len(rows) == 6
    errors = [json.loads(line) for line in (tmp_path / "out" / "errors.jsonl").read_text().splitlines()]
    assert [(e["scenario"], e["seed"]) for e in errors] == [("two", 0), ("two", 1)]
    assert "'ga' is the paper's GA for one mother" in errors[0]["error"]
