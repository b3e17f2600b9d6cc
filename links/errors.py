"""links' error family: every error links raises on purpose derives from `LinksError`.

Each error also keeps the builtin base it always had (ValueError for bad input, RuntimeError for a link or a
vehicle that fails, LookupError for an unknown vehicle), so callers that catch those keep working; a caller that
wants "anything links refused" catches LinksError.
"""

from __future__ import annotations


class LinksError(Exception):
    """Base of the errors links raises: MAVLink connections, geodesy, encoding, files, transfers, telemetry."""
