"""The one place that imports pymavlink, so every user gets the same MAVLink 2 dialect.

Why an environment variable: pymavlink picks MAVLink 1 or 2 when `mavutil` is first imported, by
reading MAVLINK20 from the environment. Signing (and the extension fields of MISSION_ITEM_INT etc.)
only exist in MAVLink 2, so MAVLINK20=1 must be set before that first import. This module sets it
only if the caller has not set it, and only when one of the getters is called: importing this module
has no side effect at all.

The dialect is whatever mavutil itself selected (pymavlink 2.4.50 defaults to "all", a superset of
common.xml and ardupilotmega.xml; MAVLINK_DIALECT overrides it). Returning mavutil's own module keeps
one set of message classes in the process, so messages from a mavutil connection and from a bare
parser compare alike, and ArduPilot-flavoured messages (MAVProxy) decode instead of being unknown.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType
from typing import Any

# pymavlink ships no type information. Its objects that links holds on to are named by these aliases, which say
# what they are without claiming to know their interface: a connection (mavutil.mavfile: mavudp, mavtcp,
# mavserial) and a parser/encoder (the dialect's MAVLink class). Messages are typed in links.mavlink_messages.
PymavlinkConnection = Any
PymavlinkParser = Any


def _ensure_mavlink2() -> None:
    os.environ.setdefault("MAVLINK20", "1")


def get_mavutil() -> ModuleType:
    """pymavlink.mavutil, imported with MAVLink 2 enabled."""
    _ensure_mavlink2()
    return importlib.import_module("pymavlink.mavutil")


def get_dialect() -> ModuleType:
    """The MAVLink 2 dialect module mavutil uses (message classes, enums, MAVLink parser/encoder)."""
    dialect: ModuleType = get_mavutil().mavlink
    return dialect


def get_mavwp() -> ModuleType:
    """pymavlink.mavwp (waypoint file loader), imported with MAVLink 2 enabled."""
    _ensure_mavlink2()
    return importlib.import_module("pymavlink.mavwp")
