"""Neighbourhood moves on a recovery order, and their objective computed incrementally, a batch at a time.

Every move rewrites one contiguous range [first, last] of the sequence and leaves the rest in place:

* SWAP exchanges the UAVs at first and last (pairwise swap);
* ROTATE shifts the range left by `shift`, wrapping: shift 1 moves the UAV at first to last, shift w-1 (w the
  range's width) the UAV at last to first (insertion), shift L or w-L moves a block of L (or-opt);
* REVERSE reverses it (2-opt on the order).

Eq. 7 is a walk whose state is "the sample of the last recovery", so a neighbour's walk equals the current
order's up to `first`, and is simulated from there. Once it is past `last`, the neighbour visits the same UAVs
as the current order, so the moment its state equals the current walk's at the same position the rest of the
walk is the current one's (it has "resynchronised") and need not be simulated. Moves are walked in lockstep,
vectorised over the batch, each dropping out when it resynchronises or reaches the end. A batch costs about
the sum of the moves' widths and resynchronisation lengths, not M x N.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from planner.schedule import BatchEvaluator

SWAP, ROTATE, REVERSE = 0, 1, 2


@dataclass(frozen=True)
class Moves:
    """M moves, as parallel arrays."""

    kind: np.ndarray  # (M,) SWAP, ROTATE or REVERSE
    first: np.ndarray  # (M,) first position of the range
    last: np.ndarray  # (M,) last position of the range (inclusive)
    shift: np.ndarray  # (M,) ROTATE's left shift, 0 otherwise

    def __len__(self) -> int:
        return self.kind.size

    def take(self, index: np.ndarray) -> Moves:
        return Moves(self.kind[index], self.first[index], self.last[index], self.shift[index])

    @staticmethod
    def concatenate(parts: list[Moves]) -> Moves:
        if not parts:
            return _moves(np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), SWAP)
        return Moves(
            *(np.concatenate([getattr(p, name) for p in parts]) for name in ("kind", "first", "last", "shift"))
        )

    def source_positions(self, position: np.ndarray) -> np.ndarray:
        """Where in the current sequence the UAV at `position` of each neighbour comes from."""
        first, last = self.first, self.last
        width = last - first + 1
        inside = (position >= first) & (position <= last)
        swapped = np.where(position == first, last, np.where(position == last, first, position))
        rotated = first + (position - first + self.shift) % np.maximum(width, 1)
        reversed_ = first + last - position
        moved = np.where(self.kind == SWAP, swapped, np.where(self.kind == ROTATE, rotated, reversed_))
        return np.where(inside, moved, position)

    def apply(self, sequence: np.ndarray, index: int) -> np.ndarray:
        """The neighbour made by move `index`."""
        one = self.take(np.array([index]))
        positions = np.arange(sequence.size)
        return cast(np.ndarray, sequence[one.source_positions(positions)])  # numpy's stubs: indexing is Any


def _moves(first: np.ndarray, last: np.ndarray, kind: int, shift: np.ndarray | None = None) -> Moves:
    first = np.asarray(first, dtype=np.int64)
    return Moves(
        np.full(first.size, kind, dtype=np.int8),
        first,
        np.asarray(last, dtype=np.int64),
        np.zeros(first.size, dtype=np.int64) if shift is None else np.asarray(shift, dtype=np.int64),
    )


def _ranges(uav_count: int, min_width: int, max_distance: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Every (first, last) with min_width <= last - first + 1 and last - first <= max_distance."""
    reach = uav_count - 1 if max_distance is None else min(max_distance, uav_count - 1)
    if uav_count < min_width or reach < min_width - 1:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    first, gap = np.meshgrid(np.arange(uav_count), np.arange(min_width - 1, reach + 1), indexing="ij")
    last = first + gap
    keep = last < uav_count
    return first[keep], last[keep]


def swap_moves(uav_count: int, max_distance: int | None = None) -> Moves:
    """Every pairwise swap (positions at most max_distance apart)."""
    return _moves(*_ranges(uav_count, 2, max_distance), SWAP)


def insertion_moves(uav_count: int, max_distance: int | None = None) -> Moves:
    """Every move of one UAV to another position, both ways (adjacent ones are swaps, so left out)."""
    first, last = _ranges(uav_count, 3, max_distance)
    width = last - first + 1
    return Moves.concatenate([_moves(first, last, ROTATE, np.ones_like(first)), _moves(first, last, ROTATE, width - 1)])


def block_moves(uav_count: int, block_lengths: Sequence[int] = (2, 3), max_distance: int | None = None) -> Moves:
    """Or-opt: a block of consecutive UAVs moved at least two places, either way, keeping its order. (A
    rotation by s of a range of width w moves its first s UAVs to its end, i.e. its last w - s to its front.)"""
    firsts, lasts, shifts = [], [], []
    for block in block_lengths:
        first, last = _ranges(uav_count, block + 2, max_distance)
        width = last - first + 1
        firsts += [first, first]
        lasts += [last, last]
        shifts += [np.full_like(first, block), width - block]
    if not firsts:
        return Moves.concatenate([])
    unique = np.unique(np.stack([np.concatenate(firsts), np.concatenate(lasts), np.concatenate(shifts)]), axis=1)
    return _moves(unique[0], unique[1], ROTATE, unique[2])


