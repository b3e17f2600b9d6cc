"""A run's result row: what a task returns, a batch file keeps (one JSON line each) and results.csv shows."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

from gcs.study.spec import Run, RunKey

# "run": the run itself raised (a scenario the planner refuses, say): it would raise again, so a resumed study
# keeps the row. "task": its task was lost on the cluster (a worker killed over and over): a resume reruns it.
ErrorKind = Literal["run", "task"]

ERROR_STATUS = "error"
# The columns of results.csv, in this order (the study contract).
CSV_COLUMNS = (
    "scenario",
    "method",
    "seed",
    "uav_count",
    "objective",
    "recovered",
    "completion_time_s",
    "status",
    "upper_bound",
    "runtime_s",
)


@dataclass(frozen=True, slots=True)
class RunRow:
    """One run's outcome. A failed run has status "error", no objective, and its message in `error`."""

    scenario: str
    method: str
    seed: int
    uav_count: int
    objective: float | None
    recovered: int | None
    completion_time_s: float | None
    status: str  # the solver's status (optimal | feasible | infeasible), or "error"
    upper_bound: float | None
    runtime_s: float  # the planner's own runtime; for an error, the time until it raised
    wall_s: float  # the whole run in its task (scenario built, planned): what gcs.study.batching estimates from
    time_limited: bool = False  # solver.time_limit_s cut the search: the result depends on the machine's speed
    error: str | None = None
    error_kind: ErrorKind | None = None

    @property
    def key(self) -> RunKey:
        return RunKey(self.scenario, self.method, self.seed)

    @property
    def failed(self) -> bool:
        return self.status == ERROR_STATUS

    @classmethod
    def error_row(cls, run: Run, message: str, kind: ErrorKind, elapsed_s: float) -> RunRow:
        """A run that gave no plan: status "error", no objective, the message kept."""
        return cls(
            scenario=run.instance.name,
            method=run.method.name,
            seed=run.seed,
            uav_count=run.instance.uav_count,
            objective=None,
            recovered=None,
            completion_time_s=None,
            status=ERROR_STATUS,
            upper_bound=None,
            runtime_s=elapsed_s,
            wall_s=elapsed_s,
            error=message,
            error_kind=kind,
        )

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RunRow:
        return cls(**data)

    def csv_fields(self) -> list[str]:
        """The row of results.csv: floats in full precision (repr), an absent value as an empty field."""
        values = (
            self.scenario,
            self.method,
            self.seed,
            self.uav_count,
            self.objective,
            self.recovered,
            self.completion_time_s,
            self.status,
            self.upper_bound,
            self.runtime_s,
        )
        return [_csv_text(value) for value in values]


def _csv_text(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)
