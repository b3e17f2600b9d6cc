"""`recovery serve [--mavlink URL ...] [--host 127.0.0.1] [--port 8000]`: run the REST service.

Options override the RECOVERY_* environment variables (gcs/core/config.py lists them all). Exit 2, with
one line on stderr, on invalid settings, when asked to listen on a non-loopback address without
RECOVERY_API_TOKEN, on a MAVLink URL that no link can open, on a database that cannot be written, and on
a Dask scheduler (RECOVERY_PLANNING_EXECUTOR=dask) that cannot be reached. Those last three are checked
here, before the service starts: found in its start-up instead, they end in a traceback from uvicorn.
"""

from __future__ import annotations

import argparse
import os
import socket
import sqlite3
from pathlib import Path as FilePath
from typing import Any

from pydantic import ValidationError

from gcs.commands.common import EXIT_USER_ERROR, Subparsers, print_error

URL_FORMS = "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial device such as /dev/ttyUSB0,57600"
_NETWORK_SCHEMES = ("udpin", "udpout", "udp", "tcp", "tcpin")
# How long the database check waits for another process's lock before calling the database locked.
_DATABASE_LOCK_TIMEOUT_S = 2.0
# How long the Dask scheduler check waits for the scheduler to accept a connection.
_DASK_CONNECT_TIMEOUT_S = 5.0


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "serve",
        help="run the ground-control REST service (OpenAPI docs at /docs)",
        description="Listens to the swarm and the mother over MAVLink, plans recoveries on REST requests, "
        "uploads the missions and tracks the captures. Settings come from RECOVERY_* environment variables; "
        "these options override them.",
    )
    parser.add_argument(
        "--mavlink",
        action="append",
        metavar="URL",
        help="MAVLink link, e.g. udpin:127.0.0.1:14550 or udpout:127.0.0.1:14560; repeatable "
        "(default RECOVERY_MAVLINK_URLS)",
    )
    parser.add_argument("--host", help="address to listen on (default RECOVERY_HOST, 127.0.0.1)")
    parser.add_argument("--port", type=int, help="port to listen on (default RECOVERY_PORT, 8000)")
    parser.add_argument("--database", metavar="PATH", help="SQLite file (default RECOVERY_DATABASE_PATH)")
    parser.set_defaults(func=run)


def settings_problems(error: ValidationError) -> str:
    """pydantic's multi-line report as one line: 'RECOVERY_PORT: Input should be ...; ...'."""
    parts = []
    for detail in error.errors():
        names = [str(part) for part in detail.get("loc", ())]
        variable = "RECOVERY_" + "_".join(names).upper() if names else "settings"
        message = detail.get("msg", "invalid").removeprefix("Value error, ")
        parts.append(f"{variable}: {message}")
    return "; ".join(parts)


def mavlink_url_problem(url: str) -> str | None:
    """Why no MAVLink link could be opened on `url`, or None when it looks openable.

    Network URLs need a resolvable host and a port in 0..65535; a udpin URL must also be bindable here.
    Anything else is taken for a serial device, which must exist and must not be a regular file (pymavlink
    would replay a regular file as a log instead of talking to a vehicle).
    """
    text = url.strip()
    for scheme in _NETWORK_SCHEMES:
        if text.startswith(f"{scheme}://"):
            text = f"{scheme}:{text[len(scheme) + 3 :]}"
    scheme, _, rest = text.partition(":")
    if scheme in _NETWORK_SCHEMES:
        host, _, port_text = rest.rpartition(":")
        if not host or not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
            return f"MAVLink URL {url!r}: expected {scheme}:HOST:PORT with a port in 0..65535"
        try:
            socket.getaddrinfo(host, int(port_text))
        except (socket.gaierror, UnicodeError) as error:
            return f"MAVLink URL {url!r}: unknown host {host!r} ({error})"
        if scheme in ("udpin", "udp"):
            return _udp_bind_problem(url, host, int(port_text))
        return None
    device, _, baud = text.partition(",")
    if baud and not baud.isdigit():
        return f"MAVLink URL {url!r}: the baud rate {baud!r} is not a number"
    if not device.startswith(("/", "COM")):
        return f"MAVLink URL {url!r} is not one of {URL_FORMS}"
    if not os.path.exists(device):
        return f"MAVLink URL {url!r}: the serial device {device} does not exist"
    if os.path.isfile(device):
        return f"MAVLink URL {url!r}: {device} is a regular file, not a serial device"
    return None


