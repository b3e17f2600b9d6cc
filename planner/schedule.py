"""Stage 2: what a recovery order yields (Eq. 7) and what it is worth (Eq. 10).

Eq. 7 is a *forced greedy* rule. Walk the sequence with t_0 = 0: a UAV that has a feasible sample time
>= t_(s-1) IS recovered, at the earliest such time r_s, and t_s = r_s + tau; a UAV with none is skipped
and t_s = t_(s-1). J = alpha*f1/N + beta*tau*f1/t_N, and J = 0 when f1 = 0.

Two evaluators live here and must agree exactly:

* `evaluate_sequence`: the scalar reference, a literal transcription of Eq. 7, returning a full
  `ScheduleOutcome`.
* `BatchEvaluator`: the same rule for a whole population of sequences at once, for the GA and the local
  search. It works on sample *indices*: the state after each step is "the sample index of the last
  recovery" (or a start state), and (UAV, state) -> next state is a table lookup. One sequence step then
  costs two numpy calls over the population, whatever K is.

Both decide "at least tau after the last recovery" with the one rule of
planner.feasibility.first_admissible_samples (exact, not float64 rounding), so they agree bit for bit, and
so do the exact solver and the bounds, which use it too.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import ClassVar, cast, overload

import numpy as np
import numpy.typing as npt

from planner.errors import PlannerError
from planner.feasibility import FeasibilityTable, first_sample_at_or_after_epoch

# Above this many (UAV, state) entries the batch evaluator searches the runs instead of a flat table
# (4 M entries: 32 MB).
DENSE_TRANSITION_CELLS = 1 << 22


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


def objective_rate(
    completion_time_s: float | np.ndarray, uav_count: int, service_time_s: float, alpha: float, beta: float
) -> float | np.ndarray:
    """J per recovered UAV: alpha/N + beta*tau/t_N, so that J = f1 * rate (Eq. 10 regrouped).
    (An empty swarm recovers nobody, so its J is 0 whatever N is taken to be.)"""
    return alpha / max(uav_count, 1) + (beta * service_time_s) / completion_time_s


# Scalars give a float; arrays give an array, except 0-d ones, which give a float.
@overload
def objective_value(
    recovered_count: float, completion_time_s: float, uav_count: int, service_time_s: float, alpha: float, beta: float
) -> float: ...
@overload
def objective_value(
    recovered_count: float | np.ndarray,
    completion_time_s: float | np.ndarray,
    uav_count: int,
    service_time_s: float,
    alpha: float,
    beta: float,
) -> float | np.ndarray: ...
def objective_value(
    recovered_count: float | np.ndarray,
    completion_time_s: float | np.ndarray,
    uav_count: int,
    service_time_s: float,
    alpha: float,
    beta: float,
) -> float | np.ndarray:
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

    sequence: tuple[int, ...]  # the full sequence evaluated (all N rows, in order)
    recovered: np.ndarray  # (N,) bool
    recovery_sample_index: np.ndarray  # (N,) int, -1 where not recovered
    recovery_time_s: np.ndarray  # (N,) float, nan where not recovered
    recovered_count: int  # f1
    completion_time_s: float  # t_N: last recovery time + tau (0 when f1 = 0)
    objective: float  # J of Eq. 10

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ScheduleOutcome):
            return NotImplemented
        return (
            self.sequence == other.sequence
            and self.recovered_count == other.recovered_count
            and self.completion_time_s == other.completion_time_s
            and self.objective == other.objective
            and np.array_equal(self.recovered, other.recovered)
            and np.array_equal(self.recovery_sample_index, other.recovery_sample_index)
            and np.array_equal(self.recovery_time_s, other.recovery_time_s, equal_nan=True)
        )

    # Unhashable: it holds arrays. (The ignore: object declares __hash__ as a method, and setting it to None,
    # the way a class opts out of hashing, is an assignment mypy flags.)
    __hash__: ClassVar[None] = None  # type: ignore[assignment]

    @property
    def recovered_order(self) -> tuple[int, ...]:
        """The recovered UAVs in recovery order: this alone determines the schedule."""
        return tuple(uav for uav in self.sequence if self.recovered[uav])


def check_sequence(sequence: npt.ArrayLike, uav_count: int) -> np.ndarray:
    """Return `sequence` as an int array, or raise SequenceError if it is not a permutation of 0..N-1."""
    array = np.asarray(sequence)
    if array.size == 0 and array.ndim == 1:
        array = array.astype(np.int64)  # () has no integer dtype of its own
    if array.ndim != 1 or array.size != uav_count or not np.issubdtype(array.dtype, np.integer):
        raise SequenceError(
            f"a sequence must be {uav_count} integer UAV row indices, got shape {array.shape} dtype {array.dtype}"
        )
    if not np.array_equal(np.sort(array), np.arange(uav_count)):
        raise SequenceError(
            f"a sequence must contain every UAV row 0..{uav_count - 1} exactly once, got {array.tolist()}"
        )
    return array.astype(np.int64)


def evaluate_sequence(rules: ScheduleRules, sequence: npt.ArrayLike) -> ScheduleOutcome:
    """Eq. 7 and Eq. 10 for one sequence, written to be obviously right rather than fast (the reference the
    batch evaluator, the DP and the searches are tested against)."""
    table, tau = rules.table, rules.service_time_s
    n, k_count = table.uav_count, table.sample_count
    order = check_sequence(sequence, n)
    times = table.times_s
    admissible_after = rules.transitions.first_after
    recovered = np.zeros(n, dtype=bool)
    sample_index = np.full(n, -1, dtype=np.int64)
    recovery_time = np.full(n, np.nan)
    earliest = first_sample_at_or_after_epoch(times)  # the first sample the mother can use now
    t_s = 0.0
    for uav in order:
        k = int(table.next_feasible(uav, earliest))
        if k >= k_count:
            continue  # not recovered, t unchanged
        recovered[uav] = True
        sample_index[uav] = k
        recovery_time[uav] = times[k]
        t_s = float(times[k]) + tau
        earliest = int(admissible_after[k])
    f1 = int(recovered.sum())
    completion = t_s if f1 > 0 else 0.0
    return ScheduleOutcome(
        sequence=tuple(int(u) for u in order),
        recovered=_readonly(recovered),
        recovery_sample_index=_readonly(sample_index),
        recovery_time_s=_readonly(recovery_time),
        recovered_count=f1,
        completion_time_s=completion,
        objective=rules.objective(f1, completion),
    )


@dataclass(frozen=True, eq=False)
class ScheduleRules:
    """What a recovery order yields (Eq. 7) and what it is worth (Eq. 10) on one feasibility table: the table,
    the service time tau and the weights alpha, beta of J, travelling together.

    Parameters
    ----------
    table : FeasibilityTable
        Each UAV's runs of feasible route samples (stage 1).
    service_time_s : float
        tau, the time the mother is busy with each recovery; positive.
    alpha, beta : float
        The weights of J = alpha f1 / N + beta tau f1 / t_N; non-negative, not both zero. The paper's 0.5.

    Examples
    --------
    >>> import numpy as np
    >>> table = FeasibilityTable.from_mask(np.arange(8) * 10.0, np.eye(2, 8, dtype=bool))
    >>> ScheduleRules(table, 15.0).evaluate((0, 1)).recovered_count
    1

    The batch evaluator and the transitions are built once, on first use, and shared by everyone holding these
    rules; the batch evaluator keeps a scratch buffer, so rules must not be shared between threads.
    """

    table: FeasibilityTable
    service_time_s: float
    alpha: float = 0.5
    beta: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "service_time_s", _check_service_time(self.service_time_s))
        for name in ("alpha", "beta"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value >= 0):
                raise SequenceError(f"{name} must be a non-negative finite number, got {value}")
            object.__setattr__(self, name, value)
        if self.alpha + self.beta <= 0:
            raise SequenceError("alpha + beta must be positive")

    @property
    def uav_count(self) -> int:
        return self.table.uav_count

    @functools.cached_property
    def transitions(self) -> SampleTransitions:
        return SampleTransitions.build(self.table, self.service_time_s)

    @functools.cached_property
    def batch(self) -> BatchEvaluator:
        return BatchEvaluator(self)

    def evaluate(self, sequence: npt.ArrayLike) -> ScheduleOutcome:
        """Eq. 7 and Eq. 10 for one sequence (evaluate_sequence)."""
        return evaluate_sequence(self, sequence)

    @overload
    def objective(self, recovered_count: float, completion_time_s: float) -> float: ...
    @overload
    def objective(
        self, recovered_count: float | np.ndarray, completion_time_s: float | np.ndarray
    ) -> float | np.ndarray: ...
    def objective(
        self, recovered_count: float | np.ndarray, completion_time_s: float | np.ndarray
    ) -> float | np.ndarray:
        """J for scalars or arrays of (f1, t_N) (objective_value)."""
        return objective_value(
            recovered_count, completion_time_s, self.uav_count, self.service_time_s, self.alpha, self.beta
        )


@dataclass(frozen=True)
class SampleTransitions:
    """Index tables shared by the evaluators, the exact solver and the bounds (K = number of samples).

    first_after[j]: the first sample at least tau after sample j (K if none), by the exact rule.
    start_index: the first sample at or after t_0 = 0.
    threshold_by_state[s]: the earliest sample usable in state s (s < K: the last recovery was at sample s;
    s = K: nothing recovered yet), i.e. first_after with start_index appended.
    completion_time_s[j] = times[j] + tau: t_s after a recovery at sample j.
    """

    first_after: np.ndarray  # (K,) int64
    start_index: int
    threshold_by_state: np.ndarray  # (K+1,) int64
    completion_time_s: np.ndarray  # (K,) float

    @staticmethod
    def build(table: FeasibilityTable, service_time_s: float) -> SampleTransitions:
        tau = _check_service_time(service_time_s)
        times = table.times_s
        first_after = table.first_admissible(tau)
        start_index = first_sample_at_or_after_epoch(times)
        return SampleTransitions(
            first_after=_readonly(first_after),
            start_index=start_index,
            threshold_by_state=_readonly(np.append(first_after, np.int64(start_index))),
            completion_time_s=_readonly(times + tau),
        )

    def first_feasible(self, table: FeasibilityTable) -> np.ndarray:
        """(N,) each UAV's first feasible sample at or after the epoch (K if none)."""
        return table.next_feasible(np.arange(table.uav_count), self.start_index)


