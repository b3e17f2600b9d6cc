"""`recovery plan SCENARIO.json [-o PLAN.json] [--plot DIR]`: plan a recovery and write it as JSON.

User errors (a missing or invalid scenario, a value the planner rejects, an unwritable output) are
exit code 2 with the offending fields on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path as FilePath

from gcs.commands.common import EXIT_USER_ERROR, Subparsers, print_error
from gcs.plan_scenario import plan_scenario
from gcs.scenario_io import InvalidScenarioError, load_scenario, problem_error_issue
from gcs.schemas import PlanModel
from planner.errors import PlannerError, ProblemError


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "plan",
        help="plan who is recovered, when, where, and each UAV's path",
        description="Reads a scenario (JSON), plans the recovery and writes the plan (JSON) to stdout or -o. "
        "With --plot, also writes paths.png, timeline.png and distance.png into DIR.",
    )
    parser.add_argument("scenario", metavar="SCENARIO.json", help="the scenario file")
    parser.add_argument("-o", "--output", metavar="PLAN.json", help="write the plan here instead of stdout")
    parser.add_argument("--plot", metavar="DIR", help="write PNG plots of the plan into this directory")
    parser.set_defaults(func=run)


def _summary(plan: PlanModel, scenario_file: str) -> str:
    solver = plan.solver
    summary = (
        f"{plan.name or scenario_file}: {plan.recovered}/{plan.uav_count} recovered, "
        f"J = {plan.objective:.4f}, completion {plan.completion_time_s:.1f} s, "
        f"solver {solver.method} ({solver.status}, {solver.runtime_s:.2f} s)"
    )
    if plan.mothers is not None:
        summary += "; " + ", ".join(
            f"mother {m.system_id} {m.recovered} (completion {m.completion_time_s:.1f} s)" for m in plan.mothers
        )
    if plan.separation_ok is False:
        summary += f"\n  WARNING: this plan breaks the safe separation; do not fly it as is: {solver.note}"
    for warning in plan.route_warnings or ():
        first, second = warning.mother_system_ids
        summary += (
            f"\n  WARNING: the routes of mothers {first} and {second} come within {warning.distance_m:.0f} m "
            f"of each other at t = {warning.time_s:.0f} s (recovery.safe_separation_m)"
        )
    return summary


def run(args: argparse.Namespace) -> int:
    try:
        plan_model = plan_scenario(load_scenario(args.scenario), args.scenario)
    except InvalidScenarioError as error:
        print_error(str(error))
        return EXIT_USER_ERROR
    except ProblemError as error:
        print_error(f"invalid scenario {args.scenario}: {problem_error_issue(error)}")
        return EXIT_USER_ERROR
    except PlannerError as error:
        # The planner's deliberate refusals (typed, with actionable messages), not bugs.
        print_error(f"cannot plan {args.scenario}: {error}")
        return EXIT_USER_ERROR
    except MemoryError:
        # The work caps (planner.limits) are meant to refuse such a problem first; should the estimate be
        # wrong, still no traceback.
        print_error(f"cannot plan {args.scenario}: this machine ran out of memory; plan fewer UAVs or a shorter route")
        return EXIT_USER_ERROR
    text = plan_model.model_dump_json(indent=2) + "\n"
    try:
        if args.output:
            FilePath(args.output).write_text(text, encoding="utf-8")
        else:
            sys.stdout.write(text)
        written = []
        if args.plot:
            from gcs.plots import write_plots  # matplotlib only when plots are asked for

            written = write_plots(plan_model, args.plot)
    except OSError as error:
        print_error(f"cannot write {error.filename}: {error.strerror}")
        return EXIT_USER_ERROR
    print(_summary(plan_model, args.scenario), file=sys.stderr)
    for file in [args.output, *written]:
        if file:
            print(f"  wrote {file}", file=sys.stderr)
    return 0
