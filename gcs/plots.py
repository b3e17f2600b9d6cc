"""Pictures of a plan, like the paper's Figures 10-12: paths on the map, recovery timeline, distances.

Everything is drawn from the plan model alone (it carries the mother's route and speeds), so a plan
file can be plotted without its scenario. matplotlib is imported inside the functions and each figure
gets its own Agg canvas: no pyplot, no global backend switch, nothing happens at import.

A plan for several mothers (`mothers`) is drawn in the mothers' colours (mother_colour): each one's route,
and her recoveries (the paths, recovery points and start arrows of the UAVs she recovers) in hers, grey for
the UAVs nobody recovers; the timeline has a panel per mother. The figure builders (paths_figure,
timeline_figure, distance_figure) return the figure, whose artists name what they draw (gid "route 250",
"path 7", "recovery 7"), so that tests read the colours off the artists.
"""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from gcs.convert import path_from_model
from gcs.schemas import PathModel, PlanModel, PlanMotherModel, PoseModel, RouteModel, UavPlanModel

if TYPE_CHECKING:  # matplotlib is imported where a figure is drawn, never at import
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

DPI = 100
PATHS_SIZE_IN = (9.0, 9.0)
TIMELINE_SIZE_IN = (11.0, 7.0)
DISTANCE_SIZE_IN = (11.0, 7.0)
PLOT_FILES = ("paths.png", "timeline.png", "distance.png")

# Enough points to draw curves smoothly without sampling a 1000 km route every metre.
_ROUTE_DRAW_POINTS = 3000
_DISTANCE_POINTS = 600


def _new_figure(size_in: tuple[float, float]) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size_in, dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _colour(index: int) -> tuple[float, float, float, float]:
    from matplotlib import colormaps

    return colormaps["tab20"](index % 20)


def mother_colour(index: int) -> tuple[float, float, float, float]:
    """The colour of the mother at `index` in a plan's `mothers` (tab10: at most 8 mothers, no two alike)."""
    from matplotlib import colormaps

    return colormaps["tab10"](index % 10)


def _mother_index(plan: PlanModel, uav: UavPlanModel) -> int | None:
    """Where the UAV's mother is in plan.mothers; None if nobody recovers it."""
    for index, mother in enumerate(plan.mothers or ()):
        if mother.system_id == uav.mother_system_id:
            return index
    return None


def _sample_path_km(
    path_model: RouteModel | PathModel, points: int = _ROUTE_DRAW_POINTS
) -> tuple[np.ndarray, np.ndarray]:
    path = path_from_model(path_model)
    samples = path.sample(np.linspace(0.0, path.length_m, points))
    return samples.east_m / 1000.0, samples.north_m / 1000.0


def _heading_vector(pose: PoseModel) -> tuple[float, float]:
    """Unit vector (east, north) of a compass heading (clockwise from north, so east is its sine)."""
    compass_rad = np.radians(pose.heading_deg)
    return float(np.sin(compass_rad)), float(np.cos(compass_rad))


def plot_paths(plan: PlanModel, file: str | FilePath) -> FilePath:
    """UAV paths, the mother's route, recovery points, and start poses with heading arrows and ids."""
    return _save(paths_figure(plan), file)


