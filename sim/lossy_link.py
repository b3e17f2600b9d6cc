"""A seeded lossy-link shim for tests: drops, duplicates and delays datagrams on the simulator's side.

Applied per direction to whole UDP datagrams (one MAVLink frame each, as the simulator sends them).
The same seed gives the same fate to the same sequence of datagrams.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class LossSettings:
    drop_fraction: float = 0.0
    duplicate_fraction: float = 0.0
    delay_fraction: float = 0.0
    delay_s: float = 0.2
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop_fraction", "duplicate_fraction", "delay_fraction"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        if self.delay_s < 0:
            raise ValueError(f"delay_s must be >= 0, got {self.delay_s}")

    @property
    def is_lossless(self) -> bool:
        return self.drop_fraction == 0 and self.duplicate_fraction == 0 and self.delay_fraction == 0


@dataclass(frozen=True, slots=True)
class Delivery:
    release_time_s: float
    datagram: bytes


class LossyLink:
    def __init__(self, settings: LossSettings, stream: int = 0):
        self.settings = settings
        # One independent, reproducible stream per direction/link.
        self._rng = np.random.default_rng([settings.seed, stream])
        self.dropped = 0
        self.duplicated = 0
        self.delayed = 0

    def deliveries(self, datagram: bytes, now_s: float) -> list[Delivery]:
        """What becomes of one datagram: nothing, once, or twice, each at a release time."""
        settings = self.settings
        if settings.is_lossless:
            return [Delivery(now_s, datagram)]
        draws = self._rng.random(3)
        if draws[0] < settings.drop_fraction:
            self.dropped += 1
            return []
        release = now_s
        if draws[1] < settings.delay_fraction:
            self.delayed += 1
            release = now_s + settings.delay_s
        out = [Delivery(release, datagram)]
        if draws[2] < settings.duplicate_fraction:
            self.duplicated += 1
            out.append(Delivery(release, datagram))
        return out
