"""The plots of a study, from its runs (results.csv): J per method and scenario, runtime against N, gap to the bound.

As gcs/plots.py does, matplotlib is imported inside the functions and each figure gets its own Agg canvas: no
pyplot, no global backend switch, nothing happens at import. The figure builders return the figure, so that tests
read what is drawn (the axes' scale, the boxes) off it; write_plots saves the three PNG files.

Failed runs (status error or no objective) have no J: they are left out of the boxes, never drawn as 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # matplotlib is imported where a figure is drawn, never at import
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from gcs.study.report import RunRow

DPI = 100
FIGURE_HEIGHT_IN = 6.0
MIN_FIGURE_WIDTH_IN = 8.0
MAX_FIGURE_WIDTH_IN = 30.0
BOX_WIDTH_IN = 0.45  # room per box, so that a study of many scenarios stays readable
PANEL_COLUMNS = 6
PANEL_WIDTH_IN = 2.6
PANEL_HEIGHT_IN = 3.0
MAX_PANELS = 60  # ten rows of panels: beyond that the figure stops being readable
OBJECTIVE_PLOT = "objective_box.png"
RUNTIME_PLOT = "runtime_vs_n.png"
BOUND_GAP_PLOT = "bound_gap.png"
PLOT_FILES = (OBJECTIVE_PLOT, RUNTIME_PLOT, BOUND_GAP_PLOT)
# Runtimes spanning this ratio or more (a decade) are drawn on a log scale.
LOG_SCALE_SPAN = 10.0


def _new_figure(width_in: float, height_in: float = FIGURE_HEIGHT_IN) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _method_colour(index: int) -> tuple[float, float, float, float]:
    from matplotlib import colormaps

    return colormaps["tab10"](index % 10)


def _in_order(values: Sequence[str]) -> list[str]:
    return list(dict.fromkeys(values))


def _say_nothing(axes: Axes, text: str) -> None:
    axes.text(0.5, 0.5, text, ha="center", va="center", transform=axes.transAxes)
    axes.set_xticks([])
    axes.set_yticks([])


def _box_figure(
    values: dict[tuple[str, str], list[float]], methods: Sequence[str], ylabel: str, title: str, empty_text: str
) -> Figure:
    """Box plots of values per (scenario, method): the methods of a scenario side by side, a colour per method."""
    from matplotlib.patches import Patch

    scenarios = _in_order([scenario for scenario, _ in values])
    box_count = max(1, len(values))
    figure = _new_figure(min(MAX_FIGURE_WIDTH_IN, max(MIN_FIGURE_WIDTH_IN, 2.0 + BOX_WIDTH_IN * box_count)))
    axes = figure.add_subplot()
    axes.set_title(title)
    if not values:
        _say_nothing(axes, empty_text)
        return figure
    slot_count = len(methods) + 1  # a gap between scenarios
    for method_index, method in enumerate(methods):
        keys = [(scenario, method) for scenario in scenarios if (scenario, method) in values]
        if not keys:
            continue
        positions = [scenarios.index(scenario) * slot_count + method_index for scenario, _ in keys]
        boxes = axes.boxplot(
            [values[key] for key in keys],
            positions=positions,
            widths=0.7,
            patch_artist=True,
            manage_ticks=False,
            medianprops={"color": "black", "linewidth": 1.5},  # visible on a box of no spread, in any colour
        )
        for box, key in zip(boxes["boxes"], keys, strict=True):
            box.set_facecolor(_method_colour(method_index))
            box.set_gid(f"box {key[0]} {key[1]}")
    centre = (len(methods) - 1) / 2.0
    axes.set_xticks([index * slot_count + centre for index in range(len(scenarios))])
    axes.set_xticklabels(
        scenarios, rotation=45 if len(scenarios) > 4 else 0, ha="right" if len(scenarios) > 4 else "center"
    )
    axes.set_ylabel(ylabel)
    axes.grid(axis="y", alpha=0.3)
    axes.legend(
        handles=[Patch(facecolor=_method_colour(index), label=method) for index, method in enumerate(methods)],
        title="method",
    )
    return figure


def _methods(runs: Sequence[RunRow]) -> list[str]:
    return _in_order([run.method for run in runs])


def objective_figure(runs: Sequence[RunRow]) -> Figure:
    """Box plots of J per method, a panel per scenario with its own J axis (failed runs left out).

    Scenarios' J differ by far more than a method's spread on one of them, so one shared axis would flatten
    every box; at most MAX_PANELS scenarios are drawn (the first ones; the title says so), the tables hold all.
    """
    from matplotlib.patches import Patch

    values: dict[tuple[str, str], list[float]] = {}
    for run in runs:
        if not run.failed and run.objective is not None:
            values.setdefault((run.scenario, run.method), []).append(run.objective)
    methods = _methods(runs)
    scenarios = _in_order([scenario for scenario, _ in values])
    if not scenarios:
        figure = _new_figure(MIN_FIGURE_WIDTH_IN)
        _say_nothing(figure.add_subplot(), "no run gave an objective")
        return figure
    drawn = scenarios[:MAX_PANELS]
    columns = min(PANEL_COLUMNS, len(drawn))
    rows = math.ceil(len(drawn) / columns)
    figure = _new_figure(max(MIN_FIGURE_WIDTH_IN, PANEL_WIDTH_IN * columns), max(4.5, PANEL_HEIGHT_IN * rows + 1.0))
    for index, scenario in enumerate(drawn):
        axes = figure.add_subplot(rows, columns, index + 1)
        keys = [(scenario, method) for method in methods if (scenario, method) in values]
        boxes = axes.boxplot(
            [values[key] for key in keys],
            positions=[methods.index(method) for _, method in keys],
            widths=0.6,
            patch_artist=True,
            medianprops={"color": "black", "linewidth": 1.5},  # visible on a box of no spread, in any colour
        )
        for box, key in zip(boxes["boxes"], keys, strict=True):
            box.set_facecolor(_method_colour(methods.index(key[1])))
            box.set_gid(f"box {key[0]} {key[1]}")
        axes.set_xticks(range(len(methods)), methods)
        axes.set_xlim(-0.6, len(methods) - 0.4)
        axes.set_title(scenario, fontsize="medium")
        axes.grid(axis="y", alpha=0.3)
        if index % columns == 0:
            axes.set_ylabel("objective J")
    title = "J per method and scenario"
    if len(drawn) < len(scenarios):
        title += f" (the first {len(drawn)} of {len(scenarios)} scenarios)"
    figure.suptitle(title)
    figure.legend(
        handles=[Patch(facecolor=_method_colour(index), label=method) for index, method in enumerate(methods)],
        title="method",
        loc="outside right upper",
    )
    return figure


def bound_gap_figure(runs: Sequence[RunRow]) -> Figure:
    """Box plots of (upper bound - J) per method and scenario, over the runs that give both."""
    values: dict[tuple[str, str], list[float]] = {}
    for run in runs:
        if not run.failed and run.objective is not None and run.upper_bound is not None:
            values.setdefault((run.scenario, run.method), []).append(run.upper_bound - run.objective)
    return _box_figure(
        values,
        _methods(runs),
        "upper bound − J",
        "Gap to the upper bound per method and scenario",
        "no run of this study gives an upper bound on J",
    )


def runtime_is_log_scale(runtimes_s: Sequence[float]) -> bool:
    """Whether runtimes are drawn on a log scale: all positive and spanning a decade or more."""
    if not runtimes_s or min(runtimes_s) <= 0.0:
        return False
    return max(runtimes_s) / min(runtimes_s) >= LOG_SCALE_SPAN


def runtime_figure(runs: Sequence[RunRow]) -> Figure:
    """Runtime of every run against N (points) and its mean per N (line), a colour per method."""
    figure = _new_figure(MIN_FIGURE_WIDTH_IN + 2.0)
    axes = figure.add_subplot()
    axes.set_title("Runtime against N")
    timed = [run for run in runs if run.runtime_s is not None]
    if not timed:
        _say_nothing(axes, "no run has a runtime")
        return figure
    for method_index, method in enumerate(_methods(runs)):
        mine = [run for run in timed if run.method == method]
        if not mine:
            continue
        colour = _method_colour(method_index)
        counts = np.array([run.uav_count for run in mine], dtype=float)
        runtimes = np.array([run.runtime_s for run in mine], dtype=float)
        axes.scatter(counts, runtimes, s=9, alpha=0.3, color=colour, gid=f"runs {method}")
        n_values = np.unique(counts)
        means = [float(runtimes[counts == n].mean()) for n in n_values]
        axes.plot(n_values, means, marker="o", color=colour, label=f"{method} (mean)", gid=f"mean {method}")
    if runtime_is_log_scale([float(run.runtime_s) for run in timed if run.runtime_s is not None]):
        axes.set_yscale("log")
    axes.set_xlabel("N (UAVs)")
    axes.set_ylabel("runtime (s)")
    axes.grid(alpha=0.3, which="both")
    axes.legend(title="method")
    return figure


def write_plots(runs: Sequence[RunRow], plots_dir: Path) -> tuple[Path, ...]:
    """Write objective_box.png, runtime_vs_n.png and bound_gap.png into plots_dir; return their paths."""
    plots_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, build in (
        (OBJECTIVE_PLOT, objective_figure),
        (RUNTIME_PLOT, runtime_figure),
        (BOUND_GAP_PLOT, bound_gap_figure),
    ):
        path = plots_dir / name
        build(runs).savefig(path, dpi=DPI)
        written.append(path)
    return tuple(written)
