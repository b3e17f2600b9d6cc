"""Stage 3 separation at scale: RendezvousPlanner.plan on synthetic swarms of 30, 200 and 1000 UAVs (the
earliest-window order schedule of gcs.synthetic scenarios), the space-time box sweep of
planner.separation next to the all-pairs check it replaced, in this run.

The old planner is loaded from git (planner/separation.py and planner/rendezvous.py at OLD_COMMIT). Each
measurement runs in a child process of its own: wall time of a cold plan() and how much it raised the
child's peak RSS, then the peak memory of a second cold plan() under tracemalloc (numpy's buffers
included). The old one
runs under an address-space limit, so where it would outgrow the machine it fails with MemoryError
instead (at N = 200 it needed arrays of 614 MB each and died at 16 GB).

Windows are computed in chunks of UAVs (they are per UAV, so the table is the same), because
compute_windows at N = 1000 holds several GB of N x K arrays at once.
"""

from __future__ import annotations

import argparse
import json
import pickle
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
import types
from pathlib import Path as FilePath
from typing import Any

import numpy as np

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.scenario_io import to_problem  # noqa: E402
from gcs.synthetic import SyntheticSwarm, synthetic_scenario  # noqa: E402
from planner.local_search import earliest_window_order  # noqa: E402
from planner.problem import RecoveryProblem  # noqa: E402
from planner.route import RouteSamples  # noqa: E402
from planner.schedule import ScheduleRules  # noqa: E402
from planner.windows import compute_windows  # noqa: E402

OLD_COMMIT = "9ab0276"  # the last commit with the all-pairs check
SIZES = (30, 200, 1000)
OLD_SIZES = (30, 200)  # at 1000 the old check cannot even start
OLD_MEMORY_LIMIT_GB = 6.0

# One measurement as the child prints it in JSON: figures and flags, or {"error": why}.
Measurement = dict[str, float | str]


def earliest_window_schedule(uav_count: int, seed: int = 0) -> tuple[RecoveryProblem, RouteSamples, np.ndarray]:
    problem = to_problem(synthetic_scenario(SyntheticSwarm(uav_count, seed)))
    windows = compute_windows(problem)
    table = windows.table
    outcome = ScheduleRules(table, problem.parameters.service_time_s).evaluate(earliest_window_order(table))
    return problem, windows.samples, outcome.recovery_sample_index


def old_planner_class() -> type[Any]:
    """RendezvousPlanner as it was at OLD_COMMIT, importing its own separation module.

    Loaded from git at run time, so it has no static type beyond being a class.
    """

    def source(path: str) -> str:
        return subprocess.run(
            ["git", "-C", str(ROOT), "show", f"{OLD_COMMIT}:{path}"], check=True, capture_output=True, text=True
        ).stdout

    modules = {}
    for name, path in (("old_separation", "planner/separation.py"), ("old_rendezvous", "planner/rendezvous.py")):
        module = types.ModuleType(name)
        sys.modules[name] = module  # dataclasses look their module up while the class is built
        exec(
            compile(
                source(path).replace("from planner.separation import", "from old_separation import"),
                f"{OLD_COMMIT}:{path}",
                "exec",
            ),
            module.__dict__,
        )
        modules[name] = module
    planner_class: type[Any] = modules["old_rendezvous"].RendezvousPlanner
    return planner_class


# ----------------------------------------------------------------------------- one measurement (child)