@dataclass(frozen=True)
class BatchOutcome:
    """Eq. 7 / Eq. 10 for M sequences. `recovered_at_step[m, s]`: sequence m's s-th UAV was recovered."""

    recovered_count: np.ndarray  # (M,) int
    completion_time_s: np.ndarray  # (M,) float, 0 where nothing is recovered
    objective: np.ndarray  # (M,) float
    recovered_at_step: np.ndarray  # (M, N) bool, by sequence position (not by UAV)


class BatchEvaluator:
    """Evaluates many sequences of one table at once; build it once per table and reuse it.

    State encoding: 0..K-1 = "the last recovery was at this sample index", K = "nothing recovered yet".
    transition[i, state] is the state after offering UAV i in that state: its recovery sample if it has
    one at or after the state's earliest admissible sample, else the state itself (Eq. 7's skip). The
    table is stored flat so one step over a population is `take(flat, uav * (K+1) + state)`.
    `objectives*` reuse one scratch buffer, so an evaluator must not be shared between threads.
    """

    def __init__(self, rules: ScheduleRules):
        self.rules = rules
        table = self.table = rules.table
        self.transitions = rules.transitions
        n, k_count = table.uav_count, table.sample_count
        self.uav_count = n
        self._start_state = k_count
        self._stride = k_count + 1
        # The flat (UAV, state) table is fastest, but N x (K+1) entries: above DENSE_TRANSITION_CELLS the
        # runs are searched at each step instead (a few more numpy calls, no N x K memory).
        self._flat_transition: np.ndarray | None = None
        if n * self._stride <= DENSE_TRANSITION_CELLS:
            states = np.arange(self._stride, dtype=np.int64)
            self._flat_transition = np.ascontiguousarray(
                self._searched_next_states(np.arange(n)[:, None], states[None, :]), dtype=np.intp
            ).ravel()
        # t_N and J per recovered UAV for each final state. The start state means nothing was recovered:
        # t_N = t_0 = 0 and J = 0, which a rate of 0 gives without a branch.
        self._completion_by_state = np.append(self.transitions.completion_time_s, 0.0)
        self._buffer: tuple[np.ndarray, list[np.ndarray], np.ndarray] | None = None
        # Samples before the epoch can give t_N <= 0, but no recovery ever lands on them; inf keeps
        # their (unused) rate finite without a division by zero.
        completion = self.transitions.completion_time_s
        self._rate_by_state = np.append(
            objective_rate(
                np.where(completion > 0, completion, np.inf), n, rules.service_time_s, rules.alpha, rules.beta
            ),
            0.0,
        )

    @property
    def start_state(self) -> int:
        """The state before any recovery (K)."""
        return self._start_state

    def next_states(self, uav: np.ndarray, state: np.ndarray) -> np.ndarray:
        """The state after offering each UAV in each state (Eq. 7: its recovery sample, or the same state
        when it has no feasible sample from the earliest usable one on). Vectorised, broadcasts."""
        if self._flat_transition is not None:
            # numpy's stubs type take() by an untyped index array as Any (as they do indexing by one).
            return cast(np.ndarray, self._flat_transition.take(np.asarray(uav) * self._stride + state))
        return self._searched_next_states(uav, state)

    def _searched_next_states(self, uav: np.ndarray, state: np.ndarray) -> np.ndarray:
        recovery = self.table.next_feasible(uav, self.transitions.threshold_by_state[state])
        return np.where(recovery < self._start_state, recovery, state)

    def objective_of(self, recovered_count: np.ndarray, final_state: np.ndarray) -> np.ndarray:
        """J of walks that recovered this many UAVs and ended in these states."""
        return cast(np.ndarray, recovered_count * self._rate_by_state[final_state])

    def states(self, population: np.ndarray) -> np.ndarray:
        """(N+1, M) states: row 0 is the start state, row s the state after the s-th step."""
        return self._states(self._check_population(population))

    def _states(self, population: np.ndarray, reuse_buffer: bool = False) -> np.ndarray:
        m = population.shape[0]
        # intp throughout: take() with any other index type converts the indices on every call.
        offsets = np.multiply(population.T, self._stride, dtype=np.intp, order="C")  # (N, M): a row a step
        if reuse_buffer:
            if self._buffer is None or self._buffer[0].shape[1] != m:
                states = np.empty((self.uav_count + 1, m), dtype=np.intp)
                self._buffer = (states, list(states), np.empty(m, dtype=np.intp))
            states, state_rows, index = self._buffer
        else:
            states = np.empty((self.uav_count + 1, m), dtype=np.intp)
            state_rows, index = list(states), np.empty(m, dtype=np.intp)
        states[0] = self._start_state
        if self._flat_transition is None:
            for step in range(self.uav_count):
                states[step + 1] = self._searched_next_states(population[:, step], states[step])
            return states
        take, add = self._flat_transition.take, np.add
        offset_rows = list(offsets)  # views, made once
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
        return BatchOutcome(
            recovered_count=f1,
            completion_time_s=self._completion_by_state[final],
            objective=f1 * self._rate_by_state[final],
            recovered_at_step=recovered_at_step,
        )

    def objectives(self, population: np.ndarray) -> np.ndarray:
        """J for each row of an (M, N) population."""
        return self.objectives_unchecked(self._check_population(population))

    def objectives_unchecked(self, population: np.ndarray) -> np.ndarray:
        """`objectives` without the input check, for callers whose rows are permutations by construction
        (the GA, the local search)."""
        # The states are consumed here, so one buffer serves every call (the GA makes thousands).
        states = self._states(population, reuse_buffer=True)
        f1 = np.count_nonzero(states[1:] != states[:-1], axis=0)
        return cast(np.ndarray, f1 * self._rate_by_state[states[-1]])

    def _check_population(self, population: np.ndarray) -> np.ndarray:
        # Shape and range only: a full permutation check per row would cost more than the evaluation.
        # Callers that build rows from arbitrary input should use check_sequence first.
        population = np.asarray(population)
        if population.ndim != 2 or population.shape[1] != self.uav_count:
            raise SequenceError(
                f"a population must be (M, {self.uav_count}) UAV row indices, got shape {population.shape}"
            )
        if population.size and (population.min() < 0 or population.max() >= self.uav_count):
            raise SequenceError(f"UAV row indices must be in 0..{self.uav_count - 1}")
        return population
