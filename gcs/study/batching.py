"""Runs grouped into tasks of about batch_target_s each: seconds, not the milliseconds a small plan takes (Dask's
overhead per task is about a millisecond, and each task is one batch file), nor hours (a lost worker loses one).

The cost model is measured, not guessed: a run's cost is the mean wall time of runs of its cost group (one
scenario family, so one N, and one method) already done, read from the batches of an earlier attempt, or else
of a pilot: the group's first run, sent alone as a task. Once it is back, the group's other runs are cut into
tasks of round(batch_target_s / cost) runs (at least 1, at most MAX_RUNS_PER_TASK). A model of N and the method
would miss what matters most here, the GA's early stop at a proven bound (swarm10's 3000 generations take 0.04 s,
swarm30's 2-4 s) and the exact DP's 2^N.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from gcs.study.spec import Run
from gcs.study.tasks import StudyTask

# A task's batch file stays small (about 300 bytes a row), and a lost task costs little to redo.
MAX_RUNS_PER_TASK = 1000


def task_id(runs: Sequence[Run]) -> str:
    """A digest of the task's run keys: the same runs, the same id (and batch file name)."""
    keys = "\n".join(f"{run.key.scenario}\t{run.key.method}\t{run.key.seed}" for run in runs)
    return hashlib.sha256(keys.encode("utf-8")).hexdigest()[:20]


def make_task(runs: Sequence[Run]) -> StudyTask:
    return StudyTask(task_id(runs), tuple(runs))


def runs_per_task(cost_s: float, batch_target_s: float) -> int:
    """How many runs of cost_s make a task of about batch_target_s."""
    if cost_s <= 0:
        return MAX_RUNS_PER_TASK
    return max(1, min(MAX_RUNS_PER_TASK, round(batch_target_s / cost_s)))


def batch(runs: Sequence[Run], cost_s: float, batch_target_s: float) -> list[StudyTask]:
    """Consecutive runs (one cost group's, in study order) cut into tasks of about batch_target_s."""
    size = runs_per_task(cost_s, batch_target_s)
    return [make_task(runs[start : start + size]) for start in range(0, len(runs), size)]


@dataclass(frozen=True, slots=True)
class CostGroup:
    """The runs of one (scenario family, method) still to do, with their cost if known."""

    family: str
    method: str
    runs: tuple[Run, ...]
    cost_s: float | None  # mean wall time of the group's runs already done; None: a pilot will tell


def cost_groups(runs: Iterable[Run], known_costs_s: dict[tuple[str, str], float]) -> list[CostGroup]:
    """The runs grouped by (family, method), in the order their first run comes in the study."""
    grouped: dict[tuple[str, str], list[Run]] = {}
    for run in runs:
        grouped.setdefault(run.cost_group, []).append(run)
    return [
        CostGroup(family, method, tuple(group_runs), known_costs_s.get((family, method)))
        for (family, method), group_runs in grouped.items()
    ]
