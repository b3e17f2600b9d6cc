"""A study's directory: its spec digest (study.json), and one JSON-lines file per finished task in batches/.

Each batch file is written whole or not at all (a temporary file in batches/, flushed to disk, then renamed
over its name), so a study killed at any moment leaves complete batch files and perhaps a temporary one, which
the next open removes. A rerun reads the rows of batches/ and runs only the rest; a row is keyed by its run, so a
run found twice counts once (BatchStore.read_rows says which).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from gcs.errors import ServiceError
from gcs.study.rows import RunRow
from gcs.study.spec import RunKey, Study

STUDY_FILE = "study.json"
BATCHES_DIR = "batches"
BATCH_SUFFIX = ".jsonl"
TEMP_SUFFIX = ".partial"


class StudyDirectoryError(ServiceError):
    """The --out directory cannot hold this study: another study's, not a study's, or not writable."""

    http_status = 409


def write_atomically(path: Path, text: str) -> None:
    """Write text to path so that path holds either its old content or all of text, never a part."""
    handle, temp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temp_name, path)
    except BaseException:
        Path(temp_name).unlink(missing_ok=True)
        raise


class BatchStore:
    """The batches/ of one study directory, opened for one study (open_store checks it is the same)."""

    def __init__(self, out_dir: Path):
        self.out_dir = out_dir
        self.batches_dir = out_dir / BATCHES_DIR

    def batch_files(self) -> list[Path]:
        return sorted(self.batches_dir.glob(f"*{BATCH_SUFFIX}"))

    def read_rows(self) -> dict[RunKey, RunRow]:
        """Every row of batches/, by run: of a run found twice, the first in file-name order, except that a row
        of a task lost on the cluster (error_kind "task") gives way to the run's row from a later attempt."""
        rows: dict[RunKey, RunRow] = {}
        for path in self.batch_files():
            for row in read_batch(path):
                kept = rows.get(row.key)
                if kept is None or (kept.error_kind == "task" and row.error_kind != "task"):
                    rows[row.key] = row
        return rows

    def write(self, task_id: str, rows: Iterable[RunRow]) -> Path:
        path = self.batches_dir / f"{task_id}{BATCH_SUFFIX}"
        text = "".join(json.dumps(row.to_json(), separators=(",", ":")) + "\n" for row in rows)
        write_atomically(path, text)
        return path


def read_batch(path: Path) -> list[RunRow]:
    """The rows of one batch file (whole, since written atomically)."""
    with path.open(encoding="utf-8") as file:
        return [RunRow.from_json(json.loads(line)) for line in file if line.strip()]


def open_store(study: Study, out_dir: Path) -> BatchStore:
    """The study directory for this study, created if new; the same study's directory is resumed.

    Raises
    ------
    StudyDirectoryError
        out_dir holds another spec's study (another digest), or files that are not a study's, or cannot be
        written.
    """
    study_file = out_dir / STUDY_FILE
    try:
        if study_file.exists():
            _check_same_study(study, study_file)
        elif out_dir.exists() and any(out_dir.iterdir()):
            raise StudyDirectoryError(
                f"{out_dir} is not empty and holds no {STUDY_FILE}: it is not a study's directory; "
                "give a new or empty directory to --out"
            )
        store = BatchStore(out_dir)
        store.batches_dir.mkdir(parents=True, exist_ok=True)
        if not study_file.exists():
            record = {"name": study.name, "spec": study.source, "spec_digest": study.digest, "runs": study.run_count}
            write_atomically(study_file, json.dumps(record, indent=2) + "\n")
        for partial in store.batches_dir.glob(f".*{TEMP_SUFFIX}"):
            partial.unlink()  # a batch whose writing was interrupted: its task runs again
    except NotADirectoryError:
        raise StudyDirectoryError(f"{out_dir} is a file, not a directory: give a directory to --out") from None
    except OSError as error:
        raise StudyDirectoryError(f"cannot use {out_dir} for the study: {error.strerror or error}") from None
    return store


def _check_same_study(study: Study, study_file: Path) -> None:
    try:
        recorded = json.loads(study_file.read_text(encoding="utf-8"))
        digest = recorded["spec_digest"]
    except (ValueError, KeyError, TypeError):
        raise StudyDirectoryError(
            f"{study_file} is not a study record (no spec_digest): give another --out directory"
        ) from None
    if digest != study.digest:
        raise StudyDirectoryError(
            f"{study_file.parent} holds the results of a different study spec ({recorded.get('spec', '?')}, "
            f"digest {str(digest)[:12]}; this spec's is {study.digest[:12]}): give another --out directory, "
            "or delete that one to start again"
        )
