"""One scenario, one plan: a `mother` block is planned by planner.solve.plan_recovery, a `mothers` list by
planner.fleet_solve.plan_fleet, and each plan written in its scenario's format (gcs.convert).

A one-element `mothers` list is one mother too, and plan_fleet plans it with plan_recovery: the same windows,
order, times and paths as the same mother given as `mother`. Its plan is written as its scenario was, with
`mothers` and each UAV's `mother_system_id`, so that its missions name her (gcs.services.missions).
"""

from __future__ import annotations

from gcs.convert import fleet_plan_to_model, plan_to_model
from gcs.scenario_io import to_fleet_problem, to_problem
from gcs.schemas import PlanModel, ScenarioModel
from planner.fleet_solve import plan_fleet
from planner.limits import PlannerLimits
from planner.solve import plan_recovery


def plan_scenario(
    scenario: ScenarioModel, source: str = "<scenario>", limits: PlannerLimits | None = None
) -> PlanModel:
    """The plan of a validated scenario, for one mother or several.

    Parameters
    ----------
    scenario
        A validated scenario (gcs.scenario_io.parse_scenario or load_scenario), with `mother` or `mothers`.
    source
        The scenario's name in error messages (its file, say).
    limits
        The work caps (default planner.limits.PlannerLimits()).

    Returns
    -------
    PlanModel
        The plan in its JSON model: for `mothers`, with each UAV's mother and each mother's sequence.

    Raises
    ------
    InvalidScenarioError
        Values the planner refuses, each naming its scenario field (a problem beyond `limits` included).
    planner.errors.PlannerError
        The planner's deliberate refusals: a ProblemError naming its field (the paper's GA with several
        mothers), an exact solver beyond its size.

    Examples
    --------
    >>> route = {"start": {"east_m": 0, "north_m": 0, "heading_deg": 90},
    ...          "segments": [{"kind": "line", "length_m": 200000}]}
    >>> north = {"start": {"east_m": 0, "north_m": 60000, "heading_deg": 90},
    ...          "segments": [{"kind": "line", "length_m": 200000}]}
    >>> scenario = ScenarioModel.model_validate({
    ...     "mothers": [{"system_id": 21, "route": route}, {"system_id": 22, "route": north}],
    ...     "uavs": [{"id": 1, "east_m": 30000, "north_m": 0, "heading_deg": 90},
    ...              {"id": 2, "east_m": 30000, "north_m": 60000, "heading_deg": 90}]})
    >>> plan = plan_scenario(scenario)
    >>> [(uav.id, uav.mother_system_id) for uav in plan.uavs], [m.sequence for m in plan.mothers or []]
    ([(1, 21), (2, 22)], [[1], [2]])
    """
    if scenario.mothers is None:
        return plan_to_model(plan_recovery(to_problem(scenario, source, limits)), scenario)
    return fleet_plan_to_model(plan_fleet(to_fleet_problem(scenario, source, limits)), scenario)