def paths_figure(plan: PlanModel) -> Figure:
    """plot_paths' figure: with several mothers, each route and her recoveries in her colour."""
    figure = _new_figure(PATHS_SIZE_IN)
    axes = figure.add_subplot()
    if plan.mother is not None:
        east_km, north_km = _sample_path_km(plan.mother.route)
        axes.plot(east_km, north_km, color="black", linewidth=2.0, label="mother route")
        axes.plot(
            east_km[0], north_km[0], marker="s", color="black", markersize=8, linestyle="none", label="mother at epoch"
        )
        arrow_km = max(np.ptp(east_km), np.ptp(north_km), 1.0) * 0.03
    else:
        arrow_km = _draw_mother_routes(axes, plan.mothers or [])
    for index, uav in enumerate(plan.uavs):
        colour = _uav_colour(plan, index, uav)
        if uav.path is not None:
            path_east_km, path_north_km = _sample_path_km(uav.path)
            axes.plot(path_east_km, path_north_km, color=colour, linewidth=1.0, gid=f"path {uav.id}")
        if uav.recovery_pose is not None:
            axes.plot(
                uav.recovery_pose.east_m / 1000.0,
                uav.recovery_pose.north_m / 1000.0,
                marker="*",
                color=colour,
                markeredgecolor="black",
                markersize=11,
                linestyle="none",
                gid=f"recovery {uav.id}",
            )
        start_east_km, start_north_km = uav.start.east_m / 1000.0, uav.start.north_m / 1000.0
        d_east, d_north = _heading_vector(uav.start)
        axes.arrow(
            start_east_km,
            start_north_km,
            d_east * arrow_km,
            d_north * arrow_km,
            color=colour,
            width=arrow_km * 0.06,
            head_width=arrow_km * 0.35,
            length_includes_head=True,
        )
        axes.plot(start_east_km, start_north_km, marker="o", color=colour, markersize=5, linestyle="none")
        label = str(uav.id) if uav.recovered else f"{uav.id} (not recovered)"
        axes.annotate(
            label,
            (start_east_km, start_north_km),
            textcoords="offset points",
            xytext=(5, 5),
            fontsize=8,
            color="black" if uav.recovered else "dimgrey",
        )
    axes.plot(
        [],
        [],
        marker="*",
        color="white",
        markeredgecolor="black",
        markersize=11,
        linestyle="none",
        label="recovery point",
    )
    axes.plot([], [], marker="o", color="grey", linestyle="none", label="UAV at epoch (arrow: heading)")
    axes.set_aspect("equal", adjustable="datalim")
    axes.set_xlabel("east (km)")
    axes.set_ylabel("north (km)")
    axes.grid(True, alpha=0.3)
    axes.legend(loc="best", fontsize=8)
    axes.set_title(
        f"{plan.name or 'recovery plan'}: {plan.recovered}/{plan.uav_count} recovered, J = {plan.objective:.4f}"
    )
    return figure


def _uav_colour(plan: PlanModel, index: int, uav: UavPlanModel) -> Any:
    """One mother: a colour per UAV. Several: its mother's. Grey for a UAV nobody recovers."""
    if not uav.recovered:
        return "grey"
    if plan.mother is not None:
        return _colour(index)
    mother_index = _mother_index(plan, uav)
    return "grey" if mother_index is None else mother_colour(mother_index)


def _draw_mother_routes(axes: Axes, mothers: list[PlanMotherModel]) -> float:
    """Each mother's route and her pose at the epoch in her colour; the heading arrows' length (km) for them."""
    extent_km = 1.0
    for index, mother in enumerate(mothers):
        east_km, north_km = _sample_path_km(mother.route)
        colour = mother_colour(index)
        label = f"mother {mother.system_id} route ({mother.recovered} recovered)"
        axes.plot(east_km, north_km, color=colour, linewidth=2.0, label=label, gid=f"route {mother.system_id}")
        axes.plot(east_km[0], north_km[0], marker="s", color=colour, markeredgecolor="black", markersize=8)
        extent_km = max(extent_km, np.ptp(east_km), np.ptp(north_km))
    axes.plot([], [], marker="s", color="white", markeredgecolor="black", linestyle="none", label="mothers at epoch")
    return float(extent_km) * 0.03


def plot_timeline(plan: PlanModel, file: str | FilePath) -> FilePath:
    """Each UAV's recovery windows as bars, its recovery time as a marker, and its service interval."""
    return _save(timeline_figure(plan), file)


def timeline_figure(plan: PlanModel) -> Figure:
    """plot_timeline's figure: with several mothers, a panel per mother (her UAVs' windows on her route, in her
    colour, her service intervals and completion), and one for the UAVs nobody recovers."""
    if plan.mothers is not None:
        return _fleet_timeline_figure(plan, plan.mothers)
    figure = _new_figure(TIMELINE_SIZE_IN)
    axes = figure.add_subplot()
    service_s = plan.recovery.service_time_s
    bar_height = 0.6
    for row, uav in enumerate(plan.uavs):
        windows = [(start_s, max(end_s - start_s, 1e-3)) for start_s, end_s in uav.windows_s]
        if windows:
            axes.broken_barh(
                windows, (row - bar_height / 2, bar_height), facecolor=_colour(row), alpha=0.45, edgecolor=_colour(row)
            )
        if uav.recovery_time_s is not None:
            axes.broken_barh(
                [(uav.recovery_time_s, service_s)], (row - bar_height / 4, bar_height / 2), facecolor="black", alpha=0.8
            )
            axes.plot(uav.recovery_time_s, row, marker="D", color="red", markersize=5, linestyle="none")
        elif not windows:
            # x in axes coordinates so the note shows whatever the time range is.
            axes.text(
                0.01,
                row,
                uav.reason or "no window",
                transform=axes.get_yaxis_transform(),
                fontsize=7,
                color="dimgrey",
                va="center",
            )
    axes.broken_barh([], (0, 0), facecolor="grey", alpha=0.45, label="recovery window")
    axes.broken_barh([], (0, 0), facecolor="black", alpha=0.8, label=f"service ({service_s:g} s)")
    axes.plot([], [], marker="D", color="red", linestyle="none", label="recovery time")
    if plan.recovered:
        axes.axvline(plan.completion_time_s, color="red", linestyle=":", label="completion")
    axes.set_yticks(range(len(plan.uavs)), [f"UAV {uav.id}" for uav in plan.uavs], fontsize=8)
    axes.set_ylim(-1, len(plan.uavs))
    axes.invert_yaxis()
    axes.set_xlabel("time from the planning epoch (s)")
    axes.grid(True, axis="x", alpha=0.3)
    axes.legend(loc="best", fontsize=8)
    axes.set_title("recovery windows and schedule")
    return figure


