"""The `recovery` command line. Each subcommand lives in its own module under gcs/commands/.

A command module defines `register(subparsers)`, which adds its parser and sets `func` (a callable
taking the parsed args and returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from gcs import package_version

# Subcommand modules, in the order `recovery --help` lists them.
COMMAND_MODULES = (
    "gcs.commands.path",
    "gcs.commands.plan",
    "gcs.commands.sim",
    "gcs.commands.serve",
    "gcs.commands.mission",
    "gcs.commands.upload",
    "gcs.commands.replay",
    "gcs.commands.study",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="recovery", description="Aerial recovery of a UAV swarm by a mother aircraft")
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


# The shell's convention for a command ended by Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 130


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("recovery: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