def peak_rss_mb() -> float:
    """This process's peak resident memory. /proc's VmHWM starts afresh at exec; ru_maxrss would also
    count the parent's pages the child shared between fork and exec."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(which: str, schedule_file: str) -> Measurement:
    with open(schedule_file, "rb") as handle:
        problem, samples, recovery_sample = pickle.load(handle)
    if which == "old":
        planner_class = old_planner_class()
    else:
        from planner.rendezvous import RendezvousPlanner  # noqa: PLC0415

        planner_class = RendezvousPlanner
    rss_before_mb = peak_rss_mb()
    started = time.perf_counter()
    try:
        planner = planner_class(problem, samples)
        planned = planner.plan(recovery_sample)
    except MemoryError:
        return {
            "error": f"MemoryError after {time.perf_counter() - started:.1f} s "
            f"(address space limited to {OLD_MEMORY_LIMIT_GB:g} GB)"
        }
    wall_s = time.perf_counter() - started
    result: Measurement = {
        "wall_s": wall_s,
        "safe": planned.separation.is_safe,
        "conflicts": len(planned.separation.conflicts),
        "min_m": planned.separation.min_distance_m,
        "overall_m": planned.overall_min_distance_m,
    }
    if which == "old":
        result["pairs"] = len(planner._bounds)
        result["exact"] = len(planner._approaches)
    else:
        result["pairs"] = planner.stats.candidate_pairs
        result["exact"] = planner.stats.exact_blocks
    # Peak RSS growth over the untraced run (tracemalloc's own bookkeeping would inflate it).
    result["rss_mb"] = peak_rss_mb() - rss_before_mb
    tracemalloc.start()
    planner_class(problem, samples).plan(recovery_sample)
    result["peak_mb"] = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    return result


def run_child(which: str, schedule_file: str) -> Measurement:
    def limit_memory() -> None:
        limit = int(OLD_MEMORY_LIMIT_GB * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    done = subprocess.run(
        [sys.executable, __file__, "--child", which, schedule_file],
        capture_output=True,
        text=True,
        preexec_fn=limit_memory if which == "old" else None,
    )
    if done.returncode != 0:
        return {"error": (done.stderr.strip().splitlines() or ["failed"])[-1]}
    measurement: Measurement = json.loads(done.stdout.strip().splitlines()[-1])
    return measurement


# ----------------------------------------------------------------------------- report


def describe(result: Measurement, pairs_label: str) -> str:
    if "error" in result:
        return str(result["error"])
    return (
        f"{result['wall_s']:7.2f} s  peak {result['peak_mb']:7.1f} MB (RSS +{result['rss_mb']:5.0f} MB)  "
        f"{pairs_label} {result['pairs']:>7}  exact {result['exact']:>7}  "
        f"{'safe' if result['safe'] else 'unsafe'} ({result['conflicts']} conflicts), "
        f"min {result['min_m']:.2f} m, overall {result['overall_m']:.2f} m"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    parser.add_argument("--no-old", action="store_true", help="skip the old all-pairs check")
    parser.add_argument("--child", nargs=2, metavar=("WHICH", "SCHEDULE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(*args.child)))
        return 0
    print("plan() on the earliest-window order schedule of gcs.synthetic swarms (seed 0)")
    print("old: pairs = pairs bounded on the 5 s grid, exact = pairs computed on the 1 s grid")
    print("new: pairs = distinct pairs the box sweep passed on, exact = (pair, 60 s block)s given to the narrow phase")
    with tempfile.TemporaryDirectory() as scratch:
        for uav_count in args.sizes:
            started = time.perf_counter()
            problem, samples, recovery_sample = earliest_window_schedule(uav_count)
            schedule_file = str(FilePath(scratch) / f"schedule{uav_count}.pkl")
            with open(schedule_file, "wb") as handle:
                pickle.dump((problem, samples, recovery_sample), handle)
            print(
                f"\nN = {uav_count}: horizon {samples.times_s[-1]:.0f} s, "
                f"{int(np.count_nonzero(recovery_sample >= 0))} recovered "
                f"(schedule built in {time.perf_counter() - started:.1f} s)"
            )
            print(f"  new  {describe(run_child('new', schedule_file), 'candidate pairs')}")
            if not args.no_old and uav_count in OLD_SIZES:
                print(f"  old  {describe(run_child('old', schedule_file), 'pairs bounded')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
