"""`recovery study SPEC.json --out DIR [--scheduler ADDRESS] [--workers N]`: a Monte Carlo study of the planner
(scenarios x methods x seeds) on an in-process Dask LocalCluster, an existing Dask cluster, or serially.

Resumable: a rerun with the same --out runs only what DIR/batches/ lacks. User errors (an invalid spec or
scenario file, another study's DIR, no scheduler at ADDRESS) are exit code 2 with one line per problem on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gcs.commands.common import EXIT_USER_ERROR, Subparsers, print_error
from gcs.study.executors import SchedulerUnreachableError, default_worker_count, open_executor
from gcs.study.runner import StudyOutcome, run_study
from gcs.study.spec import InvalidStudySpecError, load_study
from gcs.study.store import StudyDirectoryError, open_store

# Some runs have no row, or their tasks were lost on the cluster: a rerun with the same --out retries them.
EXIT_INCOMPLETE = 1


def _worker_count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {text!r}")
    return value


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "study",
        help="a Monte Carlo study: scenarios x methods x seeds, on a Dask cluster, resumable",
        description="Plans every (scenario, method, seed) run of a study spec (JSON) and writes DIR/results.csv, "
        "DIR/summary.json and the report. Runs on an in-process Dask LocalCluster (one worker per core) unless "
        "--scheduler names an existing cluster. Rerun with the same --out to resume.",
    )
    parser.add_argument("spec", metavar="SPEC.json", help="the study spec (e.g. examples/study_table6.json)")
    parser.add_argument("--out", metavar="DIR", required=True, help="the study directory (new, or this study's)")
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:8786 (`dask scheduler`)"
    )
    parser.add_argument(
        "--workers",
        metavar="N",
        type=_worker_count,
        help=f"LocalCluster worker processes (default one per core: {default_worker_count()}); 0 or 1: serially here",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.scheduler is not None and args.workers is not None:
        print_error("--workers is for the local cluster; an existing cluster (--scheduler) has its own workers")
        return EXIT_USER_ERROR
    try:
        study = load_study(args.spec)
        open_store(study, Path(args.out))  # another study's directory is refused before a cluster starts
        with open_executor(args.scheduler, args.workers) as executor:
            print(
                f"study {study.name or args.spec}: {study.run_count} runs on {_where(args)} ({executor.workers} "
                f"worker{'s' if executor.workers != 1 else ''}), results in {args.out}",
                file=sys.stderr,
            )
            outcome = run_study(study, Path(args.out), executor, progress=not args.no_progress)
    except (InvalidStudySpecError, StudyDirectoryError, SchedulerUnreachableError) as error:
        print_error(str(error))
        return EXIT_USER_ERROR
    return _report(outcome)


def _where(args: argparse.Namespace) -> str:
    if args.scheduler is not None:
        return f"the cluster at {args.scheduler}"
    if args.workers is not None and args.workers <= 1:
        return "this process"
    return "a local Dask cluster"


def _report(outcome: StudyOutcome) -> int:
    rate = outcome.runs_computed / outcome.elapsed_s if outcome.elapsed_s > 0 else 0.0
    print(
        f"{outcome.runs_computed} runs in {outcome.tasks_run} tasks, {outcome.elapsed_s:.1f} s ({rate:.2f} runs/s); "
        f"{outcome.runs_already_done} already done",
        file=sys.stderr,
    )
    for name in ("results.csv", "summary.json", "errors.jsonl"):
        print(f"  wrote {outcome.out_dir / name}", file=sys.stderr)
    print(f"  {outcome.report_note}", file=sys.stderr)
    if outcome.time_limited_runs:
        print(
            f"  note: {outcome.time_limited_runs} runs stopped at solver.time_limit_s: their results depend on the "
            "machine's speed; raise time_limit_s in the spec's methods for reproducible results",
            file=sys.stderr,
        )
    if outcome.results.failed:
        print(f"  {outcome.results.failed} runs failed: see {outcome.out_dir / 'errors.jsonl'}", file=sys.stderr)
    if outcome.tasks_failed or outcome.results.missing:
        print_error(
            f"{outcome.tasks_failed} tasks were lost on the cluster and {outcome.results.missing} runs have no row: "
            "rerun with the same --out to retry them"
        )
        return EXIT_INCOMPLETE
    return 0
