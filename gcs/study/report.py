"""The report of a study: DIR/table6.md and the plots in DIR/plots, read from DIR/results.csv and DIR/summary.json.

table6.md lays out the paper's Table 6 (objective J x 100: mean, std and best per example) for the study's
scenarios that are the paper's examples, with the paper's figures beside ours for every method of the study; the
other scenarios get a general table (runs, mean, std, best and worst J, runtime, the rate of reaching the best
known J). The group statistics are summary.json's, so that the report and the summary never disagree; the runs
themselves (errors, N, the plots) come from results.csv.

Which scenario is which paper row is read from the scenario's name in the spec, as the bundled examples are named:
`swarm<N>_maneuvering` is the paper's manoeuvring example with N UAVs, `swarm<N>_straight` its non-manoeuvring one
(N = 10, 20, 30; PAPER_ROWS). A scenario named otherwise, such as a perturbed family "m10_jitter#3", is not the
paper's example and goes to the general table.

The paper's figures are a copy of tests/reference/paper_tables.json's Table 6 in paper_table6.json, beside this
module, so that the package stands alone (a test checks that the copy equals the reference).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from gcs.errors import ServiceError
from gcs.study.plots import write_plots
from gcs.study.rows import CSV_COLUMNS as RESULTS_COLUMNS
from gcs.study.rows import ERROR_STATUS

RESULTS_FILE = "results.csv"
SUMMARY_FILE = "summary.json"
ERRORS_FILE = "errors.jsonl"
TABLE_FILE = "table6.md"
PLOTS_DIR = "plots"
PAPER_TABLE_RESOURCE = "paper_table6.json"
PAPER_TABLE_KEY = "table6_monte_carlo_objective_x100"
# scenario name in the spec -> (the paper's Table 6 group, its N key); in the paper's order.
PAPER_ROWS: Mapping[str, tuple[str, str]] = {
    "swarm10_maneuvering": ("maneuvering", "N10"),
    "swarm20_maneuvering": ("maneuvering", "N20"),
    "swarm30_maneuvering": ("maneuvering", "N30"),
    "swarm10_straight": ("non_maneuvering", "N10"),
    "swarm20_straight": ("non_maneuvering", "N20"),
    "swarm30_straight": ("non_maneuvering", "N30"),
}
_GROUP_LABELS = {"maneuvering": "maneuvering", "non_maneuvering": "non-maneuvering"}
_ERRORS_LISTED = 10  # error messages quoted in table6.md; errors.jsonl holds them all
_MISSING = "—"  # a statistic no run gives (every run failed): never shown as 0


class StudyReportError(ServiceError):
    """results.csv or summary.json is missing or malformed, or the two disagree: the report cannot be written."""

    http_status = 422


@dataclass(frozen=True)
class RunRow:
    """One row of results.csv: one run (scenario instance, method, seed). objective is None for a failed run."""

    scenario: str
    method: str
    seed: int
    uav_count: int
    objective: float | None
    recovered: int | None
    completion_time_s: float | None
    status: str
    upper_bound: float | None
    runtime_s: float | None

    @property
    def failed(self) -> bool:
        """The run gave no objective: its status is error, or its objective is empty."""
        return self.status == ERROR_STATUS or self.objective is None


@dataclass(frozen=True)
class GroupSummary:
    """summary.json's statistics of one (scenario, method); None where no run gives a value."""

    scenario: str
    method: str
    runs: int
    objective_mean: float | None
    objective_std: float | None
    objective_best: float | None
    objective_worst: float | None
    runtime_mean_s: float | None
    runtime_total_s: float | None
    best_known: float | None
    best_known_proven: bool
    reaches_best_known_rate: float | None


