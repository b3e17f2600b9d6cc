"""The study report: table6.md's numbers, the paper's beside them, the general table, failed runs, and the plots.

Each test writes results.csv and summary.json by hand, as the contract of issue 14 defines them, for J values
whose mean, population std (ddof = 0), best and worst are worked out here in the comments, and reads the numbers
back from the markdown tables.
"""

from __future__ import annotations

import csv
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from gcs.study.plots import bound_gap_figure, objective_figure, runtime_figure, runtime_is_log_scale
from gcs.study.report import RESULTS_COLUMNS, StudyReportError, read_results, write_report

pytestmark = pytest.mark.timeout(120)

REPO = Path(__file__).resolve().parents[2]
PAPER_TABLE6 = json.loads((REPO / "tests/reference/paper_tables.json").read_text())["table6_monte_carlo_objective_x100"]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def run(scenario, method, seed, objective, *, n=10, status="feasible", bound=None, runtime_s=0.5):
    """A results.csv row; objective None is a failed run (empty objective)."""
    return {
        "scenario": scenario,
        "method": method,
        "seed": seed,
        "uav_count": n,
        "objective": "" if objective is None else repr(objective),
        "recovered": "" if objective is None else n,
        "completion_time_s": "" if objective is None else 1500.0,
        "status": status,
        "upper_bound": "" if bound is None else repr(bound),
        "runtime_s": "" if runtime_s is None else repr(runtime_s),
    }


def group(scenario, method, runs, mean, std, best, worst, best_known, proven, rate, runtime_mean=0.5):
    return {
        "scenario": scenario,
        "method": method,
        "runs": runs,
        "objective": {"mean": mean, "std": std, "best": best, "worst": worst},
        "runtime_s": {"mean": runtime_mean, "total": None if runtime_mean is None else runtime_mean * runs},
        "best_known": best_known,
        "best_known_proven": proven,
        "reaches_best_known_rate": rate,
    }


def write_study(out_dir: Path, rows, groups, name="test study", errors=()):
    out_dir.mkdir(parents=True, exist_ok=True)
    with (out_dir / "results.csv").open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=RESULTS_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    best_known = {g["scenario"]: {"objective": g["best_known"], "proven": g["best_known_proven"]} for g in groups}
    summary = {"name": name, "runs": len(rows), "groups": groups, "best_known": best_known}
    (out_dir / "summary.json").write_text(json.dumps(summary))
    if errors:
        (out_dir / "errors.jsonl").write_text("".join(json.dumps(record) + "\n" for record in errors))
    return out_dir


def markdown_tables(text: str) -> dict[str, list[dict[str, str]]]:
    """Every table of a markdown text by the heading above it, each row a dict by column header."""
    tables: dict[str, list[dict[str, str]]] = {}
    heading, block = None, []
    for line in [*text.splitlines(), ""]:
        if line.startswith("## "):
            heading = line.removeprefix("## ")
        elif line.startswith("|"):
            block.append([cell.strip().replace("\\|", "|") for cell in line.strip("|").split(" | ")])
        elif block:
            header, _rule, *rows = block
            tables[heading] = [dict(zip(header, row, strict=True)) for row in rows]
            block = []
    return tables


def table6_rows(out_dir: Path) -> list[dict[str, str]]:
    tables = markdown_tables((out_dir / "table6.md").read_text())
    return next(rows for heading, rows in tables.items() if heading.startswith("Table 6"))


def paper(group_key, n_key):
    figures = PAPER_TABLE6[group_key][n_key]
    return f"{figures['mean']:.2f}", f"{figures['std']:.2f}", f"{figures['best']:.2f}"


# J of ga on swarm10_maneuvering: 0.68, 0.70, 0.72, 0.70: mean 0.70, population std sqrt((4e-4 + 0 + 4e-4 + 0) / 4)
# = sqrt(2e-4) = 0.0141 (1.41 x 100; the sample std, ddof = 1, would be 1.63), best 0.72. auto: 0.7266 four
# times, optimal: mean and best 72.66, std 0, the best known (proven), reached by all of auto's runs, none of ga's.
GA_J = (0.68, 0.70, 0.72, 0.70)
AUTO_J = 0.7266


