"""Digests of the plans of the bundled examples and of seeded synthetic swarms, for showing that a refactor
changes no plan: run it before and after, and compare (`--check FILE` does).

Each line is a scenario name and the SHA-256 of its plan JSON with the run time taken out (the only field that
differs between two runs of the same plan). Same seed, same plan, so the digests are stable; the time limit is
raised to an hour so that a loaded machine cannot cut a search short (the only thing that would change a plan).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path as FilePath

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.convert import plan_to_model  # noqa: E402
from gcs.scenario_io import load_scenario, to_problem  # noqa: E402
from gcs.schemas import ScenarioModel  # noqa: E402
from gcs.synthetic import SyntheticSwarm, synthetic_scenario  # noqa: E402
from planner.solve import plan_recovery  # noqa: E402

SYNTHETIC = ((30, 0), (100, 1), (200, 2))


def scenarios() -> Iterator[tuple[str, ScenarioModel]]:
    for path in sorted((ROOT / "examples").glob("swarm*.json")):
        yield path.stem, load_scenario(path)
    for uav_count, seed in SYNTHETIC:
        yield f"synthetic{uav_count}_seed{seed}", synthetic_scenario(SyntheticSwarm(uav_count, seed))
    for path in sorted((ROOT / "examples").glob("swarm30*.json")):
        scenario = load_scenario(path)
        yield (
            f"{path.stem}_ga",
            scenario.model_copy(update={"solver": scenario.solver.model_copy(update={"method": "ga"})}),
        )


def digest(scenario: ScenarioModel) -> str:
    scenario = scenario.model_copy(update={"solver": scenario.solver.model_copy(update={"time_limit_s": 3600.0})})
    document = plan_to_model(plan_recovery(to_problem(scenario)), scenario).model_dump(mode="json")
    document["solver"].pop("runtime_s")
    return hashlib.sha256(json.dumps(document, sort_keys=True).encode()).hexdigest()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", metavar="FILE", help="compare with digests written by an earlier run")
    args = parser.parse_args()
    lines = [f"{name} {digest(scenario)}" for name, scenario in scenarios()]
    if not args.check:
        print("\n".join(lines))
        return 0
    expected = FilePath(args.check).read_text().split("\n")
    changed = [a.split()[0] for a, b in zip(lines, expected, strict=False) if a != b]
    print(f"{len(lines)} plans, {len(changed)} changed" + (f": {', '.join(changed)}" if changed else ""))
    return 1 if changed or len(lines) != len([e for e in expected if e]) else 0


if __name__ == "__main__":
    raise SystemExit(main())
