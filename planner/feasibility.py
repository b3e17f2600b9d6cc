"""The interface between stage 1 (time windows) and stage 2 (the recovery order).

A FeasibilityTable says, for each UAV and each sample of the mother's route, whether that UAV can be
at that sample at the time the mother passes it, with the mother's heading, on a path the path layer
can really fly. Scheduling only ever needs this table and the sample times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FeasibilityTable:
    times_s: np.ndarray        # (K,) strictly increasing times at which the mother passes each sample
    feasible: np.ndarray       # (N, K) bool; row order = the problem's UAV order

    def __post_init__(self):
        times = np.asarray(self.times_s, dtype=float)
        feasible = np.asarray(self.feasible, dtype=bool)
        if times.ndim != 1 or feasible.ndim != 2 or feasible.shape[1] != times.size:
            raise ValueError(f"shape mismatch: times {times.shape}, feasible {feasible.shape}")
        if times.size > 1 and not np.all(np.diff(times) > 0):
            raise ValueError("sample times must be strictly increasing")
        times.setflags(write=False)
        feasible.setflags(write=False)
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "feasible", feasible)

    @property
    def uav_count(self) -> int:
        return self.feasible.shape[0]

    @property
    def sample_count(self) -> int:
        return self.times_s.size
