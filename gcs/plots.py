"""Pictures of a plan, like the paper's Figures 10-12: paths on the map, recovery timeline, distances.

Everything is drawn from the plan model alone (it carries the mother's route and speeds), so a plan
file can be plotted without its scenario. matplotlib is imported inside the functions and each figure
gets its own Agg canvas: no pyplot, no global backend switch, nothing happens at import.
"""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import TYPE_CHECKING, cast

import numpy as np

from gcs.convert import path_from_model
from gcs.schemas import PathModel, PlanModel, PoseModel, RouteModel

if TYPE_CHECKING:  # matplotlib is imported where a figure is drawn, never at import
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
    figure = _new_figure(PATHS_SIZE_IN)
    axes = figure.add_subplot()
    route = plan.mother.route
    east_km, north_km = _sample_path_km(route)
    axes.plot(east_km, north_km, color="black", linewidth=2.0, label="mother route")
    axes.plot(
        east_km[0], north_km[0], marker="s", color="black", markersize=8, linestyle="none", label="mother at epoch"
    )
    arrow_km = max(np.ptp(east_km), np.ptp(north_km), 1.0) * 0.03
    for index, uav in enumerate(plan.uavs):
        colour = _colour(index) if uav.recovered else "grey"
        if uav.path is not None:
            path_east_km, path_north_km = _sample_path_km(uav.path)
            axes.plot(path_east_km, path_north_km, color=colour, linewidth=1.0)
        if uav.recovery_pose is not None:
            axes.plot(
                uav.recovery_pose.east_m / 1000.0,
                uav.recovery_pose.north_m / 1000.0,
                marker="*",
                color=colour,
                markeredgecolor="black",
                markersize=11,
                linestyle="none",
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
    return _save(figure, file)


def plot_timeline(plan: PlanModel, file: str | FilePath) -> FilePath:
    """Each UAV's recovery windows as bars, its recovery time as a marker, and its service interval."""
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
    return _save(figure, file)


def distance_to_mother_m(plan: PlanModel, uav_id: int, times_s: np.ndarray) -> np.ndarray:
    """Distance from a recovered UAV (flying its path) to the mother (flying her route) at times_s."""
    uav = next(u for u in plan.uavs if u.id == uav_id)
    if uav.path is None:
        raise ValueError(f"UAV {uav_id} has no path")
    uav_at = path_from_model(uav.path).sample(plan.uav.speed_m_s * times_s)
    mother_at = path_from_model(plan.mother.route).sample(plan.mother.speed_m_s * times_s)
    # numpy's stubs: a ufunc of two arrays is Any
    return cast(np.ndarray, np.hypot(uav_at.east_m - mother_at.east_m, uav_at.north_m - mother_at.north_m))


def plot_distance(plan: PlanModel, file: str | FilePath) -> FilePath:
    """Distance from each recovered UAV to the mother over time, until its recovery."""
    figure = _new_figure(DISTANCE_SIZE_IN)
    axes = figure.add_subplot()
    for index, uav in enumerate(plan.uavs):
        if uav.path is None or uav.recovery_time_s is None:
            continue
        times_s = np.linspace(0.0, uav.recovery_time_s, _DISTANCE_POINTS)
        distance_km = distance_to_mother_m(plan, uav.id, times_s) / 1000.0
        axes.plot(times_s, distance_km, color=_colour(index), linewidth=1.2, label=f"UAV {uav.id}")
    axes.set_xlabel("time from the planning epoch (s)")
    axes.set_ylabel("distance to the mother (km)")
    axes.set_ylim(bottom=0)
    axes.grid(True, alpha=0.3)
    if plan.recovered:
        axes.legend(loc="best", fontsize=7, ncol=3)
    else:
        axes.text(0.5, 0.5, "no UAV recovered", transform=axes.transAxes, ha="center")
    axes.set_title("distance from each recovered UAV to the mother")
    return _save(figure, file)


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