def paper_study_rows():
    rows = [run("swarm10_maneuvering", "ga", seed, j) for seed, j in enumerate(GA_J)]
    rows += [run("swarm10_maneuvering", "auto", seed, AUTO_J, status="optimal", bound=AUTO_J) for seed in range(4)]
    groups = [
        group("swarm10_maneuvering", "ga", 4, 0.70, float(np.sqrt(2e-4)), 0.72, 0.68, AUTO_J, True, 0.0),
        group("swarm10_maneuvering", "auto", 4, AUTO_J, 0.0, AUTO_J, AUTO_J, AUTO_J, True, 1.0),
    ]
    return rows, groups


def test_table6_shows_our_mean_std_and_best_x100_beside_the_papers(tmp_path):
    rows, groups = paper_study_rows()
    write_report(write_study(tmp_path, rows, groups))
    by_method = {row["method"]: row for row in table6_rows(tmp_path)}
    assert list(by_method) == ["ga", "auto"]
    paper_mean, paper_std, paper_best = paper("maneuvering", "N10")
    for row in by_method.values():
        assert (row["example"], row["N"], row["runs"], row["errors"]) == ("maneuvering", "10", "4", "0")
        assert (row["paper mean"], row["paper std"], row["paper best"]) == (paper_mean, paper_std, paper_best)
        assert row["best known"] == "72.66 (proven)"
    ga, auto = by_method["ga"], by_method["auto"]
    assert (ga["mean"], ga["std"], ga["best"]) == ("70.00", "1.41", "72.00")
    assert (auto["mean"], auto["std"], auto["best"]) == ("72.66", "0.00", "72.66")
    assert (ga["reaches best known"], auto["reaches best known"]) == ("0 %", "100 %")
    text = (tmp_path / "table6.md").read_text()
    assert "# Study test study" in text and "ddof = 0" in text
    assert "## Other scenarios" not in text  # every scenario is one of the paper's


def test_each_example_maps_to_its_papers_row_by_its_name(tmp_path):
    names = {
        "swarm10_maneuvering": ("maneuvering", "N10"),
        "swarm20_maneuvering": ("maneuvering", "N20"),
        "swarm30_maneuvering": ("maneuvering", "N30"),
        "swarm10_straight": ("non_maneuvering", "N10"),
        "swarm20_straight": ("non_maneuvering", "N20"),
        "swarm30_straight": ("non_maneuvering", "N30"),
    }
    # Written in another order than the paper's: the table keeps the paper's (manoeuvring first, N rising).
    order = ["swarm30_straight", "swarm10_maneuvering", "swarm20_straight", "swarm30_maneuvering"]
    order += ["swarm10_straight", "swarm20_maneuvering"]
    rows = [run(name, "auto", 0, 0.5, n=int(name[5:7]), status="optimal") for name in order]
    groups = [group(name, "auto", 1, 0.5, 0.0, 0.5, 0.5, 0.5, True, 1.0) for name in order]
    write_report(write_study(tmp_path, rows, groups))
    table = table6_rows(tmp_path)
    assert [(row["example"], row["N"]) for row in table] == [
        ("maneuvering", "10"),
        ("maneuvering", "20"),
        ("maneuvering", "30"),
        ("non-maneuvering", "10"),
        ("non-maneuvering", "20"),
        ("non-maneuvering", "30"),
    ]
    for row, name in zip(table, names, strict=True):
        assert (row["paper mean"], row["paper std"], row["paper best"]) == paper(*names[name])
    assert "not in this study" not in (tmp_path / "table6.md").read_text()


