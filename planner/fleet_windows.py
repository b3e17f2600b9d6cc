"""Stage 1 for several mothers: every UAV's recovery windows on every mother's route.

The windows of the pair (UAV i, mother m) are the single-mother planner's windows of UAV i on mother m's route,
at her speed, with her service time and her committed recoveries: planner.windows.compute_windows on
FleetProblem.mother_problem(m). Each mother's windows are computed a chunk of UAVs at a time and kept as runs,
so memory grows with the runs, never with N x K (nor with N x sum of the K_m).
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.fleet_problem import FleetProblem
from planner.fleet_schedule import FleetRules
from planner.schedule import ScheduleRules
from planner.windows import WindowSet, compute_windows


@dataclass(frozen=True)
class FleetWindows:
    """One WindowSet per mother (all N UAVs as rows in each), in the problem's mother order."""

    by_mother: tuple[WindowSet, ...]

    def rules(self, problem: FleetProblem) -> FleetRules:
        """Eq. 7 per mother and the fleet's J on these windows."""
        params = problem.parameters
        return FleetRules(
            tuple(
                ScheduleRules(windows.table, problem.service_time_s(index), params.alpha, params.beta)
                for index, windows in enumerate(self.by_mother)
            ),
            params.alpha,
            params.beta,
        )


def compute_fleet_windows(problem: FleetProblem) -> FleetWindows:
    """Stage 1 per (UAV, mother).

    Parameters
    ----------
    problem : FleetProblem
        The swarm, the mothers and the shared parameters.

    Returns
    -------
    FleetWindows
        Per mother, her route samples, the feasibility table of every UAV on it, and which UAVs can reach it.

    Examples
    --------
    >>> from planner.fleet_problem import Mother
    >>> from planner.path import Path, Pose, Segment
    >>> from planner.problem import UavState
    >>> south = Mother(1, Path(Pose(0.0, 0.0, 0.0), (Segment.line(200_000.0),)))
    >>> north = Mother(2, Path(Pose(0.0, 40_000.0, 0.0), (Segment.line(200_000.0),)))
    >>> windows = compute_fleet_windows(FleetProblem((UavState(7, Pose(30_000.0, 0.0, 0.0)),), (south, north)))
    >>> [(round(w.start_s), round(w.end_s)) for w in windows.by_mother[0].windows(0)][-1]
    (200, 600)
    """
    return FleetWindows(tuple(compute_windows(problem.mother_problem(m)) for m in range(problem.mother_count)))
