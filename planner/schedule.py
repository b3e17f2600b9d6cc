"""Stage 2: what a recovery order yields (Eq. 7) and what it is worth (Eq. 10).

Eq. 7 is a *forced greedy* rule. Walk the sequence with t_0 = 0: a UAV that has a feasible sample time
>= t_(s-1) IS recovered, at the earliest such time r_s, and t_s = r_s + tau; a UAV with none is skipped
and t_s = t_(s-1). J = alpha*f1/N + beta*tau*f1/t_N, and J = 0 when f1 = 0.

Two evaluators live here and must agree exactly:

* `evaluate_sequence`: the scalar reference, a literal transcription of Eq. 7, returning a full
  `ScheduleOutcome`.
* `BatchEvaluator`: the same rule for a whole population of sequences at once, for the GA and the local
  search. It works on sample *indices*: the state after each step is "the sample index of the last
  recovery" (or a start state), and a precomputed table maps (UAV, state) -> next state. One sequence
  step then costs two numpy calls over the population, whatever K is.

Both compare times as `times_s[k] >= times_s[j] + tau` computed in float64 in the same way, so they agree
bit for bit, also for non-integer tau and sample spacing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.errors import PlannerError
from planner.feasibility import FeasibilityTable


class SequenceError(PlannerError, ValueError):
    """A recovery sequence is not a permutation of the table's UAV rows, or the inputs are unusable."""


def _readonly(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _check_service_time(service_time_s: float) -> float:
    service_time_s = float(service_time_s)
    # tau > 0 is what makes "the state changed" equivalent to "a UAV was recovered" in the batch
    # evaluator, and the problem validates it anyway (a recovery cannot take no time).
    if not (np.isfinite(service_time_s) and service_time_s > 0):
        raise SequenceError(f"service_time_s must be a positive finite number of seconds, got {service_time_s}")
    return service_time_s


def objective_rate(completion_time_s, uav_count: int, service_time_s: float, alpha: float, beta: float):
    """J per recovered UAV: alpha/N + beta*tau/t_N, so that J = f1 * rate (Eq. 10 regrouped).
    (An empty swarm recovers nobody, so its J is 0 whatever N is taken to be.)"""
    return alpha / max(uav_count, 1) + (beta * service_time_s) / completion_time_s


def objective_value(recovered_count, completion_time_s, uav_count: int, service_time_s: float,
                    alpha: float, beta: float):
    """Eq. 10 for scalars or arrays: J = f1 * (alpha/N + beta*tau/t_N), and 0 where f1 = 0.

    Every evaluator computes J in exactly this order of operations, so equal (f1, t_N) give
    bit-identical J everywhere (scalar, batch, exact), and "the GA reached the proven bound" is exact.
    """
    f1 = np.asarray(recovered_count, dtype=float)
    t_n = np.asarray(completion_time_s, dtype=float)
    positive = f1 > 0
    rate = objective_rate(np.where(positive, t_n, 1.0), uav_count, service_time_s, alpha, beta)
    value = np.where(positive, f1 * rate, 0.0)
    return float(value) if value.ndim == 0 else value


@dataclass(frozen=True, eq=False)
class ScheduleOutcome:
    """What one sequence yields under Eq. 7. Per-UAV arrays are indexed by table row (UAV index).
    Two outcomes are equal when every field is (arrays element-wise, nan equal to nan)."""

    sequence: tuple[int, ...]              # the full sequence evaluated (all N rows, in order)
    recovered: np.ndarray                  # (N,) bool
    recovery_sample_index: np.ndarray      # (N,) int, -1 where not recovered
    recovery_time_s: np.ndarray            # (N,) float, nan where not recovered
    recovered_count: int                   # f1
    completion_time_s: float               # t_N: last recovery time + tau (0 when f1 = 0)
    objective: float                       # J of Eq. 10

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ScheduleOutcome):
            return NotImplemented
        return (self.sequence == other.sequence and self.recovered_count == other.recovered_count
                and self.completion_time_s == other.completion_time_s and self.objective == other.objective
                and np.array_equal(self.recovered, other.recovered)
                and np.array_equal(self.recovery_sample_index, other.recovery_sample_index)
                and np.array_equal(self.recovery_time_s, other.recovery_time_s, equal_nan=True))

    __hash__ = None   # holds arrays

    @property
    def recovered_order(self) -> tuple[int, ...]:
        """The recovered UAVs in recovery order: this alone determines the schedule."""
        return tuple(uav for uav in self.sequence if self.recovered[uav])


def check_sequence(sequence, uav_count: int) -> np.ndarray:
    """Return `sequence` as an int array, or raise SequenceError if it is not a permutation of 0..N-1."""
    array = np.asarray(sequence)
    if array.size == 0 and array.ndim == 1:
        array = array.astype(np.int64)          # () has no integer dtype of its own
    if array.ndim != 1 or array.size != uav_count or not np.issubdtype(array.dtype, np.integer):
        raise SequenceError(f"a sequence must be {uav_count} integer UAV row indices, got shape "
                            f"{array.shape} dtype {array.dtype}")
    if not np.array_equal(np.sort(array), np.arange(uav_count)):
        raise SequenceError(f"a sequence must contain every UAV row 0..{uav_count - 1} exactly once, "
                            f"got {array.tolist()}")
    return array.astype(np.int64)


