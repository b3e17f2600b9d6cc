"""`recovery path`: how much extra length can be flown between two poses, and a path of a given length.

Poses are EAST_M NORTH_M HEADING_DEG in the local plane, compass headings (0 = north, clockwise).
Output is JSON on stdout; a length no construction can make is exit code 2 with the uncovered band
named on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable

from gcs.commands.common import EXIT_USER_ERROR, Subparsers, finite_float, positive_float, print_error
from gcs.convert import path_to_model, pose_from_model
from gcs.schemas import JsonObject, PoseModel
from planner.errors import PlannerError, ProblemError, UncoveredLengthError
from planner.homotopy import length_coverage, path_of_length
from planner.problem import MIN_TURN_RADIUS_M, check_local_coordinates


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "path",
        help="length coverage between two poses, and a path of an exact length",
        description="Prints the shortest Dubins path between two poses, the extra lengths the homotopic "
        "constructions can add to it, and with --length-m a curvature-bounded path of exactly that length. "
        "Poses are EAST_M NORTH_M HEADING_DEG (compass degrees: 0 = north, clockwise).",
    )
    pose_metavar = ("EAST_M", "NORTH_M", "HEADING_DEG")
    parser.add_argument("--start", nargs=3, type=finite_float, required=True, metavar=pose_metavar)
    parser.add_argument("--goal", nargs=3, type=finite_float, required=True, metavar=pose_metavar)
    parser.add_argument("--turn-radius-m", type=positive_float, required=True, help="minimum turn radius (m)")
    parser.add_argument("--length-m", type=positive_float, help="total path length wanted (m)")
    parser.set_defaults(func=run)


def _pose_model(values: list[float]) -> PoseModel:
    east_m, north_m, heading_deg = values
    return PoseModel(east_m=east_m, north_m=north_m, heading_deg=heading_deg % 360.0)


def intervals_json(intervals: Iterable[tuple[float, float]]) -> list[list[float | None]]:
    """[(lo, hi), ...] as JSON lists; an unbounded hi (math.inf) is null."""
    return [[float(lo), None if math.isinf(hi) else float(hi)] for lo, hi in intervals]


def coverage_json(start: PoseModel, goal: PoseModel, turn_radius_m: float) -> JsonObject:
    coverage = length_coverage(pose_from_model(start), pose_from_model(goal), turn_radius_m)
    return {
        "start": start.model_dump(),
        "goal": goal.model_dump(),
        "turn_radius_m": turn_radius_m,
        "dubins_length_m": coverage.dubins_length_m,
        "word": coverage.word,
        "line_length_m": coverage.line_length_m,
        "coverage": intervals_json(coverage.intervals_m),
        "homotopy_coverage": {key: intervals_json(value) for key, value in coverage.by_construction.items()},
    }


def _band_text(band_m: tuple[float, float]) -> str:
    lo, hi = band_m
    return f"({lo:.1f} m, {'unbounded' if math.isinf(hi) else f'{hi:.1f} m'})"


def _uncovered_text(error: UncoveredLengthError, output: JsonObject) -> str:
    if error.requested_extra_m < 0:
        return f"shorter than the shortest path between these poses ({output['dubins_length_m']:.1f} m)"
    return (
        f"the extra length {error.requested_extra_m:.1f} m lies in the uncovered band "
        f"{_band_text(error.uncovered_band_m)}; covered extra lengths: {json.dumps(output['coverage'])}"
    )


def run(args: argparse.Namespace) -> int:
    start, goal = _pose_model(args.start), _pose_model(args.goal)
    try:
        for name, pose in (("--start", start), ("--goal", goal)):
            check_local_coordinates(name, pose.east_m, pose.north_m)
        if args.turn_radius_m < MIN_TURN_RADIUS_M:
            raise ProblemError("--turn-radius-m", f"must be at least {MIN_TURN_RADIUS_M} m")
        output = coverage_json(start, goal, args.turn_radius_m)
    except PlannerError as error:
        print_error(str(error))
        return EXIT_USER_ERROR
    if args.length_m is not None:
        try:
            shaped = path_of_length(pose_from_model(start), pose_from_model(goal), args.turn_radius_m, args.length_m)
        except UncoveredLengthError as error:
            print_error(f"--length-m {args.length_m:g}: {_uncovered_text(error, output)}")
            return EXIT_USER_ERROR
        except PlannerError as error:
            print_error(f"--length-m {args.length_m:g}: {error}")
            return EXIT_USER_ERROR
        output["path"] = path_to_model(shaped.path, shaped.homotopy, shaped.base_word).model_dump()
    json.dump(output, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0