def reversal_moves(uav_count: int, max_distance: int | None = None) -> Moves:
    """2-opt on the order: every range of three or more reversed (two is a swap)."""
    return _moves(*_ranges(uav_count, 3, max_distance), REVERSE)


class OrderWalk:
    """The current order's Eq. 7 walk, and the objective of neighbours computed from it.

    The sequence is a permutation of the table's rows; or, built with `stepped`, any sequence of rows (one
    mother's share of the swarm, planner.fleet_search), whose neighbours' counts and final states
    (final_after_moves, final_after_edits) are what matter there, not this J.
    """

    def __init__(self, evaluator: BatchEvaluator, sequence: np.ndarray, states: np.ndarray | None = None):
        self.evaluator = evaluator
        self.sequence = np.asarray(sequence, dtype=np.int64)
        if states is None:
            states = evaluator.states(self.sequence[None, :])[:, 0]
        self.states = states  # (N+1,): state before each position
        self.recovered_before = np.concatenate(([0], np.cumsum(states[1:] != states[:-1])))
        self.objective = float(evaluator.objective_of(self.recovered_before[-1], states[-1]))

    @staticmethod
    def stepped(evaluator: BatchEvaluator, sequence: np.ndarray) -> OrderWalk:
        """The walk of any sequence of rows (not necessarily all of them), stepped one UAV at a time."""
        sequence = np.asarray(sequence, dtype=np.int64)
        states = np.empty(sequence.size + 1, dtype=np.int64)
        states[0] = evaluator.start_state
        for position, uav in enumerate(sequence.tolist()):
            states[position + 1] = int(evaluator.next_states(np.array([uav]), np.array([states[position]]))[0])
        return OrderWalk(evaluator, sequence, states)

    @property
    def recovered_count(self) -> int:
        return int(self.recovered_before[-1])

    def evaluate(self, moves: Moves) -> np.ndarray:
        """(M,) J of each neighbour, exactly as BatchEvaluator would compute it for the whole sequence."""
        return self.evaluator.objective_of(*self.final_after_moves(moves))

    def final_after_edits(
        self, first: np.ndarray, inserted: np.ndarray, resume: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(recovered count, final state) of each edited sequence: positions [0, first) kept, then the UAV
        `inserted` (none where -1), then the sequence from position `resume` on. Deleting position p is
        (p, -1, p + 1); inserting u before position q is (q, u, q); replacing position p by u is (p, u, p + 1).
        Walked in lockstep, each edit dropping out once its state equals the current walk's again."""
        n = self.sequence.size
        first = np.asarray(first, dtype=np.int64)
        inserted = np.asarray(inserted, dtype=np.int64)
        count = first.size
        final_count = np.empty(count, dtype=np.int64)
        final_state = np.empty(count, dtype=np.int64)
        state = self.states[first]
        recovered = self.recovered_before[first].copy()
        with_insert = inserted >= 0
        if with_insert.any():
            stepped = self.evaluator.next_states(inserted[with_insert], state[with_insert])
            recovered[with_insert] += stepped != state[with_insert]
            state = state.copy()
            state[with_insert] = stepped
        ids = np.arange(count)
        position = np.asarray(resume, dtype=np.int64).copy()
        while ids.size:
            resynced = (position < n) & (state == self.states[np.minimum(position, n)])
            ended = position >= n
            done = resynced | ended
            if done.any():
                done_ids = ids[done]
                tail = self.recovered_before[-1] - self.recovered_before[np.minimum(position[done], n)]
                final_state[done_ids] = np.where(resynced[done], self.states[-1], state[done])
                final_count[done_ids] = recovered[done] + np.where(resynced[done], tail, 0)
                keep = ~done
                ids, position, state, recovered = ids[keep], position[keep], state[keep], recovered[keep]
            if not ids.size:
                break
            new_state = self.evaluator.next_states(self.sequence[position], state)
            recovered = recovered + (new_state != state)
            state = new_state
            position = position + 1
        return final_count, final_state

    def final_after_moves(self, moves: Moves) -> tuple[np.ndarray, np.ndarray]:
        """(M,) recovered count and final state of each neighbour."""
        n = self.sequence.size
        count = len(moves)
        final_count = np.empty(count, dtype=np.int64)
        final_state = np.empty(count, dtype=np.int64)
        ids = np.arange(count)
        active = moves
        position = moves.first.copy()
        state = self.states[position]
        recovered = self.recovered_before[position]
        while ids.size:
            uav = self.sequence[active.source_positions(position)]
            new_state = self.evaluator.next_states(uav, state)
            recovered = recovered + (new_state != state)
            state = new_state
            after = position + 1
            resynced = (position >= active.last) & (state == self.states[after])
            ended = after == n
            done = resynced | ended
            if done.any():
                done_ids = ids[done]
                final_state[done_ids] = np.where(resynced[done], self.states[-1], state[done])
                tail = self.recovered_before[-1] - self.recovered_before[after[done]]
                final_count[done_ids] = recovered[done] + np.where(resynced[done], tail, 0)
                keep = ~done
                ids, position, state, recovered = ids[keep], after[keep], state[keep], recovered[keep]
                active = active.take(keep)
            else:
                position = after
        return final_count, final_state
