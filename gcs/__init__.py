"""The ground side: the JSON formats, the `recovery` command line and the REST service."""

from __future__ import annotations

from importlib import metadata

DISTRIBUTION = "swarm-recovery"


def package_version() -> str:
    """The installed distribution's version (pyproject.toml is its one source), read when asked."""
    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return "unknown (not installed; run `pip install -e .`)"
