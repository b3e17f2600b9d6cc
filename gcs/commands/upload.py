"""`recovery upload PLAN.json --connect URL`: upload the planned missions to the vehicles, concurrently.

Each UAV's mission goes to its system id (the plan's system_id, else its id). Every vehicle is uploaded,
read back and compared, given its first item as current and switched to AUTO; each gets its own
result. stdout carries one thing, never two mixed: the results as JSON, with the per-vehicle table on
stderr (as `recovery plan` prints its summary), or, with --json FILE, the table, the JSON going to FILE.
Exit 0 when every upload succeeded, 1 when any failed, 2 on bad input. Signing uses
RECOVERY_SIGNING_PASSPHRASE (never printed); --require-signing refuses unsigned traffic.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
from dataclasses import asdict

from gcs.commands.common import EXIT_USER_ERROR, positive_float, print_error
from gcs.commands.mission import add_encoding_arguments, encode_uav, encoding_options, load_plan, write_output
from gcs.core.config import Settings
from gcs.scenario_io import DocumentError
from links.connection import (
    ConnectionSettings,
    MavlinkConnection,
    MavlinkConnectionError,
    signing_key_from_passphrase,
)
from links.geodesy import GeodesyError
from links.mission_encoding import EncodingError
from links.mission_items import MissionItem
from links.mission_protocol import ProtocolTiming
from links.mission_upload import UploadMonitor, UploadOptions, VehicleUploadResult, upload_missions
from links.plan_paths import PlanFileError

EXIT_UPLOAD_FAILED = 1


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "upload",
        help="upload planned missions to the vehicles over MAVLink, concurrently, with read-back",
        description="Uploads each selected UAV's mission (MAVLink mission protocol with the spec's timeouts "
        "and retries), verifies it by reading it back, sets the first item current and switches to AUTO.",
    )
    parser.add_argument("plan", help="plan JSON written by `recovery plan`")
    parser.add_argument(
        "--connect",
        action="append",
        required=True,
        metavar="URL",
        help="MAVLink link: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial device; repeat for several",
    )
    parser.add_argument(
        "--uav",
        type=int,
        action="append",
        metavar="ID",
        help="UAV id to upload (repeatable; default: every UAV with a path)",
    )
    add_encoding_arguments(parser)
    parser.add_argument("--response-timeout-s", type=positive_float, default=1.5)
    parser.add_argument("--item-timeout-s", type=positive_float, default=0.25)
    parser.add_argument("--retries", type=int, default=5)
    parser.add_argument("--no-start", action="store_true", help="upload and verify only: no set-current, no AUTO")
    parser.add_argument("--require-signing", action="store_true", help="refuse unsigned MAVLink traffic")
    parser.add_argument("--gcs-system-id", type=int, help="our system id (default RECOVERY_GCS_SYSTEM_ID, 255)")
    parser.add_argument(
        "--json",
        dest="json_path",
        help="write the JSON results here instead of stdout (stdout then "
        "gets the table, which otherwise goes to stderr)",
    )
    parser.add_argument("--progress", action="store_true", help="print progress to stderr while uploading")
    parser.set_defaults(func=run)


def _connection_settings(args: argparse.Namespace) -> ConnectionSettings:
    settings = Settings()
    passphrase = settings.signing_passphrase.get_secret_value() if settings.signing_passphrase else None
    if args.require_signing and passphrase is None:
        raise MavlinkConnectionError("--require-signing needs RECOVERY_SIGNING_PASSPHRASE set")
    return ConnectionSettings(
        tuple(args.connect),
        gcs_system_id=args.gcs_system_id or settings.gcs_system_id,
        signing_key=signing_key_from_passphrase(passphrase) if passphrase else None,
        # As in the service: a passphrase means signed traffic only, unless
        # RECOVERY_REQUIRE_SIGNING=false says otherwise.
        signing_required=args.require_signing or (passphrase is not None and settings.require_signing),
        # As in the service: with UAV ids configured, no other id is heard at all.
        allowed_system_ids=(
            settings.uav_system_id_set | set(settings.mother_system_id_list) if settings.uav_system_id_set else None
        ),
    )


def _missions(args: argparse.Namespace) -> dict[int, tuple[int, tuple[MissionItem, ...]]]:
    """system id -> (UAV id, its mission items) for each UAV to upload."""
    plan = load_plan(args.plan)
    options = encoding_options(args, plan)
    wanted = args.uav or [uav.uav_id for uav in plan.uavs if uav.path is not None]
    missions: dict[int, tuple[int, tuple[MissionItem, ...]]] = {}
    for uav_id in wanted:
        uav = plan.uav(uav_id)
        if uav.system_id in missions:
            raise PlanFileError(f"two UAVs share system id {uav.system_id}")
        missions[uav.system_id] = (uav_id, encode_uav(plan, uav_id, options).items)
    if not missions:
        raise PlanFileError("no UAV in the plan has a path to upload")
    return missions


def _print_progress(monitor: UploadMonitor, done: threading.Event) -> None:
    while not done.wait(1.0):
        states = monitor.snapshot().values()
        line = " ".join(f"{p.system_id}:{p.step}:{p.items_done}/{p.items_total}" for p in states)
        print(f"upload progress {line}", file=sys.stderr, flush=True)


def result_table(results: dict[int, VehicleUploadResult], uav_of: dict[int, int]) -> str:
    lines = [
        f"{'sysid':>5} {'uav':>5} {'result':<7} {'step':<12} {'items':>5} {'tries':>5} {'resend':>6} "
        f"{'time_s':>7}  reason"
    ]
    for system_id, result in sorted(results.items()):
        lines.append(
            f"{system_id:>5} {uav_of[system_id]:>5} {'ok' if result.ok else 'FAILED':<7} {result.step:<12} "
            f"{result.items:>5} {result.attempts:>5} {result.resends + result.re_requests:>6} "
            f"{result.duration_s:>7.2f}  {result.reason}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    try:
        missions = _missions(args)
        settings = _connection_settings(args)
        timing = ProtocolTiming(args.response_timeout_s, args.item_timeout_s, args.retries)
    except (DocumentError, PlanFileError, EncodingError, GeodesyError, MavlinkConnectionError, ValueError) as error:
        print_error(str(error))
        return EXIT_USER_ERROR
    options = UploadOptions.starting(
        not args.no_start,
        leading_home_item=args.home_item,
        loiter_radius_step_m=args.loiter_radius_step_m,
        timing=timing,
    )
    uav_of = {system_id: uav_id for system_id, (uav_id, _) in missions.items()}
    monitor = UploadMonitor(sorted(missions), {sid: len(items) for sid, (_, items) in missions.items()})
    done = threading.Event()
    try:
        with MavlinkConnection(settings) as connection:
            if args.progress:
                threading.Thread(target=_print_progress, args=(monitor, done), daemon=True).start()
            results = upload_missions(
                connection, {sid: items for sid, (_, items) in missions.items()}, options, monitor
            )
    except MavlinkConnectionError as error:
        print_error(str(error))
        return EXIT_USER_ERROR
    finally:
        done.set()
    document = {"results": [{"uav": uav_of[sid], **asdict(result)} for sid, result in sorted(results.items())]}
    # The table is for the operator, the JSON for programs: stdout never holds both, so it can be piped.
    table = result_table(results, uav_of)
    text = json.dumps(document, indent=2) + "\n"
    if args.json_path:
        try:
            write_output(args.json_path, text)
        except OSError as error:
            print(table, file=sys.stderr)
            print_error(f"cannot write {args.json_path}: {error.strerror or error}")
            return EXIT_USER_ERROR
        print(table)
    else:
        print(table, file=sys.stderr)
        sys.stdout.write(text)
    return 0 if all(result.ok for result in results.values()) else EXIT_UPLOAD_FAILED
