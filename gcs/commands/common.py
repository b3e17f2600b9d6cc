"""Small helpers shared by the command modules: argument types and error printing."""

from __future__ import annotations

import argparse
import math
import sys
from typing import TypeAlias

# What `register(subparsers)` receives: argparse's subparser action (a private class, generic only in its
# stubs, hence the string).
Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"

# Exit code of every subcommand for a user error (bad input, refused request), as argparse uses.
EXIT_USER_ERROR = 2


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def print_error(message: str) -> None:
    print(f"recovery: error: {message}", file=sys.stderr)