def _udp_bind_problem(url: str, host: str, port: int) -> str | None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as pymavlink's udpin socket does
        probe.bind((host, port))
    except OSError as error:
        return f"MAVLink URL {url!r}: cannot listen on {host}:{port}: {error.strerror or error}"
    finally:
        probe.close()
    return None


def database_problem(path: str) -> str | None:
    """Why the service could not keep its records in `path`, or None when it can write there.

    Takes SQLite's write lock once (BEGIN IMMEDIATE, then ROLLBACK): that fails on a read-only file or
    directory and on a database another process holds locked, and writes nothing.
    """
    if path == ":memory:":
        return None
    parent = FilePath(path).parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return f"cannot create the database directory {str(parent)!r}: {error.strerror or error}"
    if FilePath(path).is_dir():
        return f"the database path {path!r} is a directory; give a file name, e.g. {path.rstrip('/')}/recovery.sqlite3"
    try:
        connection = sqlite3.connect(path, timeout=_DATABASE_LOCK_TIMEOUT_S)
        try:
            connection.execute("BEGIN IMMEDIATE")
            connection.rollback()
        finally:
            connection.close()
    except sqlite3.Error as error:
        return (
            f"cannot write the database {path!r}: {error} (the directory and the file must be writable by "
            f"uid {os.getuid()}, and no other process may hold the database locked)"
        )
    return None


def dask_scheduler_problem(address: str) -> str | None:
    """Why the service could not send its plans to the Dask scheduler at `address` (tcp://HOST:PORT, as
    Settings checked it), or None when it accepts a connection."""
    host, _, port = address.removeprefix("tcp://").rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=_DASK_CONNECT_TIMEOUT_S):
            return None
    except OSError as error:
        return (
            f"RECOVERY_PLANNING_EXECUTOR=dask: cannot reach the Dask scheduler RECOVERY_DASK_SCHEDULER={address} "
            f"({error.strerror or error}); start it (`dask scheduler`, and `dask worker {address}`), or plan "
            "locally with RECOVERY_PLANNING_EXECUTOR=process"
        )


def run(args: argparse.Namespace) -> int:
    from gcs.core.config import Settings

    overrides: dict[str, Any] = {}  # strings and the port (an int): Settings validates each
    if args.mavlink:
        overrides["mavlink_urls"] = ",".join(args.mavlink)
    if args.host:
        overrides["host"] = args.host
    if args.port is not None:
        overrides["port"] = args.port
    if args.database:
        overrides["database_path"] = args.database
    try:
        settings = Settings(**overrides)
    except ValidationError as error:
        print_error(f"invalid settings: {settings_problems(error)}")
        return EXIT_USER_ERROR
    if not settings.host_is_loopback and settings.api_token is None:
        print_error(
            f"refusing to listen on {settings.host}, which is not a loopback address, without a token: "
            "set RECOVERY_API_TOKEN (clients then send 'Authorization: Bearer <token>'), or listen on "
            "127.0.0.1"
        )
        return EXIT_USER_ERROR
    for url in settings.mavlink_url_list:
        problem = mavlink_url_problem(url)
        if problem is not None:
            print_error(problem)
            return EXIT_USER_ERROR
    problem = database_problem(settings.database_path)
    if problem is None and settings.planning_executor == "dask":
        problem = dask_scheduler_problem(settings.dask_scheduler)
    if problem is not None:
        print_error(problem)
        return EXIT_USER_ERROR

    import logging

    import uvicorn

    from gcs.core.logs import logging_config
    from gcs.main import create_app

    logging.captureWarnings(True)  # warnings go to the log (the py.warnings logger), in its format

    # A request still running at SIGTERM (a long plan) must not hold the shutdown past the uploads' own grace.
    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        log_level="info",
        log_config=logging_config(settings.log_format),  # RECOVERY_LOG_FORMAT: text, or JSON lines
        timeout_graceful_shutdown=int(settings.upload_shutdown_timeout_s) + 5,
    )
    return 0
