"""What the simulator relies on in a received pymavlink message, as a type (pymavlink ships no stubs)."""

from __future__ import annotations

from typing import Any, Protocol


class MavlinkMessage(Protocol):
    """A decoded MAVLink message: a few methods, and its fields as attributes (msg.seq, msg.x, ...)."""

    def get_type(self) -> str: ...

    def get_msgId(self) -> int: ...

    def get_srcSystem(self) -> int: ...

    def get_srcComponent(self) -> int: ...

    def get_msgbuf(self) -> bytearray: ...

    # Which fields exist depends on the message type, known only at run time (pymavlink decodes integer
    # fields as int, float fields as float).
    def __getattr__(self, name: str) -> Any: ...
