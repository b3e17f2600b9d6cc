"""The report's data files: the package's copy of the paper's Table 6, and the bundled paper study spec."""

from __future__ import annotations

import json
from pathlib import Path

from gcs.schemas import SolverModel
from gcs.study.report import PAPER_ROWS, paper_table6

REPO = Path(__file__).resolve().parents[2]
REFERENCE = json.loads((REPO / "tests/reference/paper_tables.json").read_text())
SPEC_FILE = REPO / "examples" / "study_table6.json"


def test_the_packages_table6_is_the_reference_one():
    copy = json.loads((REPO / "gcs/study/paper_table6.json").read_text())
    assert copy["table6_monte_carlo_objective_x100"] == REFERENCE["table6_monte_carlo_objective_x100"]
    figures = paper_table6()
    assert set(figures) == set(PAPER_ROWS)
    for name, (group, n_key) in PAPER_ROWS.items():
        reference = REFERENCE["table6_monte_carlo_objective_x100"][group][n_key]
        assert (figures[name].mean, figures[name].std, figures[name].best) == (
            reference["mean"],
            reference["std"],
            reference["best"],
        )


def test_each_paper_row_is_named_like_its_bundled_example():
    for name, (group, n_key) in PAPER_ROWS.items():
        example = json.loads((REPO / "examples" / f"{name}.json").read_text())
        assert example["name"] == name
        assert len(example["uavs"]) == int(n_key.removeprefix("N"))
        # Its description quotes the row it is compared with.
        assert f"mean {REFERENCE['table6_monte_carlo_objective_x100'][group][n_key]['mean']}" in example["description"]


def test_the_bundled_study_is_the_papers_six_examples_ga_and_auto_100_seeds():
    spec = json.loads(SPEC_FILE.read_text())
    assert set(spec) == {"name", "scenarios", "methods", "seeds"}  # the contract's fields; batch_target_s defaults
    assert spec["name"] == "table6"
    assert [scenario["name"] for scenario in spec["scenarios"]] == list(PAPER_ROWS)
    for scenario in spec["scenarios"]:
        assert set(scenario) == {"name", "file"}
        assert (SPEC_FILE.parent / scenario["file"]).is_file()  # relative to the spec file
        assert json.loads((SPEC_FILE.parent / scenario["file"]).read_text())["name"] == scenario["name"]
    assert spec["seeds"] == {"start": 0, "count": 100}
    methods = {method["name"]: method["solver"] for method in spec["methods"]}
    assert list(methods) == ["ga", "auto"]
    ga = SolverModel.model_validate(methods["ga"])
    table5 = REFERENCE["table5_ga"]
    assert ga.method == "ga"
    assert (ga.generations, ga.population, ga.elite) == (table5["generations"], table5["population"], table5["elite"])
    assert (ga.crossover_probability, ga.mutation_probability) == (
        table5["crossover_probability"],
        table5["mutation_probability"],
    )
    # The paper's GA runs its generations to the end: a time limit must not cut it short on a loaded machine.
    assert ga.time_limit_s >= 60.0
    assert SolverModel.model_validate(methods["auto"]).method == "auto"
    for solver in methods.values():
        assert "seed" not in solver  # the run's seed is the spec's