def evaluate_sequence(table: FeasibilityTable, sequence, service_time_s: float, alpha: float = 0.5,
                      beta: float = 0.5) -> ScheduleOutcome:
    """Eq. 7 and Eq. 10 for one sequence, written to be obviously right rather than fast."""
    tau = _check_service_time(service_time_s)
    n = table.uav_count
    order = check_sequence(sequence, n)
    times = table.times_s
    recovered = np.zeros(n, dtype=bool)
    sample_index = np.full(n, -1, dtype=np.int64)
    recovery_time = np.full(n, np.nan)
    t_s = 0.0
    for uav in order:
        first_candidate = int(np.searchsorted(times, t_s, side="left"))   # first sample with time >= t
        feasible_after = np.flatnonzero(table.feasible[uav, first_candidate:])
        if feasible_after.size == 0:
            continue                                                       # not recovered, t unchanged
        k = first_candidate + int(feasible_after[0])
        recovered[uav] = True
        sample_index[uav] = k
        recovery_time[uav] = times[k]
        t_s = float(times[k]) + tau
    f1 = int(recovered.sum())
    completion = t_s if f1 > 0 else 0.0
    return ScheduleOutcome(
        sequence=tuple(int(u) for u in order),
        recovered=_readonly(recovered),
        recovery_sample_index=_readonly(sample_index),
        recovery_time_s=_readonly(recovery_time),
        recovered_count=f1,
        completion_time_s=completion,
        objective=objective_value(f1, completion, n, tau, alpha, beta),
    )


@dataclass(frozen=True)
class SampleTransitions:
    """Index tables shared by the batch evaluator and the exact solver (K = number of samples).

    next_feasible[i, k]: first feasible sample of UAV i with index >= k, or K if none (column K = K).
    first_after[j]: first sample index whose time is >= times[j] + tau (K if none).
    start_index: first sample index whose time is >= t_0 = 0.
    completion_time_s[j] = times[j] + tau: t_s after a recovery at sample j.
    last_feasible_time_s[i]: time of UAV i's last feasible sample, -inf if it has none.
    """

    next_feasible: np.ndarray      # (N, K+1) int32
    first_after: np.ndarray        # (K,) int32
    start_index: int
    completion_time_s: np.ndarray  # (K,) float
    last_feasible_time_s: np.ndarray  # (N,) float

    @staticmethod
    def build(table: FeasibilityTable, service_time_s: float) -> SampleTransitions:
        tau = _check_service_time(service_time_s)
        n, k_count = table.uav_count, table.sample_count
        times = table.times_s
        # Scan right to left: next_feasible[:, k] = k if feasible there, else next_feasible[:, k+1].
        # Done as a reversed running minimum over "k if feasible else K".
        candidate = np.where(table.feasible, np.arange(k_count, dtype=np.int64), k_count)
        next_feasible = np.full((n, k_count + 1), k_count, dtype=np.int32)
        if k_count:
            next_feasible[:, :k_count] = np.minimum.accumulate(candidate[:, ::-1], axis=1)[:, ::-1]
        completion = times + tau
        first_after = np.searchsorted(times, completion, side="left").astype(np.int32)
        start_index = int(np.searchsorted(times, 0.0, side="left"))
        last_time = np.full(n, -np.inf)
        if k_count:
            last_index = k_count - 1 - np.argmax(table.feasible[:, ::-1], axis=1)
            has_any = table.feasible.any(axis=1)
            last_time[has_any] = times[last_index[has_any]]
        return SampleTransitions(
            next_feasible=_readonly(next_feasible),
            first_after=_readonly(first_after),
            start_index=start_index,
            completion_time_s=_readonly(completion),
            last_feasible_time_s=_readonly(last_time),
        )


@dataclass(frozen=True)
class BatchOutcome:
    """Eq. 7 / Eq. 10 for M sequences. `recovered_at_step[m, s]`: sequence m's s-th UAV was recovered."""

    recovered_count: np.ndarray     # (M,) int
    completion_time_s: np.ndarray   # (M,) float, 0 where nothing is recovered
    objective: np.ndarray           # (M,) float
    recovered_at_step: np.ndarray   # (M, N) bool, by sequence position (not by UAV)


