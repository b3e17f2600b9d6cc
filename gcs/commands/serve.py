"""`recovery serve [--mavlink URL ...] [--host 127.0.0.1] [--port 8000]`: run the REST service.

Options override the RECOVERY_* environment variables (gcs/core/config.py lists them all). Exit 2 on
invalid settings, and when asked to listen on a non-loopback address without RECOVERY_API_TOKEN.
"""

from __future__ import annotations

import argparse

from pydantic import ValidationError

from gcs.commands.common import EXIT_USER_ERROR, print_error


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "serve",
        help="run the ground-control REST service (OpenAPI docs at /docs)",
        description="Listens to the swarm and the mother over MAVLink, plans recoveries on REST requests, "
        "uploads the missions and tracks the captures. Settings come from RECOVERY_* environment variables; "
        "these options override them.",
    )
    parser.add_argument("--mavlink", action="append", metavar="URL",
                        help="MAVLink link, e.g. udpin:127.0.0.1:14550 or udpout:127.0.0.1:14560; repeatable "
                        "(default RECOVERY_MAVLINK_URLS)")
    parser.add_argument("--host", help="address to listen on (default RECOVERY_HOST, 127.0.0.1)")
    parser.add_argument("--port", type=int, help="port to listen on (default RECOVERY_PORT, 8000)")
    parser.add_argument("--database", metavar="PATH", help="SQLite file (default RECOVERY_DATABASE_PATH)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from gcs.core.config import Settings
    from gcs.main import create_app

    overrides = {}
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
        print_error(f"invalid settings: {error}")
        return EXIT_USER_ERROR
    if not settings.host_is_loopback and settings.api_token is None:
        print_error(f"refusing to listen on {settings.host}, which is not a loopback address, without a token: "
                    "set RECOVERY_API_TOKEN (clients then send 'Authorization: Bearer <token>'), or listen on "
                    "127.0.0.1")
        return EXIT_USER_ERROR
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="info")
    return 0
