"""`recovery study` throughput: the paper's six examples with methods ga (Table 5) and auto, on 1 worker (serial,
in this process) and on a LocalCluster of 2 worker processes, a few seeds each, and the speed-up.

The peer is the same study, same machine, same run: serial against distributed. Rows are compared too (they
must be identical but for runtime_s). Prints the load average, since other jobs on a small machine take cores
the workers would use. `make study` (100 seeds) is extrapolated from the runs per second measured here.

    .venv/bin/python bench/bench_study.py [--seeds 6]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs.study.executors import open_executor  # noqa: E402
from gcs.study.runner import run_study  # noqa: E402
from gcs.study.spec import load_study  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NAMES = [f"swarm{n}_{route}" for n in (10, 20, 30) for route in ("straight", "maneuvering")]
# make study's spec, examples/study_table6.json: 100 seeds.
TABLE6_SEEDS = 100


def _spec(seeds: int) -> dict:
    return {
        "name": "bench_study",
        "scenarios": [{"name": name, "file": str(EXAMPLES / f"{name}.json")} for name in NAMES],
        # Table 5's GA; a time limit it never reaches, so the rows do not depend on the load.
        "methods": [
            {"name": "ga", "solver": {"method": "ga", "time_limit_s": 600}},
            {"name": "auto", "solver": {"method": "auto"}},
        ],
        "seeds": {"start": 0, "count": seeds},
    }


def _rows_without_runtime(out_dir: Path) -> list[list[str]]:
    lines = (out_dir / "results.csv").read_text().splitlines()
    return [line.split(",")[:-1] for line in lines]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=6)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        spec_path = Path(folder, "spec.json")
        spec_path.write_text(json.dumps(_spec(args.seeds)))
        study = load_study(spec_path)
        print(f"{study.run_count} runs: {len(NAMES)} examples x (ga, auto) x {args.seeds} seeds")
        rates = {}
        for workers in (1, 2):
            load_before = os.getloadavg()[0]
            started = time.perf_counter()
            with open_executor(None, workers) as executor:
                ready_s = time.perf_counter() - started
                outcome = run_study(study, Path(folder, f"w{workers}"), executor, progress=False, report=False)
            rates[workers] = outcome.runs_computed / outcome.elapsed_s
            print(
                f"{workers} worker{'s' if workers > 1 else ' '}: {outcome.elapsed_s:6.1f} s for the runs "
                f"({rates[workers]:.2f} runs/s, {outcome.tasks_run} tasks), executor ready in {ready_s:.1f} s; "
                f"load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after"
            )
        identical = _rows_without_runtime(Path(folder, "w1")) == _rows_without_runtime(Path(folder, "w2"))
        print(f"speed-up with 2 workers: {rates[2] / rates[1]:.2f}x; rows identical but runtime_s: {identical}")
        table6_runs = study.run_count // args.seeds * TABLE6_SEEDS
        print(
            f"make study ({table6_runs} runs), extrapolated: {table6_runs / rates[1] / 60:.1f} min on 1 worker, "
            f"{table6_runs / rates[2] / 60:.1f} min on 2"
        )
        summary = json.loads(Path(folder, "w1", "summary.json").read_text())
        print("mean planner runtime per run (1 worker), s:")
        for group in summary["groups"]:
            print(f"  {group['scenario']:<20} {group['method']:<5} {group['runtime_s']['mean']:.3f}")


if __name__ == "__main__":
    main()
