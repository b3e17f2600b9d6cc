"""`recovery replay FILE.tlog [FILE ...] --mavlink URL [--speedup X]`: a recorded flight as a MAVLink source.

Sends the vehicles' frames of telemetry logs (the service's RECOVERY_TLOG_DIR files, MAVProxy's or
QGroundControl's .tlog) over a MAVLink link at their recorded pace, so the service, MAVProxy or
QGroundControl can be shown the flight again. The ground stations' own frames in the log are not re-sent
(links.tlog_replay says why). Several files play one after the other (the parts of a rotated log, oldest
first). Every file is checked whole before anything is sent; a damaged one is refused, naming the file and
the byte. A replay answers no mission transfer or command: such requests are reported on stderr, once each.

Exit 0 after the last frame, 2 on a user error (a missing or damaged file, a bad URL, no peer in time).
"""

from __future__ import annotations

import argparse
import sys

from gcs.commands.common import EXIT_USER_ERROR, Subparsers, positive_float, print_error
from links.tlog import TlogError
from links.tlog_replay import ReplayError, replay_tlogs


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="replay recorded telemetry logs (.tlog) as a MAVLink source",
        description="Re-sends the vehicles' frames of .tlog files over a MAVLink link with their recorded "
        "timing (divided by --speedup): a recorded flight for the service, MAVProxy or QGroundControl.",
    )
    parser.add_argument("files", nargs="+", metavar="FILE.tlog", help="telemetry logs, played in this order")
    parser.add_argument(
        "--mavlink",
        required=True,
        metavar="URL",
        help="where to send: udpout:HOST:PORT (a ground station listening with udpin), udpin:HOST:PORT (one "
        "sending to us with udpout), tcpin:HOST:PORT (one connecting with tcp)",
    )
    parser.add_argument(
        "--speedup", type=positive_float, default=1.0, help="recorded seconds per replayed second (default 1)"
    )
    parser.add_argument(
        "--peer-timeout-s",
        type=positive_float,
        default=30.0,
        help="with udpin or tcpin, how long to wait for the ground station (default 30)",
    )
    parser.set_defaults(func=run)


def _notice(text: str) -> None:
    print(f"recovery replay: {text}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    try:
        result = replay_tlogs(
            args.files, args.mavlink, speedup=args.speedup, peer_timeout_s=args.peer_timeout_s, on_notice=_notice
        )
    except (TlogError, ReplayError) as error:
        print_error(str(error))
        return EXIT_USER_ERROR
    skipped = ""
    if result.frames_skipped:
        stations = ", ".join(f"{system}/{component}" for system, component in sorted(result.summary.ground_stations))
        skipped = f", {result.frames_skipped} of ground stations ({stations}) not re-sent"
    _notice(f"replayed {result.frames_sent} frames in {result.wall_s:.1f} s{skipped}")
    return 0
