"""`recovery replay FILE.tlog [FILE ...] --mavlink URL [--speedup X] [--linger-s S]`: a recorded flight as a
MAVLink source.

Sends the vehicles' frames of telemetry logs (the service's RECOVERY_TLOG_DIR files, MAVProxy's or
QGroundControl's .tlog) over a MAVLink link at their recorded pace, so the service, MAVProxy or
QGroundControl can be shown the flight again. The ground stations' own frames in the log are not re-sent
(links.tlog_replay says why). Several files play one after the other (the parts of a rotated log, oldest
first). Every file is checked whole before anything is sent; a damaged one is refused, naming the file and
the byte. A replay answers mission downloads with the missions downloaded in the log (links.tlog_missions), and
nothing else: uploads, commands and downloads of a mission not in the log are reported on stderr, once each.
`--linger-s` keeps answering downloads after the last frame, so a ground station can plan on the replayed state.

Ctrl-C (SIGINT) ends the replay or its linger, with the usual summary line. Exit 0 after the last frame (linger
included), 130 when stopped before it, 2 on a user error (a missing or damaged file, a bad URL, no peer in time).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
from collections.abc import Iterator

from gcs.commands.common import EXIT_USER_ERROR, Subparsers, finite_float, positive_float, print_error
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
    parser.add_argument(
        "--linger-s",
        type=_linger_s,
        default=0.0,
        help="after the last frame, keep answering mission downloads this long (default 0; Ctrl-C ends it): "
        "for a ground station that plans on the replayed state",
    )
    parser.set_defaults(func=run)


def _linger_s(text: str) -> float:
    value = finite_float(text)
    if not 0 <= value <= 86_400:
        raise argparse.ArgumentTypeError(f"must be between 0 and 86400 seconds, got {text!r}")
    return value


def _notice(text: str) -> None:
    print(f"recovery replay: {text}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def _stop_on_interrupt(stop: threading.Event) -> Iterator[None]:
    """SIGINT sets `stop` (the replay ends cleanly, its summary printed) instead of raising KeyboardInterrupt.
    Only the main thread can take signals: elsewhere Ctrl-C keeps its default meaning."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda _signal, _frame: stop.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def run(args: argparse.Namespace) -> int:
    stop = threading.Event()
    try:
        with _stop_on_interrupt(stop):
            result = replay_tlogs(
                args.files,
                args.mavlink,
                speedup=args.speedup,
                peer_timeout_s=args.peer_timeout_s,
                stop=stop,
                on_notice=_notice,
                linger_s=args.linger_s,
            )
    except (TlogError, ReplayError) as error:
        print_error(str(error))
        return EXIT_USER_ERROR
    skipped = ""
    if result.frames_skipped:
        stations = ", ".join(f"{system}/{component}" for system, component in sorted(result.summary.ground_stations))
        skipped = f", {result.frames_skipped} of ground stations ({stations}) not re-sent"
    answers = f", {result.answers_sent} frames in answer to mission downloads" if result.answers_sent else ""
    if result.stopped:
        _notice(f"stopped after {result.frames_sent} of the log's frames in {result.wall_s:.1f} s{skipped}{answers}")
        raise KeyboardInterrupt  # the CLI's exit for an interrupted command
    _notice(f"replayed {result.frames_sent} frames in {result.wall_s:.1f} s{skipped}{answers}")
    return 0