@dataclass(frozen=True)
class StudySummary:
    """summary.json: the study's name, its run count and its groups in the file's order."""

    name: str
    runs: int
    groups: tuple[GroupSummary, ...]

    def group(self, scenario: str, method: str) -> GroupSummary:
        for group in self.groups:
            if (group.scenario, group.method) == (scenario, method):
                return group
        raise StudyReportError(
            f"{SUMMARY_FILE} has no group for scenario {scenario!r} and method {method!r}, which {RESULTS_FILE} "
            f"has: the two files are from different studies; rerun the study to write both"
        )


@dataclass(frozen=True)
class PaperFigures:
    """One row of the paper's Table 6, J x 100."""

    mean: float
    std: float
    best: float


# ---------------------------------------------------------------------------------------------------- reading


def _optional_float(text: str, line: int, column: str) -> float | None:
    if text.strip() == "":
        return None
    try:
        value = float(text)
    except ValueError:
        raise StudyReportError(f"{RESULTS_FILE} line {line}, column {column}: not a number: {text!r}") from None
    return value if math.isfinite(value) else None


def _required_int(text: str, line: int, column: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise StudyReportError(f"{RESULTS_FILE} line {line}, column {column}: not an integer: {text!r}") from None


def _optional_int(text: str, line: int, column: str) -> int | None:
    return None if text.strip() == "" else _required_int(text, line, column)


def _run_row(record: Mapping[str, str], line: int) -> RunRow:
    return RunRow(
        scenario=record["scenario"],
        method=record["method"],
        seed=_required_int(record["seed"], line, "seed"),
        uav_count=_required_int(record["uav_count"], line, "uav_count"),
        objective=_optional_float(record["objective"], line, "objective"),
        recovered=_optional_int(record["recovered"], line, "recovered"),
        completion_time_s=_optional_float(record["completion_time_s"], line, "completion_time_s"),
        status=record["status"].strip(),
        upper_bound=_optional_float(record["upper_bound"], line, "upper_bound"),
        runtime_s=_optional_float(record["runtime_s"], line, "runtime_s"),
    )


def read_results(path: Path) -> tuple[RunRow, ...]:
    """The runs of results.csv, in the file's order; StudyReportError naming the line for a malformed one."""
    try:
        with path.open(newline="", encoding="utf-8") as stream:
            reader = csv.DictReader(stream)
            header = tuple(reader.fieldnames or ())
            if header != RESULTS_COLUMNS:
                raise StudyReportError(
                    f"{path}: the header must be {','.join(RESULTS_COLUMNS)}, got {','.join(header) or 'nothing'}"
                )
            rows = []
            for record in reader:
                if None in record or any(value is None for value in record.values()):
                    raise StudyReportError(
                        f"{path} line {reader.line_num}: expected {len(RESULTS_COLUMNS)} columns, as the header"
                    )
                rows.append(_run_row(record, reader.line_num))
    except FileNotFoundError:
        raise StudyReportError(f"{path} does not exist: run the study first (recovery study SPEC --out DIR)") from None
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise StudyReportError(f"{path} cannot be read: {error}") from None
    return tuple(rows)


def _field(document: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(document, Mapping) or key not in document:
        raise StudyReportError(f"{SUMMARY_FILE}: {where}{key} is missing")
    return document[key]


def _number_or_none(value: Any, where: str) -> float | None:
    """A statistic: a finite number, or None (null, NaN) where no run gives one."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise StudyReportError(f"{SUMMARY_FILE}: {where} must be a number or null, got {value!r}")
    return float(value) if math.isfinite(value) else None


def _group_summary(document: Any, index: int) -> GroupSummary:
    where = f"groups[{index}]."
    objective = _field(document, "objective", where)
    runtime = _field(document, "runtime_s", where)
    runs = _field(document, "runs", where)
    if isinstance(runs, bool) or not isinstance(runs, int):
        raise StudyReportError(f"{SUMMARY_FILE}: {where}runs must be an integer, got {runs!r}")

    def stat(block: Any, block_name: str, key: str) -> float | None:
        return _number_or_none(_field(block, key, f"{where}{block_name}."), f"{where}{block_name}.{key}")

    return GroupSummary(
        scenario=str(_field(document, "scenario", where)),
        method=str(_field(document, "method", where)),
        runs=runs,
        objective_mean=stat(objective, "objective", "mean"),
        objective_std=stat(objective, "objective", "std"),
        objective_best=stat(objective, "objective", "best"),
        objective_worst=stat(objective, "objective", "worst"),
        runtime_mean_s=stat(runtime, "runtime_s", "mean"),
        runtime_total_s=stat(runtime, "runtime_s", "total"),
        best_known=_number_or_none(document.get("best_known"), f"{where}best_known"),
        best_known_proven=document.get("best_known_proven") is True,
        reaches_best_known_rate=_number_or_none(
            document.get("reaches_best_known_rate"), f"{where}reaches_best_known_rate"
        ),
    )


def read_summary(path: Path) -> StudySummary:
    """summary.json as the contract defines it; StudyReportError naming the field that is missing or wrong."""
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StudyReportError(f"{path} does not exist: run the study first (recovery study SPEC --out DIR)") from None
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise StudyReportError(f"{path} cannot be read as JSON: {error}") from None
    groups = _field(document, "groups", "")
    if not isinstance(groups, list):
        raise StudyReportError(f"{SUMMARY_FILE}: groups must be a list, got {type(groups).__name__}")
    return StudySummary(
        name=str(document.get("name", "")),
        runs=document.get("runs") if isinstance(document.get("runs"), int) else len(groups),
        groups=tuple(_group_summary(group, index) for index, group in enumerate(groups)),
    )


def paper_table6() -> dict[str, PaperFigures]:
    """The paper's Table 6 (J x 100) by scenario name of PAPER_ROWS."""
    text = resources.files("gcs.study").joinpath(PAPER_TABLE_RESOURCE).read_text(encoding="utf-8")
    table = json.loads(text)[PAPER_TABLE_KEY]
    return {
        scenario: PaperFigures(
            mean=float(table[group][n_key]["mean"]),
            std=float(table[group][n_key]["std"]),
            best=float(table[group][n_key]["best"]),
        )
        for scenario, (group, n_key) in PAPER_ROWS.items()
    }


def _read_errors(path: Path) -> list[dict[str, Any]]:
    """errors.jsonl's records; a line that is not a JSON object is quoted as it is (the report loses nothing)."""
    if not path.exists():
        return []
    records: list[dict[str, Any]] = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except ValueError:
            record = None
        records.append(record if isinstance(record, dict) else {"error": line})
    return records


# --------------------------------------------------------------------------------------------------- rendering


def _in_order(values: Iterable[str]) -> list[str]:
    """The distinct values, in the order they first appear."""
    return list(dict.fromkeys(values))


def _cell(text: str) -> str:
    """Text safe in a markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ")


def _x100(value: float | None) -> str:
    return _MISSING if value is None else f"{100.0 * value:.2f}"


def _j(value: float | None) -> str:
    return _MISSING if value is None else f"{value:.4f}"


def _seconds(value: float | None) -> str:
    return _MISSING if value is None else f"{value:.3g}"


def _rate(value: float | None) -> str:
    return _MISSING if value is None else f"{100.0 * value:.0f} %"


def _best_known(group: GroupSummary, scale: float) -> str:
    if group.best_known is None:
        return _MISSING
    digits = 2 if scale == 100.0 else 4
    return f"{scale * group.best_known:.{digits}f}" + (" (proven)" if group.best_known_proven else "")


def _count(number: int, noun: str) -> str:
    return f"{number} {noun}" + ("" if number == 1 else "s")


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(_cell(value) for value in row) + " |" for row in rows]
    return lines


@dataclass(frozen=True)
class _Counts:
    runs: int
    failed: int
    uav_count: int


def _counts(runs: Sequence[RunRow]) -> dict[tuple[str, str], _Counts]:
    grouped: dict[tuple[str, str], list[RunRow]] = {}
    for run in runs:
        grouped.setdefault((run.scenario, run.method), []).append(run)
    return {
        key: _Counts(runs=len(group), failed=sum(run.failed for run in group), uav_count=group[0].uav_count)
        for key, group in grouped.items()
    }


TABLE6_HEADER = (
    "example",
    "N",
    "method",
    "runs",
    "errors",
    "mean",
    "std",
    "best",
    "paper mean",
    "paper std",
    "paper best",
    "best known",
    "reaches best known",
)
GENERAL_HEADER = (
    "scenario",
    "method",
    "N",
    "runs",
    "errors",
    "mean J",
    "std J",
    "best J",
    "worst J",
    "best known J",
    "reaches best known",
    "mean runtime (s)",
    "total runtime (s)",
)


def _table6_section(
    scenarios: Sequence[str], methods: Sequence[str], summary: StudySummary, counts: Mapping[tuple[str, str], _Counts]
) -> list[str]:
    paper = paper_table6()
    lines = [
        "## Table 6: objective J × 100, ours beside the paper's",
        "",
        " ".join(
            (
                "Mean, standard deviation and best of J × 100 over the runs of each example and method.",
                "std is the population standard deviation (ddof = 0; the paper does not say which).",
                "The paper's figures are its Table 6 (100 GA runs with its Table 5 settings), set beside each of our",
                "methods; the paper only draws its mother routes, so ours differ and the figures compare in kind,",
                "not digit for digit. Best known: the largest J of any run of this study on the example, proven",
                "when a run reaching it is optimal. Runs with status error or no objective are counted under",
                "errors and left out of the statistics.",
            )
        ),
        "",
    ]
    in_study = [name for name in PAPER_ROWS if name in scenarios]
    if not in_study:
        return [*lines, f"None of this study's scenarios is one of the paper's examples ({', '.join(PAPER_ROWS)})."]
    rows = []
    for scenario in in_study:
        group_key, n_key = PAPER_ROWS[scenario]
        figures = paper[scenario]
        for method in methods:
            count = counts.get((scenario, method))
            if count is None:
                continue
            group = summary.group(scenario, method)
            rows.append(
                (
                    _GROUP_LABELS[group_key],
                    n_key.removeprefix("N"),
                    method,
                    str(count.runs),
                    str(count.failed),
                    _x100(group.objective_mean),
                    _x100(group.objective_std),
                    _x100(group.objective_best),
                    f"{figures.mean:.2f}",
                    f"{figures.std:.2f}",
                    f"{figures.best:.2f}",
                    _best_known(group, 100.0),
                    _rate(group.reaches_best_known_rate),
                )
            )
    lines += _table(TABLE6_HEADER, rows)
    missing = [name for name in PAPER_ROWS if name not in scenarios]
    if missing:
        lines += ["", f"The paper's examples not in this study: {', '.join(missing)}."]
    return lines


def _general_section(
    scenarios: Sequence[str], methods: Sequence[str], summary: StudySummary, counts: Mapping[tuple[str, str], _Counts]
) -> list[str]:
    rows = []
    for scenario in scenarios:
        for method in methods:
            count = counts.get((scenario, method))
            if count is None:
                continue
            group = summary.group(scenario, method)
            rows.append(
                (
                    scenario,
                    method,
                    str(count.uav_count),
                    str(count.runs),
                    str(count.failed),
                    _j(group.objective_mean),
                    _j(group.objective_std),
                    _j(group.objective_best),
                    _j(group.objective_worst),
                    _best_known(group, 1.0),
                    _rate(group.reaches_best_known_rate),
                    _seconds(group.runtime_mean_s),
                    _seconds(group.runtime_total_s),
                )
            )
    return [
        "## Other scenarios",
        "",
        "J itself (not × 100) over the runs of each scenario instance and method; std as above (ddof = 0).",
        "",
        *_table(GENERAL_HEADER, rows),
    ]


def _errors_section(runs: Sequence[RunRow], errors: Sequence[Mapping[str, Any]]) -> list[str]:
    failed = [run for run in runs if run.failed]
    if not failed and not errors:
        return []
    lines = [
        "## Errors",
        "",
        f"{len(failed)} of {len(runs)} runs gave no objective (status error or an empty objective); "
        f"their messages are in {ERRORS_FILE}.",
    ]
    if errors:
        lines.append("")
        for record in errors[:_ERRORS_LISTED]:
            where = ", ".join(f"{key} {record[key]}" for key in ("scenario", "method", "seed") if key in record)
            lines.append(f"- {where}: {record.get('error', '')}".replace("\n", " ") if where else f"- {record}")
        if len(errors) > _ERRORS_LISTED:
            lines.append(f"- … and {len(errors) - _ERRORS_LISTED} more in {ERRORS_FILE}")
    return lines


def render_table6(runs: Sequence[RunRow], summary: StudySummary, errors: Sequence[Mapping[str, Any]] = ()) -> str:
    """table6.md's text for these runs and their summary (write_report writes it)."""
    scenarios = _in_order(run.scenario for run in runs)
    methods = _in_order([group.method for group in summary.groups] + [run.method for run in runs])
    counts = _counts(runs)
    title = f"# Study {summary.name}" if summary.name else "# Study"
    lines = [
        title,
        "",
        f"{_count(len(runs), 'run')}: {_count(len(scenarios), 'scenario instance')} × "
        f"{_count(len(methods), 'method')} ({', '.join(methods)}).",
        "",
        *_table6_section(scenarios, methods, summary, counts),
    ]
    others = [name for name in scenarios if name not in PAPER_ROWS]
    if others:
        lines += ["", *_general_section(others, methods, summary, counts)]
    errors_lines = _errors_section(runs, errors)
    if errors_lines:
        lines += ["", *errors_lines]
    lines += [
        "",
        "## Plots",
        "",
        f"- [{PLOTS_DIR}/objective_box.png]({PLOTS_DIR}/objective_box.png): J per method and scenario (box plots)",
        f"- [{PLOTS_DIR}/runtime_vs_n.png]({PLOTS_DIR}/runtime_vs_n.png): runtime against N per method",
        f"- [{PLOTS_DIR}/bound_gap.png]({PLOTS_DIR}/bound_gap.png): upper bound − J per method and scenario, "
        "where a bound is given",
    ]
    return "\n".join(lines) + "\n"


def write_report(out_dir: Path) -> None:
    """Write a study's table6.md and its plots (objective_box.png, runtime_vs_n.png, bound_gap.png).

    Parameters
    ----------
    out_dir : Path
        The study's output directory (`recovery study --out DIR`), holding results.csv and summary.json, and
        errors.jsonl if some run failed.

    Returns
    -------
    None
        DIR/table6.md and DIR/plots/*.png are written (replaced if there).

    Raises
    ------
    StudyReportError
        results.csv or summary.json is missing, malformed, or the two disagree (a group of the runs has no
        summary). Nothing is written then; the results are left as they are.

    Examples
    --------
    >>> write_report(Path("study-out"))  # doctest: +SKIP
    >>> print((Path("study-out") / "table6.md").read_text())  # doctest: +SKIP
    """
    out_dir = Path(out_dir)
    runs = read_results(out_dir / RESULTS_FILE)
    summary = read_summary(out_dir / SUMMARY_FILE)
    text = render_table6(runs, summary, _read_errors(out_dir / ERRORS_FILE))
    plots_dir = out_dir / PLOTS_DIR
    plots_dir.mkdir(parents=True, exist_ok=True)
    write_plots(runs, plots_dir)
    # Written last and whole (temporary file, then rename), so that a table6.md is never half a table.
    partial = out_dir / (TABLE_FILE + ".partial")
    partial.write_text(text, encoding="utf-8")
    partial.replace(out_dir / TABLE_FILE)
