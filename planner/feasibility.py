"""The interface between stage 1 (time windows) and stage 2 (the recovery order).

A FeasibilityTable says, for each UAV and each sample of the mother's route, whether that UAV can be
at that sample at the time the mother passes it, with the mother's heading, on a path the path layer
can really fly. Scheduling only ever needs this table and the sample times.

Windows are stored as runs of consecutive feasible samples, per UAV and in time order. A real window is a
few long runs, so the table costs memory in proportion to the runs, not to N x K: 1000 UAVs over 150 000
route samples fit in a few megabytes, where a dense boolean table would take 150 MB and the index tables
built from it gigabytes.

The service-time rule is decided here, once, for every evaluator (scalar, batch, exact, bounds, local
search): see first_admissible_samples.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

# Two sample times closer than this are the same instant. Sample times are arc_length / speed in float64,
# so "exactly tau later" is only ever exact to a few ulps; this is far below any physical time step and far
# above those ulps (1e-10 s at a million seconds).
TIME_TOLERANCE_S = 1e-9


def first_admissible_samples(
    times_s: np.ndarray, service_time_s: float, sample_step_s: float | None = None, regular_sample_count: int = 0
) -> np.ndarray:
    """For each sample j, the first sample k with t_k >= t_j + tau (K if there is none): where the mother can
    make her next recovery after one at sample j.

    Decided exactly rather than in float64: at the defaults (100 m at 150 m/s, tau = 60 s) t_j + tau lands an
    ulp past the sample exactly tau later in about 5 % of cases, and that sample would be lost.
    * On a regular grid (sample k at k * sample_step_s for k < regular_sample_count) where tau is a whole
      number m of steps, to within TIME_TOLERANCE_S, the answer is j + m: integer offsets, exact whatever
      the size of the times.
    * Otherwise, and past the regular samples, t_k counts as at or after t_j + tau when it is short of it by
      at most TIME_TOLERANCE_S.
    """
    times = np.asarray(times_s, dtype=float)
    admissible = np.searchsorted(times, times + service_time_s - TIME_TOLERANCE_S, side="left").astype(np.int64)
    if sample_step_s is not None and regular_sample_count > 0:
        steps = service_time_s / sample_step_s
        whole = round(steps)
        if whole >= 1 and abs(steps - whole) * sample_step_s <= TIME_TOLERANCE_S:
            shifted = np.arange(regular_sample_count, dtype=np.int64) + whole
            on_grid = shifted < regular_sample_count
            admissible[:regular_sample_count][on_grid] = shifted[on_grid]
    return admissible


def first_sample_at_or_after_epoch(times_s: np.ndarray) -> int:
    """The first sample the mother can use: at or after t_0 = 0 (to within TIME_TOLERANCE_S)."""
    return int(np.searchsorted(np.asarray(times_s, dtype=float), -TIME_TOLERANCE_S, side="left"))


def runs_of_mask(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maximal runs of True in each row of a (rows, K) mask: (runs per row, first sample, last sample)."""
    mask = np.asarray(mask, dtype=bool)
    rows, k_count = mask.shape
    padded = np.zeros((rows, k_count + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    row_of_edge, edge = np.nonzero(np.diff(padded, axis=1))
    # Edges alternate rising (run start) and falling (one past the run end) within each row.
    first, stop = edge[0::2], edge[1::2]
    counts = np.bincount(row_of_edge[0::2], minlength=rows)
    return counts, first.astype(np.int64), (stop - 1).astype(np.int64)


@dataclass(frozen=True)
class FeasibilityTable:
    """Per UAV, the runs of route samples at which it can be recovered.

    Runs of UAV i are rows run_offsets[i]:run_offsets[i+1] of run_first/run_last (inclusive sample
    indices), in time order, disjoint and not touching. sample_step_s and regular_sample_count describe a
    regular sampling (sample k at k * sample_step_s for k < regular_sample_count), which lets the
    service-time rule use integer offsets; None/0 for arbitrary times.
    """

    times_s: npt.NDArray[np.float64]  # (K,) strictly increasing times at which the mother passes each sample
    run_first: npt.NDArray[np.int64]  # (R,)
    run_last: npt.NDArray[np.int64]  # (R,)
    run_offsets: npt.NDArray[np.int64]  # (N+1,)
    sample_step_s: float | None = None
    regular_sample_count: int = 0

    def __post_init__(self) -> None:
        times = np.asarray(self.times_s, dtype=float)
        first = np.asarray(self.run_first, dtype=np.int64)
        last = np.asarray(self.run_last, dtype=np.int64)
        offsets = np.asarray(self.run_offsets, dtype=np.int64)
        if times.ndim != 1 or first.ndim != 1 or first.shape != last.shape or offsets.ndim != 1 or offsets.size < 1:
            raise ValueError(
                f"shape mismatch: times {times.shape}, runs {first.shape} and {last.shape}, offsets {offsets.shape}"
            )
        if times.size > 1 and not np.all(np.diff(times) > 0):
            raise ValueError("sample times must be strictly increasing")
        if offsets[0] != 0 or offsets[-1] != first.size or np.any(np.diff(offsets) < 0):
            raise ValueError("run_offsets must rise from 0 to the number of runs")
        if first.size and (first.min() < 0 or last.max() >= times.size or np.any(last < first)):
            raise ValueError(f"runs must lie within the {times.size} samples, first <= last")
        follows = np.ones(first.size, dtype=bool)  # run r follows run r-1 of the same UAV
        follows[offsets[:-1][offsets[:-1] < first.size]] = False
        if np.any(follows[1:] & (first[1:] <= last[:-1] + 1)):
            raise ValueError("the runs of a UAV must be in time order, disjoint and not touching")
        if not 0 <= self.regular_sample_count <= times.size:
            raise ValueError("regular_sample_count must be within the number of samples")
        for name, array in (("times_s", times), ("run_first", first), ("run_last", last), ("run_offsets", offsets)):
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @staticmethod
    def from_mask(
        times_s: npt.ArrayLike,
        feasible: npt.ArrayLike,
        sample_step_s: float | None = None,
        regular_sample_count: int = 0,
    ) -> FeasibilityTable:
        """From a dense (N, K) boolean table (small tables, tests)."""
        feasible = np.asarray(feasible, dtype=bool)
        times = np.asarray(times_s, dtype=float)
        if feasible.ndim != 2 or feasible.shape[1] != times.size:
            raise ValueError(f"shape mismatch: times {times.shape}, feasible {feasible.shape}")
        counts, first, last = runs_of_mask(feasible)
        return FeasibilityTable(
            times, first, last, np.concatenate(([0], np.cumsum(counts))), sample_step_s, regular_sample_count
        )

    @property
    def uav_count(self) -> int:
        return self.run_offsets.size - 1

    @property
    def sample_count(self) -> int:
        return self.times_s.size

    @property
    def run_count(self) -> int:
        return self.run_first.size

    def runs(self, uav_index: int) -> tuple[np.ndarray, np.ndarray]:
        """(first, last) sample indices of one UAV's runs."""
        lo, hi = self.run_offsets[uav_index], self.run_offsets[uav_index + 1]
        return self.run_first[lo:hi], self.run_last[lo:hi]

    @functools.cached_property
    def _run_uav(self) -> npt.NDArray[np.int64]:
        return np.repeat(np.arange(self.uav_count, dtype=np.int64), np.diff(self.run_offsets))

    @functools.cached_property
    def _run_last_key(self) -> np.ndarray:
        # One sorted key for every run: (UAV, last sample) flattened, so a lookup is one searchsorted.
        return self._run_uav * (self.sample_count + 1) + self.run_last

    def next_feasible(self, uav_index: npt.ArrayLike, sample_index: npt.ArrayLike) -> np.ndarray:
        """First feasible sample of each UAV at or after sample_index (K if none); vectorised, broadcasts.
        sample_index may be K ("after the route")."""
        uav = np.asarray(uav_index, dtype=np.int64)
        sample = np.asarray(sample_index, dtype=np.int64)
        k_count = self.sample_count
        if self.run_count == 0:
            return np.full(np.broadcast(uav, sample).shape, k_count, dtype=np.int64)
        run = np.searchsorted(self._run_last_key, uav * (k_count + 1) + sample, side="left")
        run = np.minimum(run, self.run_count - 1)
        found = (self._run_uav[run] == uav) & (self.run_last[run] >= sample)
        return np.where(found, np.maximum(sample, self.run_first[run]), k_count)

    def run_last_through(self, uav_index: npt.ArrayLike, sample_index: npt.ArrayLike) -> np.ndarray:
        """The last sample of the run holding each (UAV, feasible sample); vectorised. The samples must be
        feasible (from next_feasible, say)."""
        uav = np.asarray(uav_index, dtype=np.int64)
        run = np.searchsorted(self._run_last_key, uav * (self.sample_count + 1) + np.asarray(sample_index), side="left")
        return cast(np.ndarray, self.run_last[run])  # numpy's stubs: indexing by an untyped array is Any

    def is_feasible(self, uav_index: npt.ArrayLike, sample_index: npt.ArrayLike) -> np.ndarray:
        # numpy's stubs type == on arrays as Any; it is a boolean array.
        return cast(np.ndarray, self.next_feasible(uav_index, sample_index) == np.asarray(sample_index))

    @functools.cached_property
    def has_window(self) -> np.ndarray:
        """(N,) whether each UAV has any feasible sample."""
        return _readonly(np.diff(self.run_offsets) > 0)

    @functools.cached_property
    def last_feasible_index(self) -> np.ndarray:
        """(N,) each UAV's last feasible sample, -1 if none."""
        last = np.full(self.uav_count, -1, dtype=np.int64)
        last[self.has_window] = self.run_last[self.run_offsets[1:][self.has_window] - 1]
        return _readonly(last)

    def first_admissible(self, service_time_s: float) -> np.ndarray:
        """first_admissible_samples on this table's sample clock."""
        return first_admissible_samples(self.times_s, service_time_s, self.sample_step_s, self.regular_sample_count)

    def dense_mask(self) -> np.ndarray:
        """The (N, K) boolean table. N x K memory: for small tables and tests, never on the planner's path."""
        mask = np.zeros((self.uav_count, self.sample_count + 1), dtype=np.int8)
        np.add.at(mask, (self._run_uav, self.run_first), 1)
        np.add.at(mask, (self._run_uav, self.run_last + 1), -1)
        return np.cumsum(mask, axis=1)[:, :-1] > 0

    def without_service_near(self, committed_times_s: Iterable[float], service_time_s: float) -> FeasibilityTable:
        """The table without the samples at which a recovery would come within service_time_s of one of the
        mother's committed recoveries (at committed_times_s, outside this problem): she recovers one UAV per
        service time. A sample exactly service_time_s away stays, to within TIME_TOLERANCE_S, as in
        first_admissible_samples."""
        committed = sorted(float(t) for t in committed_times_s)
        if not committed or self.run_count == 0:
            return self
        times = self.times_s
        # Blocked sample index ranges [lo, hi), one per committed recovery: c - tau < t < c + tau.
        blocked = [
            (
                int(np.searchsorted(times, c - service_time_s + TIME_TOLERANCE_S, side="right")),
                int(np.searchsorted(times, c + service_time_s - TIME_TOLERANCE_S, side="left")),
            )
            for c in committed
        ]
        firsts: list[int] = []
        lasts: list[int] = []
        counts: list[int] = []
        for uav in range(self.uav_count):
            count = 0
            for run in range(int(self.run_offsets[uav]), int(self.run_offsets[uav + 1])):
                pieces = [(int(self.run_first[run]), int(self.run_last[run]))]
                for lo, hi in blocked:
                    pieces = [
                        piece
                        for first, last in pieces
                        for piece in ((first, min(last, lo - 1)), (max(first, hi), last))
                        if piece[0] <= piece[1]
                    ]
                firsts.extend(first for first, _ in pieces)
                lasts.extend(last for _, last in pieces)
                count += len(pieces)
            counts.append(count)
        return FeasibilityTable(
            times,
            np.array(firsts, dtype=np.int64),
            np.array(lasts, dtype=np.int64),
            np.concatenate(([0], np.cumsum(counts, dtype=np.int64))),
            self.sample_step_s,
            self.regular_sample_count,
        )

    def rows(self, uav_indices: Iterable[int]) -> FeasibilityTable:
        """The table of a subset of the UAVs, in the order given."""
        indices = [int(i) for i in uav_indices]
        pieces = [np.arange(self.run_offsets[i], self.run_offsets[i + 1]) for i in indices]
        picked = np.concatenate(pieces) if pieces else np.empty(0, dtype=np.int64)
        counts = [piece.size for piece in pieces]
        return FeasibilityTable(
            self.times_s,
            self.run_first[picked],
            self.run_last[picked],
            np.concatenate(([0], np.cumsum(counts, dtype=np.int64))),
            self.sample_step_s,
            self.regular_sample_count,
        )


def _readonly(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array