# Rows of the several-mothers timeline: its height grows with them, from TIMELINE_SIZE_IN's.
_TIMELINE_ROW_IN = 0.16
_TIMELINE_PANEL_IN = 0.9


def _fleet_timeline_figure(plan: PlanModel, mothers: list[PlanMotherModel]) -> Figure:
    by_mother: list[list[UavPlanModel]] = [[] for _ in mothers]
    nobody: list[UavPlanModel] = []
    for uav in plan.uavs:
        index = _mother_index(plan, uav)
        (nobody if index is None else by_mother[index]).append(uav)
    # (index into mothers, her UAVs); None: the UAVs nobody recovers.
    panels: list[tuple[int | None, list[UavPlanModel]]] = list(enumerate(by_mother))
    if nobody:
        panels.append((None, nobody))
    rows_total = sum(max(len(rows), 1) for _, rows in panels)
    height_in = max(TIMELINE_SIZE_IN[1], _TIMELINE_ROW_IN * rows_total + _TIMELINE_PANEL_IN * len(panels))
    figure = _new_figure((TIMELINE_SIZE_IN[0], height_in))
    grid = figure.add_gridspec(len(panels), 1, height_ratios=[max(len(rows), 1) + 3 for _, rows in panels])
    first: Axes | None = None
    for panel, (index, rows) in enumerate(panels):
        axes = figure.add_subplot(grid[panel], sharex=first)
        first = first or axes
        if index is None:
            _draw_unrecovered_panel(axes, rows, mothers)
        else:
            _draw_mother_panel(axes, rows, index, mothers[index])
        axes.set_yticks(range(len(rows)), [f"UAV {uav.id}" for uav in rows], fontsize=7)
        axes.set_ylim(-1, max(len(rows), 1))
        axes.invert_yaxis()
        axes.grid(True, axis="x", alpha=0.3)
        axes.legend(loc="best", fontsize=7)
    axes.set_xlabel("time from the planning epoch (s)")
    figure.suptitle("recovery windows and schedule, per mother")
    return figure


def _draw_mother_panel(axes: Axes, rows: list[UavPlanModel], index: int, mother: PlanMotherModel) -> None:
    colour = mother_colour(index)
    bar_height = 0.6
    for row, uav in enumerate(rows):
        windows = [(start_s, max(end_s - start_s, 1e-3)) for start_s, end_s in (uav.windows_by_mother_s or [])[index]]
        if windows:
            axes.broken_barh(
                windows, (row - bar_height / 2, bar_height), facecolor=colour, alpha=0.45, edgecolor=colour
            )
        if uav.recovery_time_s is not None:
            axes.broken_barh(
                [(uav.recovery_time_s, mother.service_time_s)],
                (row - bar_height / 4, bar_height / 2),
                facecolor="black",
                alpha=0.8,
            )
            axes.plot(uav.recovery_time_s, row, marker="D", color="red", markersize=4, linestyle="none")
    axes.broken_barh([], (0, 0), facecolor=colour, alpha=0.45, label="recovery window on her route")
    axes.broken_barh([], (0, 0), facecolor="black", alpha=0.8, label=f"service ({mother.service_time_s:g} s)")
    axes.plot([], [], marker="D", color="red", linestyle="none", label="recovery time")
    if mother.recovered:
        axes.axvline(mother.completion_time_s, color=colour, linestyle=":", label="her completion")
    axes.set_title(
        f"mother {mother.system_id}: {mother.recovered} recovered, completion {mother.completion_time_s:.0f} s",
        fontsize=9,
        color=colour,
    )


