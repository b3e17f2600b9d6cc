"""The part of pymavlink's messages that links reads, as types.

pymavlink ships no type information: a message is an instance of a class generated per message type
(MAVLink_heartbeat_message, ...), all derived from MAVLink_message, with the message's fields as plain
attributes. `MavlinkMessage` is what every message offers (its type name and header); the per-type protocols
below name the fields links reads of each type, in the units MAVLink sends them (so mypy catches a misspelt
field). A message is taken as one of them (typing.cast) only where its get_type() has just said it is one:
pymavlink cannot tell a type checker more than that check does.

Fields that are MAVLink 2 extensions (a vehicle may send the message without them, e.g. MISSION_CURRENT's
`total`, every mission message's `mission_type`) are not declared: they are read with getattr and a default.
"""

from __future__ import annotations

from typing import Protocol


class MavlinkMessage(Protocol):
    """Any MAVLink message as pymavlink parses or builds it."""

    def get_type(self) -> str: ...  # e.g. "HEARTBEAT"; "BAD_DATA" for what the parser could not read

    def get_srcSystem(self) -> int: ...

    def get_srcComponent(self) -> int: ...

    def get_seq(self) -> int: ...

    def pack(self, mav: object, force_mavlink1: bool = False) -> bytes: ...  # mav: the sender's MAVLink encoder


class HeartbeatMessage(MavlinkMessage, Protocol):
    type: int  # MAV_TYPE
    autopilot: int  # MAV_AUTOPILOT
    base_mode: int  # MAV_MODE_FLAG bits
    custom_mode: int
    system_status: int  # MAV_STATE


class GlobalPositionIntMessage(MavlinkMessage, Protocol):
    time_boot_ms: int
    lat: int  # degE7
    lon: int  # degE7
    alt: int  # mm above mean sea level
    relative_alt: int  # mm above home
    vx: int  # cm/s north
    vy: int  # cm/s east
    vz: int  # cm/s down
    hdg: int  # cdeg, 65535 when unknown


class VfrHudMessage(MavlinkMessage, Protocol):
    airspeed: float  # m/s, indicated or true as the autopilot reports it
    groundspeed: float  # m/s


class SystemTimeMessage(MavlinkMessage, Protocol):
    time_unix_usec: int  # 0 when the vehicle does not know UTC
    time_boot_ms: int


class SequenceMessage(MavlinkMessage, Protocol):
    """MISSION_CURRENT, MISSION_ITEM_REACHED, MISSION_REQUEST and MISSION_REQUEST_INT: one item's number."""

    seq: int


class MissionAckMessage(MavlinkMessage, Protocol):
    type: int  # MAV_MISSION_RESULT


class MissionCountMessage(MavlinkMessage, Protocol):
    count: int


class MissionItemMessage(MavlinkMessage, Protocol):
    """MISSION_ITEM_INT (x, y in degE7 for positions) or the legacy MISSION_ITEM (x, y in float degrees)."""

    seq: int
    frame: int
    command: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int | float
    y: int | float
    z: float


class CommandAckMessage(MavlinkMessage, Protocol):
    command: int
    result: int  # MAV_RESULT


class StatusTextMessage(MavlinkMessage, Protocol):
    severity: int
    text: str | bytes  # pymavlink gives str, or bytes when the text is not valid UTF-8
