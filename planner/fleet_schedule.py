"""Several mothers: what an assignment and an order per mother yield (Eq. 7 per mother) and what it is worth.

Every UAV is offered to exactly one mother, in that mother's order. Each mother applies the paper's Eq. 7 to
her own sequence on her own windows, with her own service time tau_m: a UAV feasible at its turn IS recovered,
at its earliest feasible sample at least tau_m after her last recovery; one that is not is skipped.

The forced rule holds across the mothers too: a schedule may leave a UAV unrecovered only if no mother could
still recover it after her last recovery (its windows on every route have closed by then). With one mother this
is Eq. 7 itself (a skipped UAV's windows have closed by her last recovery). Without it, a UAV could be "parked"
on a mother that cannot reach it, and a schedule could drop any UAV another mother could have taken, which is
what the paper's forced rule prevents. A schedule that leaves such a UAV is not admissible:
FleetOutcome.left_open names those UAVs, and its J is -inf, so that no search ever prefers it.

The objective generalises Eq. 10. With f_m recovered by mother m, F = sum f_m, t_N the latest completion over
all mothers (a mother's completion is her last recovery plus tau_m, 0 if she recovers nobody) and M mothers:

    J = alpha * F / N  +  beta * (sum_m tau_m * f_m) / (M * t_N),      J = 0 when F = 0.

The first term is the paper's: the share of the swarm recovered. The second is the mothers' mean utilisation
over the operation, the paper's tau * f1 / t_N (the mother's busy time over the whole time) averaged over the
M mothers: the total service time over the total mother-time M * t_N. With one mother it is the paper's Eq. 10
exactly; with equal tau it is beta * tau * F / (M * t_N). It stays in [0, 1]; it rewards finishing sooner,
and sharing the work so that no mother waits for the last one. (docs/DESIGN.md gives the alternatives weighed.)

Every evaluator of several mothers computes J with fleet_objective_value and the weighted service time with
weighted_service_s, in one order of operations, so equal counts and completions give bit-identical J.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import overload

import numpy as np
import numpy.typing as npt

from planner.feasibility import first_sample_at_or_after_epoch
from planner.schedule import ScheduleRules, SequenceError


@overload
def weighted_service_s(counts: Sequence[int], service_times_s: Sequence[float]) -> float: ...
@overload
def weighted_service_s(counts: np.ndarray, service_times_s: Sequence[float]) -> np.ndarray: ...
def weighted_service_s(counts: Sequence[int] | np.ndarray, service_times_s: Sequence[float]) -> float | np.ndarray:
    """sum_m tau_m * f_m, over the last axis of counts (one entry per mother), always summed left to right."""
    array = np.asarray(counts, dtype=float)
    total = np.zeros(array.shape[:-1])
    for mother, tau in enumerate(service_times_s):
        total = total + array[..., mother] * float(tau)
    return float(total) if total.ndim == 0 else total


@overload
def fleet_objective_value(
    recovered_count: float,
    weighted_service: float,
    completion_time_s: float,
    uav_count: int,
    mother_count: int,
    alpha: float,
    beta: float,
) -> float: ...
@overload
def fleet_objective_value(
    recovered_count: float | np.ndarray,
    weighted_service: float | np.ndarray,
    completion_time_s: float | np.ndarray,
    uav_count: int,
    mother_count: int,
    alpha: float,
    beta: float,
) -> float | np.ndarray: ...
def fleet_objective_value(
    recovered_count: float | np.ndarray,
    weighted_service: float | np.ndarray,
    completion_time_s: float | np.ndarray,
    uav_count: int,
    mother_count: int,
    alpha: float,
    beta: float,
) -> float | np.ndarray:
    """J = alpha F / N + beta W / (M t_N) (module doc), and 0 where F = 0; scalars or arrays."""
    f = np.asarray(recovered_count, dtype=float)
    w = np.asarray(weighted_service, dtype=float)
    t_n = np.asarray(completion_time_s, dtype=float)
    positive = f > 0
    safe_t = np.where(positive & (t_n > 0), t_n, np.inf)
    value = np.where(positive, alpha * f / max(uav_count, 1) + beta * w / (mother_count * safe_t), 0.0)
    return float(value) if value.ndim == 0 else value


@dataclass(frozen=True)
class MotherSchedule:
    """One mother's part of a fleet schedule. UAVs are table rows (indices into the problem's swarm)."""

    sequence: tuple[int, ...]  # the UAVs offered to her, in her order
    recovered_order: tuple[int, ...]  # those she recovers, in recovery order
    recovery_sample_index: tuple[int, ...]  # on her route's samples, parallel to recovered_order
    recovery_time_s: tuple[float, ...]  # parallel to recovered_order
    completion_time_s: float  # last recovery + her tau (0 when she recovers nobody)

    @property
    def recovered_count(self) -> int:
        return len(self.recovered_order)


@dataclass(frozen=True)
class FleetOutcome:
    """What one assignment and one order per mother yield: per mother, and overall (f1, t_N, J)."""

    mothers: tuple[MotherSchedule, ...]
    recovered_count: int  # F
    completion_time_s: float  # t_N: the latest completion over all mothers (0 when F = 0)
    objective: float  # J (module doc); -inf when not admissible
    left_open: tuple[int, ...] = ()  # unrecovered UAVs some mother could still recover after her last recovery

    @property
    def admissible(self) -> bool:
        return not self.left_open

    @property
    def key(self) -> tuple[tuple[int, ...], ...]:
        """Who each mother recovers, in order: this alone fixes the paths (for de-duplicating candidates)."""
        return tuple(mother.recovered_order for mother in self.mothers)

    def recovered_by(self, uav_count: int) -> np.ndarray:
        """(N,) the index of the mother recovering each UAV, -1 for none."""
        owner = np.full(uav_count, -1, dtype=np.int64)
        for index, mother in enumerate(self.mothers):
            owner[list(mother.recovered_order)] = index
        return owner

    def assigned_to(self, uav_count: int) -> np.ndarray:
        """(N,) the index of the mother each UAV is offered to."""
        owner = np.full(uav_count, -1, dtype=np.int64)
        for index, mother in enumerate(self.mothers):
            owner[list(mother.sequence)] = index
        return owner


def final_threshold(rules: ScheduleRules, schedule: MotherSchedule) -> int:
    """The first sample a mother could use after her last recovery (her start if she recovers nobody)."""
    transitions = rules.transitions
    if not schedule.recovered_order:
        return transitions.start_index
    return int(transitions.first_after[schedule.recovery_sample_index[-1]])


def evaluate_mother_sequence(rules: ScheduleRules, sequence: Sequence[int]) -> MotherSchedule:
    """Eq. 7 for one mother's sequence (any subset of the table's rows), literally: the reference."""
    table, tau = rules.table, rules.service_time_s
    times = table.times_s
    admissible_after = rules.transitions.first_after
    earliest = first_sample_at_or_after_epoch(times)
    order, samples, recovery_times = [], [], []
    completion = 0.0
    for uav in sequence:
        k = int(table.next_feasible(int(uav), earliest))
        if k >= table.sample_count:
            continue
        order.append(int(uav))
        samples.append(k)
        recovery_times.append(float(times[k]))
        completion = float(times[k]) + tau
        earliest = int(admissible_after[k])
    return MotherSchedule(
        tuple(int(u) for u in sequence), tuple(order), tuple(samples), tuple(recovery_times), completion
    )


@dataclass(frozen=True, eq=False)
class FleetRules:
    """Eq. 7 per mother and the fleet's J, on one feasibility table per mother (all N UAVs as rows in each).

    Parameters
    ----------
    mothers : tuple of ScheduleRules
        One per mother: her table, her tau (alpha and beta are taken from here, not from these).
    alpha, beta : float
        The weights of J (module doc); non-negative, not both zero.

    Examples
    --------
    >>> from planner.feasibility import FeasibilityTable
    >>> times = np.arange(10) * 10.0
    >>> near = ScheduleRules(FeasibilityTable.from_mask(times, [[True] * 10, [True] * 10]), 20.0)
    >>> rules = FleetRules((near, near))
    >>> outcome = rules.evaluate(((0,), (1,)))
    >>> outcome.recovered_count, outcome.completion_time_s, round(outcome.objective, 4)
    (2, 20.0, 1.0)
    """

    mothers: tuple[ScheduleRules, ...]
    alpha: float = 0.5
    beta: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "mothers", tuple(self.mothers))
        if not self.mothers:
            raise SequenceError("a fleet needs at least one mother's rules")
        counts = {rules.uav_count for rules in self.mothers}
        if len(counts) != 1:
            raise SequenceError(f"every mother's table must hold the same UAV rows, got row counts {sorted(counts)}")
        for name in ("alpha", "beta"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value >= 0):
                raise SequenceError(f"{name} must be a non-negative finite number, got {value}")
            object.__setattr__(self, name, value)
        if self.alpha + self.beta <= 0:
            raise SequenceError("alpha + beta must be positive")

    @property
    def uav_count(self) -> int:
        return self.mothers[0].uav_count

    @property
    def mother_count(self) -> int:
        return len(self.mothers)

    @property
    def service_times_s(self) -> tuple[float, ...]:
        return tuple(rules.service_time_s for rules in self.mothers)

    def objective(self, counts: npt.ArrayLike, completions_s: npt.ArrayLike) -> float | np.ndarray:
        """J from per-mother counts and completions (last axis: one entry per mother)."""
        counts_array = np.asarray(counts, dtype=float)
        completion = np.max(np.asarray(completions_s, dtype=float), axis=-1)
        return fleet_objective_value(
            counts_array.sum(axis=-1),
            weighted_service_s(counts_array, self.service_times_s),
            completion,
            self.uav_count,
            self.mother_count,
            self.alpha,
            self.beta,
        )

    def outcome_of(self, schedules: Sequence[MotherSchedule]) -> FleetOutcome:
        """The fleet outcome of one schedule per mother (together offering every UAV once): counts, t_N, J, and
        the UAVs left open (then J = -inf)."""
        counts = [schedule.recovered_count for schedule in schedules]
        completions = [schedule.completion_time_s for schedule in schedules]
        total = sum(counts)
        recovered = {u for schedule in schedules for u in schedule.recovered_order}
        unrecovered = np.array(sorted(set(range(self.uav_count)) - recovered), dtype=np.int64)
        open_mask = np.zeros(unrecovered.size, dtype=bool)
        for rules, schedule in zip(self.mothers, schedules, strict=True):
            if unrecovered.size:
                reach = rules.table.next_feasible(unrecovered, final_threshold(rules, schedule))
                open_mask |= reach < rules.table.sample_count
        left_open = tuple(int(u) for u in unrecovered[open_mask])
        objective = float(self.objective(counts, completions)) if not left_open else -np.inf
        return FleetOutcome(tuple(schedules), total, max(completions) if total else 0.0, objective, left_open)

    def evaluate(self, sequences: Sequence[Sequence[int]]) -> FleetOutcome:
        """Eq. 7 per mother and J, for one sequence per mother that together offer every UAV exactly once."""
        sequences = check_assignment(sequences, self.uav_count, self.mother_count)
        return self.outcome_of([evaluate_mother_sequence(r, s) for r, s in zip(self.mothers, sequences, strict=True)])


def check_assignment(
    sequences: Sequence[Sequence[int]], uav_count: int, mother_count: int
) -> tuple[tuple[int, ...], ...]:
    """The sequences as tuples, or SequenceError unless there is one per mother and together they hold every UAV
    row 0..N-1 exactly once."""
    if len(sequences) != mother_count:
        raise SequenceError(f"give one sequence per mother: {mother_count} expected, got {len(sequences)}")
    as_tuples = tuple(tuple(int(u) for u in sequence) for sequence in sequences)
    rows = sorted(u for sequence in as_tuples for u in sequence)
    if rows != list(range(uav_count)):
        raise SequenceError(
            f"the mothers' sequences must together offer every UAV row 0..{uav_count - 1} exactly once, got "
            f"{[list(s) for s in as_tuples]}"
        )
    return as_tuples
