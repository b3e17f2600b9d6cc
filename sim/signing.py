"""MAVLink 2 signature checks on the simulated autopilots' side (https://mavlink.io/en/guide/message_signing.html).

A signed frame ends with a 13-byte block: the link id (1 byte), a timestamp (6 bytes, little-endian, in
10 us ticks since 2015-01-01) and the signature (6 bytes), the first 48 bits of
SHA-256(key + the frame up to and including the timestamp).

Replays are refused per stream, as the spec says: a stream is (sender system id, sender component id,
link id), and a receiving system keeps the newest timestamp it accepted on each. A frame whose timestamp
is not newer than its stream's is a replay, whichever UDP address it comes from. A stream not seen yet is
accepted when its timestamp is at most one minute behind the receiver's clock.

Why not pymavlink's own check: it keeps that state in each parser, and the endpoint had one parser per
UDP address, so a frame replayed from another address was a "new stream" and accepted. pymavlink also
stores a stream's timestamp before it checks the signature, so one forged frame with a far-future
timestamp would lock the real sender out. Here the state changes only after the signature is verified.
"""

from __future__ import annotations

import hashlib
import hmac
import time
from collections.abc import Callable
from dataclasses import dataclass

SIGNATURE_BLOCK_BYTES = 13
_SIGNATURE_BYTES = 6
# Signing timestamps count 10 us ticks since 2015-01-01 00:00 UTC.
SIGNING_EPOCH_UNIX_S = 1420070400
TICKS_PER_S = 100_000
# The spec: a new stream's first timestamp may be at most one minute behind the receiver's clock.
NEW_STREAM_MAX_AGE_TICKS = 60 * TICKS_PER_S
MAVLINK_IFLAG_SIGNED = 0x01
_MAVLINK2_MAGIC = 0xFD


def signing_timestamp_now() -> int:
    """The current time as a signing timestamp (10 us ticks since 2015-01-01)."""
    return int((max(time.time(), SIGNING_EPOCH_UNIX_S) - SIGNING_EPOCH_UNIX_S) * TICKS_PER_S)


@dataclass(frozen=True, slots=True)
class Signature:
    """The signature block of one received frame."""

    link_id: int
    timestamp: int  # 10 us ticks since 2015-01-01
    signature: bytes


def signature_of(frame: bytes | bytearray) -> Signature | None:
    """The signature block of a whole MAVLink 2 frame, or None when the frame is not signed."""
    if len(frame) < 10 + 2 + SIGNATURE_BLOCK_BYTES or frame[0] != _MAVLINK2_MAGIC:
        return None
    if not frame[2] & MAVLINK_IFLAG_SIGNED:
        return None
    block = frame[-SIGNATURE_BLOCK_BYTES:]
    return Signature(block[0], int.from_bytes(block[1:7], "little"), bytes(block[7:]))


def signature_matches(frame: bytes | bytearray, key: bytes) -> bool:
    """True when a signed frame's 48-bit signature is the one `key` gives (constant-time compare)."""
    expected = hashlib.sha256(key + bytes(frame[:-_SIGNATURE_BYTES])).digest()[:_SIGNATURE_BYTES]
    return hmac.compare_digest(expected, bytes(frame[-_SIGNATURE_BYTES:]))


class ReplayGuard:
    """One receiving system's replay state: the newest accepted timestamp of each stream.

    Give every simulated autopilot its own guard: each is a MAVLink system of its own, and a ground
    station's timestamps are only increasing per receiver (messages to two vehicles on two sockets may
    be read in either order).
    """

    def __init__(self, clock_ticks: Callable[[], int] = signing_timestamp_now):
        self._clock_ticks = clock_ticks
        self._newest_by_stream: dict[tuple[int, int, int], int] = {}
        self._newest_accepted = 0

    def admit(self, source_system: int, source_component: int, signature: Signature) -> bool:
        """Record and accept a verified frame's timestamp, or refuse it as a replay (False).

        Call only after the signature itself was verified, so a forged frame can never move the state.
        """
        stream = (source_system, source_component, signature.link_id)
        newest = self._newest_by_stream.get(stream)
        if newest is not None:
            if signature.timestamp <= newest:
                return False
        else:
            local_ticks = max(self._clock_ticks(), self._newest_accepted)
            if signature.timestamp + NEW_STREAM_MAX_AGE_TICKS < local_ticks:
                return False
        self._newest_by_stream[stream] = signature.timestamp
        self._newest_accepted = max(self._newest_accepted, signature.timestamp)
        return True

    def stream_count(self) -> int:
        return len(self._newest_by_stream)