class BatchEvaluator:
    """Evaluates many sequences of one table at once; build it once per table and reuse it.

    State encoding: 0..K-1 = "the last recovery was at this sample index", K = "nothing recovered yet".
    transition[i, state] is the state after offering UAV i in that state: its recovery sample if it has
    one at or after the state's earliest admissible sample, else the state itself (Eq. 7's skip). The
    table is stored flat so one step over a population is `take(flat, uav * (K+1) + state)`.
    `objectives*` reuse one scratch buffer, so an evaluator must not be shared between threads.
    """

    def __init__(self, table: FeasibilityTable, service_time_s: float, alpha: float = 0.5,
                 beta: float = 0.5):
        self.table = table
        self.service_time_s = _check_service_time(service_time_s)
        self.alpha = float(alpha)
        self.beta = float(beta)
        self.transitions = SampleTransitions.build(table, self.service_time_s)
        n, k_count = table.uav_count, table.sample_count
        self.uav_count = n
        self._start_state = k_count
        self._stride = k_count + 1
        # Earliest admissible sample for each state: after the last recovery + tau, or >= 0 at the start.
        threshold = np.append(self.transitions.first_after, np.int32(self.transitions.start_index))
        recovery = self.transitions.next_feasible[:, threshold]                # (N, K+1)
        states = np.arange(k_count + 1, dtype=np.int32)
        transition = np.where(recovery < k_count, recovery, states[None, :])
        self._flat_transition = np.ascontiguousarray(transition, dtype=np.intp).ravel()
        # t_N and J per recovered UAV for each final state. The start state means nothing was recovered:
        # t_N = t_0 = 0 and J = 0, which a rate of 0 gives without a branch.
        self._completion_by_state = np.append(self.transitions.completion_time_s, 0.0)
        self._buffer: tuple[np.ndarray, list[np.ndarray], np.ndarray] | None = None
        # Samples before the epoch can give t_N <= 0, but no recovery ever lands on them; inf keeps
        # their (unused) rate finite without a division by zero.
        completion = self.transitions.completion_time_s
        self._rate_by_state = np.append(
            objective_rate(np.where(completion > 0, completion, np.inf), n, self.service_time_s, self.alpha,
                           self.beta),
            0.0)

    def states(self, population: np.ndarray) -> np.ndarray:
        """(N+1, M) states: row 0 is the start state, row s the state after the s-th step."""
        return self._states(self._check_population(population))

    def _states(self, population: np.ndarray, reuse_buffer: bool = False) -> np.ndarray:
        m = population.shape[0]
        # intp throughout: take() with any other index type converts the indices on every call.
        offsets = np.multiply(population.T, self._stride, dtype=np.intp, order="C")   # (N, M): a row a step
        if reuse_buffer:
            if self._buffer is None or self._buffer[0].shape[1] != m:
                states = np.empty((self.uav_count + 1, m), dtype=np.intp)
                self._buffer = (states, list(states), np.empty(m, dtype=np.intp))
            states, state_rows, index = self._buffer
        else:
            states = np.empty((self.uav_count + 1, m), dtype=np.intp)
            state_rows, index = list(states), np.empty(m, dtype=np.intp)
        states[0] = self._start_state
        take, add = self._flat_transition.take, np.add
        offset_rows = list(offsets)                                            # views, made once
        for step in range(self.uav_count):
            add(offset_rows[step], state_rows[step], out=index)
            # Indices are in range by construction (rows checked, states < K+1); mode="clip" skips
            # the error path of mode="raise" and is markedly faster for small arrays.
            take(index, out=state_rows[step + 1], mode="clip")
        return states

    def evaluate(self, population: np.ndarray) -> BatchOutcome:
        states = self.states(population)
        # tau > 0, so a recovery always moves the state to a later sample: changed <=> recovered.
        recovered_at_step = (states[1:] != states[:-1]).T
        f1 = recovered_at_step.sum(axis=1)
        final = states[-1]
        return BatchOutcome(recovered_count=f1, completion_time_s=self._completion_by_state[final],
                            objective=f1 * self._rate_by_state[final], recovered_at_step=recovered_at_step)

    def objectives(self, population: np.ndarray) -> np.ndarray:
        """J for each row of an (M, N) population."""
        return self.objectives_unchecked(self._check_population(population))

    def objectives_unchecked(self, population: np.ndarray) -> np.ndarray:
        """`objectives` without the input check, for callers whose rows are permutations by construction
        (the GA, the local search)."""
        # The states are consumed here, so one buffer serves every call (the GA makes thousands).
        states = self._states(population, reuse_buffer=True)
        f1 = np.count_nonzero(states[1:] != states[:-1], axis=0)
        return f1 * self._rate_by_state[states[-1]]

    def _check_population(self, population: np.ndarray) -> np.ndarray:
        # Shape and range only: a full permutation check per row would cost more than the evaluation.
        # Callers that build rows from arbitrary input should use check_sequence first.
        population = np.asarray(population)
        if population.ndim != 2 or population.shape[1] != self.uav_count:
            raise SequenceError(f"a population must be (M, {self.uav_count}) UAV row indices, "
                                f"got shape {population.shape}")
        if population.size and (population.min() < 0 or population.max() >= self.uav_count):
            raise SequenceError(f"UAV row indices must be in 0..{self.uav_count - 1}")
        return population