def test_a_failed_run_is_counted_as_an_error_and_an_all_failed_group_shows_no_number(tmp_path):
    # swarm20_straight, ga: 0.70, an error, a run with an empty objective, 0.74: two runs with J, mean 0.72,
    # std 0.02 (2.00 x 100), best 0.74. swarm30_maneuvering, ga: every run an error, so no statistic.
    rows = [
        run("swarm20_straight", "ga", 0, 0.70, n=20),
        run("swarm20_straight", "ga", 1, None, n=20, status="error", runtime_s=None),
        run("swarm20_straight", "ga", 2, None, n=20, status="feasible"),
        run("swarm20_straight", "ga", 3, 0.74, n=20),
        run("swarm30_maneuvering", "ga", 0, None, n=30, status="error", runtime_s=None),
        run("swarm30_maneuvering", "ga", 1, None, n=30, status="error", runtime_s=None),
    ]
    groups = [
        group("swarm20_straight", "ga", 4, 0.72, 0.02, 0.74, 0.70, 0.74, False, 0.25),
        group("swarm30_maneuvering", "ga", 2, None, None, None, None, None, False, None, runtime_mean=None),
    ]
    errors = [
        {"scenario": "swarm20_straight", "method": "ga", "seed": 1, "error": "worker memory limit reached"},
        {"scenario": "swarm30_maneuvering", "method": "ga", "seed": 0, "error": "planner refused: too large"},
        {"scenario": "swarm30_maneuvering", "method": "ga", "seed": 1, "error": "planner refused: too large"},
    ]
    write_report(write_study(tmp_path, rows, groups, errors=errors))
    by_example = {row["example"]: row for row in table6_rows(tmp_path)}
    straight, maneuvering = by_example["non-maneuvering"], by_example["maneuvering"]
    assert (straight["runs"], straight["errors"]) == ("4", "2")
    assert (straight["mean"], straight["std"], straight["best"]) == ("72.00", "2.00", "74.00")
    assert straight["best known"] == "74.00"  # no optimal run: not proven
    assert (maneuvering["runs"], maneuvering["errors"]) == ("2", "2")
    for column in ("mean", "std", "best", "best known", "reaches best known"):
        assert maneuvering[column] == "—", column
    text = (tmp_path / "table6.md").read_text()
    assert "4 of 6 runs gave no objective" in text
    assert "- scenario swarm20_straight, method ga, seed 1: worker memory limit reached" in text
    assert text.count("planner refused: too large") == 2


def test_scenarios_that_are_not_the_papers_examples_get_the_general_table(tmp_path):
    # gen50#0, ga: J 0.50 and 0.60 (bound 0.65): mean 0.55, std 0.05, best 0.60, worst 0.50; runtimes 1.5 and
    # 2.5 s: mean 2 s, total 4 s. auto: 0.62 twice, optimal, the best known; ga reaches it in none of its runs.
    rows = [
        run("gen50#0", "ga", 0, 0.50, n=50, bound=0.65, runtime_s=1.5),
        run("gen50#0", "ga", 1, 0.60, n=50, bound=0.65, runtime_s=2.5),
        run("gen50#0", "auto", 0, 0.62, n=50, status="optimal", runtime_s=0.25),
        run("gen50#0", "auto", 1, 0.62, n=50, status="optimal", runtime_s=0.25),
        # A perturbed family of a paper example is not the paper's example.
        run("m10_jitter#3", "auto", 0, 0.71, status="optimal", runtime_s=0.25),
    ]
    groups = [
        group("gen50#0", "ga", 2, 0.55, 0.05, 0.60, 0.50, 0.62, True, 0.0, runtime_mean=2.0),
        group("gen50#0", "auto", 2, 0.62, 0.0, 0.62, 0.62, 0.62, True, 1.0, runtime_mean=0.25),
        group("m10_jitter#3", "auto", 1, 0.71, 0.0, 0.71, 0.71, 0.71, True, 1.0, runtime_mean=0.25),
    ]
    write_report(write_study(tmp_path, rows, groups))
    tables = markdown_tables((tmp_path / "table6.md").read_text())
    general = {(row["scenario"], row["method"]): row for row in tables["Other scenarios"]}
    assert list(general) == [("gen50#0", "ga"), ("gen50#0", "auto"), ("m10_jitter#3", "auto")]
    ga = general["gen50#0", "ga"]
    assert (ga["N"], ga["runs"], ga["errors"]) == ("50", "2", "0")
    assert (ga["mean J"], ga["std J"], ga["best J"], ga["worst J"]) == ("0.5500", "0.0500", "0.6000", "0.5000")
    assert (ga["best known J"], ga["reaches best known"]) == ("0.6200 (proven)", "0 %")
    assert (ga["mean runtime (s)"], ga["total runtime (s)"]) == ("2", "4")
    assert general["gen50#0", "auto"]["reaches best known"] == "100 %"
    assert general["m10_jitter#3", "auto"]["N"] == "10"
    assert "None of this study's scenarios is one of the paper's examples" in (tmp_path / "table6.md").read_text()


