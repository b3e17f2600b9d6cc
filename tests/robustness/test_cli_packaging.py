"""Issue 9, item 10 (first use): what the package and the image ship, and the image's health check.

Docker cannot run here, so the Dockerfile is checked statically, and its HEALTHCHECK command itself is
run against a real `recovery serve` (healthy), then against nothing (unhealthy).
"""

from __future__ import annotations

import ast
import glob
import json
import os
import re
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

pytestmark = pytest.mark.timeout(120)
REPO = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
DOCKERFILE = (REPO / "Dockerfile").read_text()


def test_the_license_is_an_spdx_string_with_a_setuptools_that_reads_it():
    assert PYPROJECT["project"]["license"] == "MIT"
    requires = PYPROJECT["build-system"]["requires"]
    setuptools = [r for r in requires if r.startswith("setuptools")]
    assert setuptools and re.fullmatch(r"setuptools>=(\d+)", setuptools[0])
    assert int(setuptools[0].split(">=")[1]) >= 77  # the first setuptools that takes SPDX license strings


def test_mavsdk_is_a_test_dependency_only_and_no_runtime_module_imports_it():
    runtime = " ".join(PYPROJECT["project"]["dependencies"]).lower()
    assert "mavsdk" not in runtime
    test_extras = PYPROJECT["project"]["optional-dependencies"]["test"]
    assert any(requirement.lower().startswith("mavsdk") for requirement in test_extras)
    importers = []
    for package in ("planner", "links", "sim", "gcs"):
        for file in (REPO / package).rglob("*.py"):
            for node in ast.walk(ast.parse(file.read_text(), str(file))):
                names = (
                    [alias.name for alias in node.names]
                    if isinstance(node, ast.Import)
                    else [node.module or ""]
                    if isinstance(node, ast.ImportFrom)
                    else []
                )
                if any(name.split(".")[0] == "mavsdk" for name in names):
                    importers.append(str(file.relative_to(REPO)))
    assert importers == []


def test_every_example_is_a_data_file_of_the_wheel():
    data_files = PYPROJECT["tool"]["setuptools"]["data-files"]
    shipped = {
        Path(match).name
        for patterns in data_files.values()
        for pattern in patterns
        for match in glob.glob(str(REPO / pattern))
    }
    assert shipped == {file.name for file in (REPO / "examples").glob("*.json")}
    assert len(shipped) == 9  # six of the paper, table1_cases, two_mothers_60, study_table6
    assert list(data_files) == ["share/swarm-recovery/examples"]


def test_the_image_copies_the_examples_runs_unprivileged_and_keeps_the_database_on_data():
    assert re.search(r"^COPY examples \./examples$", DOCKERFILE, re.MULTILINE)
    assert re.search(r"^USER recovery$", DOCKERFILE, re.MULTILINE)
    assert "useradd --create-home --uid 10001 recovery" in DOCKERFILE
    assert "chown recovery:recovery /data" in DOCKERFILE
    assert "RECOVERY_DATABASE_PATH=/data/recovery.sqlite3" in DOCKERFILE
    # The Dockerfile says how to make a bind-mounted /data writable for uid 10001.
    assert "chown 10001:10001" in DOCKERFILE and '--user "$(id -u):$(id -g)"' in DOCKERFILE


def _healthcheck_argv() -> list[str]:
    match = re.search(r"^HEALTHCHECK (?P<options>.*?)\\\n\s+CMD (?P<argv>\[.*\])$", DOCKERFILE, re.MULTILINE)
    assert match, "no HEALTHCHECK ... CMD [exec form] in the Dockerfile"
    assert "--timeout=" in match.group("options") and "--interval=" in match.group("options")
    argv = json.loads(match.group("argv"))
    assert argv[0] == "python" and "127.0.0.1" in argv[-1] and "/health" in argv[-1]
    return [sys.executable, *argv[1:]]


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_the_image_healthcheck_passes_against_a_running_service_and_fails_without_one(tmp_path):
    argv = _healthcheck_argv()
    port = _free_port()
    env = {key: value for key, value in os.environ.items() if not key.startswith("RECOVERY_")}
    env.update(
        RECOVERY_PORT=str(port),
        RECOVERY_DATABASE_PATH=str(tmp_path / "recovery.sqlite3"),
        RECOVERY_PLANNING_EXECUTOR="thread",
    )
    service = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "serve"],
        env=env,
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        healthy = False
        while time.monotonic() < deadline and not healthy:
            healthy = subprocess.run(argv, env=env, capture_output=True, timeout=10).returncode == 0
            if not healthy:
                assert service.poll() is None, "the service exited"
                time.sleep(0.2)
        assert healthy
    finally:
        service.terminate()
        service.wait(timeout=30)
    assert subprocess.run(argv, env=env, capture_output=True, timeout=10).returncode != 0


def test_the_readme_links_design_notes_that_a_clone_has():
    readme = (REPO / "README.md").read_text()
    assert "../shared/DESIGN.md" not in readme
    assert "](docs/DESIGN.md)" in readme and (REPO / "docs" / "DESIGN.md").is_file()
    for target in re.findall(r"\]\(((?!https?:|#)[^)]+)\)", readme):  # every relative link resolves
        assert (REPO / target.split("#")[0]).exists(), target