def _draw_unrecovered_panel(axes: Axes, rows: list[UavPlanModel], mothers: list[PlanMotherModel]) -> None:
    bar_height = 0.6
    for row, uav in enumerate(rows):
        for index, mother_windows in enumerate(uav.windows_by_mother_s or []):
            windows = [(start_s, max(end_s - start_s, 1e-3)) for start_s, end_s in mother_windows]
            if windows:
                colour = mother_colour(index)
                axes.broken_barh(
                    windows, (row - bar_height / 2, bar_height), facecolor=colour, alpha=0.3, edgecolor=colour
                )
        if not any(uav.windows_by_mother_s or []):
            axes.text(
                0.01,
                row,
                uav.reason or "no window",
                transform=axes.get_yaxis_transform(),
                fontsize=7,
                color="dimgrey",
                va="center",
            )
    for index, mother in enumerate(mothers):
        axes.broken_barh(
            [], (0, 0), facecolor=mother_colour(index), alpha=0.3, label=f"window, mother {mother.system_id}"
        )
    axes.set_title("not recovered", fontsize=9, color="dimgrey")


def _mother_of(plan: PlanModel, uav: UavPlanModel) -> tuple[RouteModel, float]:
    """The route and speed of the mother recovering the UAV."""
    if plan.mother is not None:
        return plan.mother.route, plan.mother.speed_m_s
    index = _mother_index(plan, uav)
    if index is None or plan.mothers is None:
        raise ValueError(f"UAV {uav.id} is recovered by no mother of this plan")
    return plan.mothers[index].route, plan.mothers[index].speed_m_s


def distance_to_mother_m(plan: PlanModel, uav_id: int, times_s: np.ndarray) -> np.ndarray:
    """Distance from a recovered UAV (flying its path) to its mother (flying her route) at times_s."""
    uav = next(u for u in plan.uavs if u.id == uav_id)
    if uav.path is None:
        raise ValueError(f"UAV {uav_id} has no path")
    route, speed_m_s = _mother_of(plan, uav)
    uav_at = path_from_model(uav.path).sample(plan.uav.speed_m_s * times_s)
    mother_at = path_from_model(route).sample(speed_m_s * times_s)
    # numpy's stubs: a ufunc of two arrays is Any
    return cast(np.ndarray, np.hypot(uav_at.east_m - mother_at.east_m, uav_at.north_m - mother_at.north_m))


def plot_distance(plan: PlanModel, file: str | FilePath) -> FilePath:
    """Distance from each recovered UAV to the mother over time, until its recovery."""
    return _save(distance_figure(plan), file)


def distance_figure(plan: PlanModel) -> Figure:
    """plot_distance's figure: with several mothers, each UAV's distance to its own, in her colour."""
    figure = _new_figure(DISTANCE_SIZE_IN)
    axes = figure.add_subplot()
    several = plan.mother is None
    for index, uav in enumerate(plan.uavs):
        if uav.path is None or uav.recovery_time_s is None:
            continue
        times_s = np.linspace(0.0, uav.recovery_time_s, _DISTANCE_POINTS)
        distance_km = distance_to_mother_m(plan, uav.id, times_s) / 1000.0
        label = None if several else f"UAV {uav.id}"
        axes.plot(
            times_s, distance_km, color=_uav_colour(plan, index, uav), linewidth=1.2, label=label, gid=f"path {uav.id}"
        )
    for index, mother in enumerate(plan.mothers or ()):
        axes.plot([], [], color=mother_colour(index), label=f"UAVs of mother {mother.system_id}")
    axes.set_xlabel("time from the planning epoch (s)")
    axes.set_ylabel("distance to its mother (km)" if several else "distance to the mother (km)")
    axes.set_ylim(bottom=0)
    axes.grid(True, alpha=0.3)
    if plan.recovered:
        axes.legend(loc="best", fontsize=7, ncol=1 if several else 3)
    else:
        axes.text(0.5, 0.5, "no UAV recovered", transform=axes.transAxes, ha="center")
    axes.set_title(f"distance from each recovered UAV to {'its' if several else 'the'} mother")
    return figure


def _save(figure: Figure, file: str | FilePath) -> FilePath:
    file = FilePath(file)
    figure.savefig(file, dpi=DPI)
    return file


def write_plots(plan: PlanModel, directory: str | FilePath) -> list[FilePath]:
    """Writes paths.png, timeline.png and distance.png into directory (created if needed)."""
    directory = FilePath(directory)
    directory.mkdir(parents=True, exist_ok=True)
    makers = (plot_paths, plot_timeline, plot_distance)
    return [make(plan, directory / name) for make, name in zip(makers, PLOT_FILES, strict=True)]
