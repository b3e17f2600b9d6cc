"""Shared by the study tests: specs written beside the test, a real LocalCluster, results compared without times."""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from distributed import Client, LocalCluster

EXAMPLES = Path(__file__).parents[2] / "examples"


def write_spec(folder: Path, spec: dict, name: str = "spec.json") -> Path:
    path = folder / name
    path.write_text(json.dumps(spec), encoding="utf-8")
    return path


def example(name: str) -> str:
    return str(EXAMPLES / f"{name}.json")


@contextmanager
def local_cluster(workers: int = 2) -> Iterator[Client]:
    """A real LocalCluster of worker processes on loopback, closed however the test ends."""
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        host="127.0.0.1",
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # its HTTP server on a free loopback port
    )
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def results_without_runtime(out_dir: Path) -> list[dict[str, str]]:
    """results.csv's rows with runtime_s left out (the only column that depends on the machine)."""
    with (out_dir / "results.csv").open(encoding="utf-8", newline="") as file:
        rows = list(csv.DictReader(file))
    for row in rows:
        del row["runtime_s"]
    return rows


def batch_keys(out_dir: Path) -> list[tuple[str, str, int]]:
    """Every run key in every batch file, repeats included."""
    keys = []
    for path in sorted((out_dir / "batches").glob("*.jsonl")):
        for line in path.read_text(encoding="utf-8").splitlines():
            row = json.loads(line)
            keys.append((row["scenario"], row["method"], row["seed"]))
    return keys
