"""The work a problem asks for, estimated before anything is allocated, and the caps on it.

A plan's cost grows with three products, so each has a cap (PlannerLimits) and a problem beyond any of them is
refused up front with a WorkLimitError that names the inputs and the limit, never a MemoryError halfway:

* route samples K = route length / sample spacing: every per-sample array;
* window cells N x K: stage 1 evaluates every (UAV, sample) pair (in chunks, so this is time, not memory);
* UAV-seconds N x route duration: stage 3 samples every airborne UAV over the flight to check separation,
  and paths grow with the time flown (the duration is the route length over the mother's speed, which is
  how a mother speed near zero shows up).

The memory estimate is a model fitted to measurements (bench/bench_scale.py prints it next to the measured
peak): a fixed base for the interpreter and libraries, the windows' chunk arrays, per-sample arrays, and
the separation check's boxes, proportional to the UAV-seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.errors import ProblemError

# Memory model (bytes), fitted to bench/bench_scale.py's measured peaks (102 MB at N = 30, 121 MB at 200,
# 132 MB at 500, 240-335 MB at 1000: about 1.3-2.3 bytes per UAV-second above the base) with a margin of two.
# Base: the interpreter, numpy, scipy; chunk: compute_windows' arrays (CHUNK_CELLS cells, several float64
# arrays each); per sample: route samples, clocks and index tables; per UAV-second: the separation check's
# paths, boxes and their caches.
BASE_BYTES = 100 * 2**20
WINDOW_CHUNK_BYTES = 60 * 2**20
BYTES_PER_SAMPLE = 200
BYTES_PER_UAV_SECOND = 4.0


class WorkLimitError(ProblemError):
    """The problem asks for more work than PlannerLimits allows; `limit` names the cap."""

    def __init__(self, field: str, message: str, limit: str):
        super().__init__(field, message)
        self.limit = limit


@dataclass(frozen=True, slots=True)
class PlannerLimits:
    """Caps on one plan's work. The defaults let 2000 UAVs over a 14 000 km route through on a few GB; a
    service sets its own (gcs.core.config)."""

    max_uavs: int = 2000
    max_route_samples: int = 500_000
    max_window_cells: int = 500_000_000
    max_uav_seconds: float = 3.0e8
    max_memory_bytes: int = 4 * 2**30

    def __post_init__(self) -> None:
        for name in ("max_uavs", "max_route_samples", "max_window_cells", "max_uav_seconds", "max_memory_bytes"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0):
                raise ValueError(f"PlannerLimits.{name} must be positive, got {value!r}")


@dataclass(frozen=True, slots=True)
class WorkEstimate:
    uav_count: int
    route_samples: int
    window_cells: int
    route_duration_s: float
    uav_seconds: float
    memory_bytes: int


def estimate_work(
    uav_count: int, route_length_m: float, sample_spacing_m: float, mother_speed_m_s: float
) -> WorkEstimate:
    samples = int(route_length_m / sample_spacing_m) + 2
    duration_s = route_length_m / mother_speed_m_s
    uav_seconds = uav_count * duration_s
    memory = BASE_BYTES + WINDOW_CHUNK_BYTES + BYTES_PER_SAMPLE * samples + BYTES_PER_UAV_SECOND * uav_seconds
    return WorkEstimate(uav_count, samples, uav_count * samples, duration_s, uav_seconds, int(memory))


def check_work(estimate: WorkEstimate, limits: PlannerLimits) -> None:
    """WorkLimitError for the first cap the estimate exceeds. Fields are the planner's (gcs maps them)."""
    e = estimate
    if e.uav_count > limits.max_uavs:
        raise WorkLimitError(
            "uavs",
            f"{e.uav_count} UAVs is more than the {limits.max_uavs} one plan may hold (max_uavs): split the swarm",
            "max_uavs",
        )
    if e.route_samples > limits.max_route_samples:
        raise WorkLimitError(
            "parameters.sample_spacing_m",
            f"the route sampled at this spacing makes {e.route_samples} samples, more than the "
            f"{limits.max_route_samples} allowed (max_route_samples): use a coarser "
            "sample spacing or a shorter route",
            "max_route_samples",
        )
    if e.window_cells > limits.max_window_cells:
        raise WorkLimitError(
            "uavs",
            f"{e.uav_count} UAVs x {e.route_samples} route samples = "
            f"{e.window_cells:.3g} window cells, more than the {limits.max_window_cells:.3g} "
            "allowed (max_window_cells): fewer UAVs, a shorter route or a coarser sample "
            "spacing",
            "max_window_cells",
        )
    if e.uav_seconds > limits.max_uav_seconds:
        raise WorkLimitError(
            "parameters.mother_speed_m_s",
            f"the mother flies her route in {e.route_duration_s:.3g} s, so {e.uav_count} UAVs "
            f"make {e.uav_seconds:.3g} UAV-seconds of flight to plan and check, more than the "
            f"{limits.max_uav_seconds:.3g} allowed (max_uav_seconds): check the mother's speed "
            "(m/s), or plan fewer UAVs or a shorter route",
            "max_uav_seconds",
        )
    if e.memory_bytes > limits.max_memory_bytes:
        raise WorkLimitError(
            "uavs",
            f"this plan would need about {e.memory_bytes / 2**30:.1f} GiB, more than the "
            f"{limits.max_memory_bytes / 2**30:.1f} GiB allowed (max_memory_bytes): fewer "
            "UAVs or a shorter route",
            "max_memory_bytes",
        )


def combine_work(per_mother: list[WorkEstimate]) -> WorkEstimate:
    """The work of one swarm planned with several mothers, from each mother's own estimate.

    Windows are computed per (UAV, mother), so samples and window cells add up; the UAVs fly (and the separation
    check follows them) until the last mother's route ends, so UAV-seconds are those of the longest route. The
    memory model is estimate_work's, with the fixed parts counted once.
    """
    if not per_mother:
        raise ValueError("combine_work needs at least one mother's estimate")
    uav_count = per_mother[0].uav_count
    samples = sum(e.route_samples for e in per_mother)
    duration_s = max(e.route_duration_s for e in per_mother)
    uav_seconds = uav_count * duration_s
    memory = BASE_BYTES + WINDOW_CHUNK_BYTES + BYTES_PER_SAMPLE * samples + BYTES_PER_UAV_SECOND * uav_seconds
    return WorkEstimate(
        uav_count, samples, sum(e.window_cells for e in per_mother), duration_s, uav_seconds, int(memory)
    )