def test_a_study_with_one_method_and_some_examples_missing_still_renders(tmp_path):
    rows = [run("swarm20_straight", "auto", seed, 0.7282, n=20, status="optimal") for seed in range(3)]
    groups = [group("swarm20_straight", "auto", 3, 0.7282, 0.0, 0.7282, 0.7282, 0.7282, True, 1.0)]
    write_report(write_study(tmp_path, rows, groups))
    (row,) = table6_rows(tmp_path)
    assert (row["example"], row["N"], row["method"], row["mean"], row["std"]) == (
        "non-maneuvering",
        "20",
        "auto",
        "72.82",
        "0.00",
    )
    assert (row["paper mean"], row["paper std"], row["paper best"]) == paper("non_maneuvering", "N20")
    text = (tmp_path / "table6.md").read_text()
    missing = "swarm10_maneuvering, swarm20_maneuvering, swarm30_maneuvering, swarm10_straight, swarm30_straight"
    assert f"The paper's examples not in this study: {missing}." in text
    assert "## Errors" not in text


def test_missing_or_malformed_inputs_are_refused_by_name_and_nothing_is_written(tmp_path):
    with pytest.raises(StudyReportError, match=r"results\.csv does not exist: run the study first"):
        write_report(tmp_path)
    rows, groups = paper_study_rows()
    write_study(tmp_path, rows, groups[:1])  # summary.json lacks auto's group
    with pytest.raises(StudyReportError, match=r"no group for scenario 'swarm10_maneuvering' and method 'auto'"):
        write_report(tmp_path)
    assert not (tmp_path / "table6.md").exists()
    (tmp_path / "results.csv").write_text("scenario,method,seed\nswarm10_maneuvering,ga,0\n")
    with pytest.raises(StudyReportError, match="the header must be scenario,method,seed,uav_count,objective"):
        read_results(tmp_path / "results.csv")
    write_study(tmp_path, [run("swarm10_maneuvering", "ga", 0, 0.5) | {"objective": "0,5"}], groups[:1])
    with pytest.raises(StudyReportError, match=r"line 2, column objective: not a number: '0,5'"):
        write_report(tmp_path)
    (tmp_path / "summary.json").write_text('{"name": "x", "runs": 1}')
    write_study(tmp_path / "other", rows, groups)
    (tmp_path / "other" / "summary.json").write_text('{"name": "x", "groups": [{"scenario": "s"}]}')
    with pytest.raises(StudyReportError, match=r"summary\.json: groups\[0\]\.objective is missing"):
        write_report(tmp_path / "other")


