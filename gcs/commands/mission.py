"""`recovery mission PLAN.json --uav ID`: one UAV's planned path as MAVLink mission items.

Formats: `json` (items with decoded positions, and the length change of the profile), `plan`
(QGroundControl .plan, mission version 2) and `wpl` (QGC WPL 110, as Mission Planner and MAVProxy
load). Printed on stdout, or written to --output. A UAV of a plan for several mothers gets a DO_FOLLOW item
naming its own mother (the plan's uavs[].mother_system_id), as the service's missions do.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path as FilePath

from gcs.commands.common import EXIT_USER_ERROR, Subparsers, positive_float, print_error
from gcs.scenario_io import DocumentError, read_json_file
from gcs.schemas import JsonObject
from links.geodesy import GeodesyError, LocalFrame
from links.mission_encoding import (
    DEFAULT_PROFILE,
    PROFILES,
    EncodedMission,
    EncodingError,
    EncodingOptions,
    encode_path,
)
from links.mission_files import write_qgc_plan_text, write_wpl_text
from links.mission_items import SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED
from links.plan_paths import PlanFileError, PlanPaths, read_plan_paths

FORMATS = ("json", "plan", "wpl")


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "mission",
        help="one UAV's planned path as MAVLink mission items (JSON, QGC .plan or WPL)",
        description="Encodes a UAV's planned path as mission items in a profile: 'arc' (NAV_ARC_WAYPOINT, "
        "default), 'loiter' (full circles as LOITER_TURNS, other arcs densified; for ArduPlane) or "
        "'waypoints' (arcs densified to --chord-tolerance-m; for PX4 and others).",
    )
    parser.add_argument("plan", help="plan JSON written by `recovery plan`")
    parser.add_argument("--uav", type=int, required=True, help="the UAV's id in the plan")
    add_encoding_arguments(parser)
    parser.add_argument("--format", choices=FORMATS, default="json")
    parser.add_argument("--output", "-o", help="write here instead of stdout")
    parser.set_defaults(func=run)


def add_encoding_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--profile", choices=PROFILES, default=DEFAULT_PROFILE)
    parser.add_argument(
        "--altitude-m", type=float, default=100.0, help="mission altitude, metres above home (default 100)"
    )
    parser.add_argument(
        "--chord-tolerance-m",
        type=positive_float,
        default=1.0,
        help="largest distance of a densified polyline from its arc (default 1 m)",
    )
    parser.add_argument(
        "--loiter-radius-step-m",
        type=positive_float,
        help="loiter profile: round loiter radii to this step, as the autopilot stores them "
        "(ArduPlane: 10 above 255 m); the length change is reported",
    )
    parser.add_argument(
        "--home-item",
        action="store_true",
        help="put a placeholder waypoint in item 0, which ArduPilot overwrites with its home",
    )
    parser.add_argument(
        "--speed-type",
        choices=("airspeed", "ground_speed"),
        default="airspeed",
        help="DO_CHANGE_SPEED's type: airspeed (default; ArduPlane, PX4) or ground_speed, for an autopilot that holds "
        "one (the plan is timed over the ground: in wind only a held ground speed keeps it)",
    )


def encoding_options(args: argparse.Namespace, plan: PlanPaths) -> EncodingOptions:
    return EncodingOptions(
        profile=args.profile,
        speed_m_s=plan.speed_m_s,
        speed_type=SPEED_TYPE_GROUNDSPEED if args.speed_type == "ground_speed" else SPEED_TYPE_AIRSPEED,
        altitude_m=args.altitude_m,
        chord_tolerance_m=args.chord_tolerance_m,
        leading_home_item=args.home_item,
        loiter_radius_step_m=args.loiter_radius_step_m,
    )


def load_plan(path: str) -> PlanPaths:
    """The plan file's paths. Raises DocumentError (unreadable, not sound JSON) or PlanFileError."""
    # The hardened reader of gcs.scenario_io: a hostile file is one error line, never a traceback.
    return read_plan_paths(read_json_file(path, "plan"))


def write_output(path: str, text: str) -> None:
    """Write a result file; an OSError names the file (the caller prints it, exit 2)."""
    FilePath(path).write_text(text, encoding="utf-8")


def encode_uav(plan: PlanPaths, uav_id: int, options: EncodingOptions) -> EncodedMission:
    uav = plan.uav(uav_id)
    if uav.path is None:
        raise PlanFileError(f"UAV {uav_id} has no path in the plan (not recovered)")
    # A plan for several mothers names each UAV's own (DO_FOLLOW), as the service's missions do.
    return encode_path(uav.path, LocalFrame(plan.origin), replace(options, mother_system_id=uav.mother_system_id))


def mission_json(uav_id: int, system_id: int, encoded: EncodedMission) -> JsonObject:
    return {
        "uav": uav_id,
        "system_id": system_id,
        "profile": encoded.profile,
        "path_length_m": encoded.path_length_m,
        "mission_length_m": encoded.mission_length_m,
        "length_change_m": encoded.length_change_m,
        "chord_tolerance_m": encoded.chord_tolerance_m,
        "items": [
            {
                "seq": seq,
                "command": item.command,
                "frame": item.frame,
                "params": [item.param1, item.param2, item.param3, item.param4],
                "x": item.x,
                "y": item.y,
                "z": item.z,
                **({"lat_deg": item.lat_deg, "lon_deg": item.lon_deg} if item.is_position else {}),
            }
            for seq, item in enumerate(encoded.items)
        ],
    }


def run(args: argparse.Namespace) -> int:
    try:
        plan = load_plan(args.plan)
        encoded = encode_uav(plan, args.uav, encoding_options(args, plan))
        system_id = plan.uav(args.uav).system_id
    except (DocumentError, PlanFileError, EncodingError, GeodesyError) as error:
        print_error(str(error))
        return EXIT_USER_ERROR
    if args.format == "json":
        text = json.dumps(mission_json(args.uav, system_id, encoded), indent=2) + "\n"
    elif args.format == "plan":
        text = write_qgc_plan_text(encoded.items, cruise_speed_m_s=plan.speed_m_s)
    else:
        text = write_wpl_text(encoded.items)
    if args.output:
        try:
            write_output(args.output, text)
        except OSError as error:
            print_error(f"cannot write {args.output}: {error.strerror or error}")
            return EXIT_USER_ERROR
    else:
        sys.stdout.write(text)
    return 0