# ------------------------------------------------------------------------------------------------------- plots


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b"IHDR", f"{path} is not a PNG"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def test_the_three_plots_are_written_as_pngs_of_sensible_size(tmp_path):
    from matplotlib.image import imread

    rows, groups = paper_study_rows()
    write_report(write_study(tmp_path, rows, groups))
    for name in ("objective_box.png", "runtime_vs_n.png", "bound_gap.png"):
        path = tmp_path / "plots" / name
        width, height = png_size(path)
        assert 600 <= width <= 3000 and 400 <= height <= 1000, (name, width, height)  # one row of panels
        pixels = imread(path)  # decodes: a whole, valid image
        assert pixels.shape[:2] == (height, width)
        assert pixels.std() > 0.01, f"{name} is blank"  # something is drawn


def box_extent(figure, gid):
    """(low, high) of the box (Q1, Q3) drawn with this gid."""
    (patch,) = [artist for artist in figure.axes[0].patches if artist.get_gid() == gid]
    vertices = patch.get_path().vertices[:, 1]
    return float(vertices.min()), float(vertices.max())


def test_the_box_plots_leave_failed_runs_out_instead_of_drawing_them_as_zero():
    from gcs.study.report import RunRow

    def row(seed, objective, status="feasible", bound=None):
        return RunRow("s", "ga", seed, 10, objective, 10, 1500.0, status, bound, 0.5)

    runs = [row(0, 0.70, bound=0.80), row(1, None, "error"), row(2, 0.74, bound=0.80), row(3, None, "feasible")]
    # J 0.70 and 0.74: quartiles 0.71 and 0.73 (with a 0 for a failed run they would fall to 0.35 and below).
    assert box_extent(objective_figure(runs), "box s ga") == pytest.approx((0.71, 0.73))
    # gaps 0.10 and 0.06: quartiles 0.07 and 0.09.
    assert box_extent(bound_gap_figure(runs), "box s ga") == pytest.approx((0.07, 0.09))


def test_the_gap_plot_says_so_when_no_run_has_a_bound():
    from gcs.study.report import RunRow

    figure = bound_gap_figure([RunRow("s", "ga", 0, 10, 0.5, 10, 1500.0, "feasible", None, 0.5)])
    assert [text.get_text() for text in figure.axes[0].texts] == ["no run of this study gives an upper bound on J"]
    assert not figure.axes[0].patches


def test_runtime_is_drawn_on_a_log_scale_only_when_it_spans_a_decade():
    from gcs.study.report import RunRow

    def runs(runtimes_s):
        return [RunRow("s", "ga", i, 10 * (i + 1), 0.5, 1, 1.0, "feasible", None, t) for i, t in enumerate(runtimes_s)]

    assert runtime_is_log_scale([0.01, 0.5, 5.0]) and not runtime_is_log_scale([1.0, 2.0, 9.9])
    assert not runtime_is_log_scale([0.0, 5.0])  # a zero cannot be drawn on a log axis
    assert runtime_figure(runs([0.01, 0.5, 5.0])).axes[0].get_yscale() == "log"
    figure = runtime_figure(runs([1.0, 2.0]))
    assert figure.axes[0].get_yscale() == "linear"
    (mean_line,) = [line for line in figure.axes[0].lines if line.get_gid() == "mean ga"]
    assert list(mean_line.get_xdata()) == [10.0, 20.0] and list(mean_line.get_ydata()) == [1.0, 2.0]


def test_the_objective_plot_gives_each_scenario_its_own_panel_up_to_sixty():
    from gcs.study.report import RunRow

    def runs(count):
        return [RunRow(f"gen#{i}", "ga", 0, 10, 0.1 * (i % 9), 1, 1.0, "feasible", None, 0.5) for i in range(count)]

    figure = objective_figure(runs(8))
    assert [axes.get_title() for axes in figure.axes] == [f"gen#{i}" for i in range(8)]
    assert len({axes.get_subplotspec().rowspan.start for axes in figure.axes}) == 2  # six a row
    crowded = objective_figure(runs(61))
    assert len(crowded.axes) == 60
    assert crowded.get_suptitle() == "J per method and scenario (the first 60 of 61 scenarios)"
