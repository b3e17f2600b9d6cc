"""Issue 9, item 9: hostile input files and settings give one error line and exit 2, never a traceback.

Each case runs the real console entry point (`python -m gcs.cli`) in its own process, as a user would, and
checks the exit code, that stderr is one line with no "Traceback", and that the line names the problem
(the field, where there is one). The processes run side by side, so the whole file takes a few seconds.
"""

from __future__ import annotations

import json
import os
import socket
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from gcs import package_version
from gcs.scenario_io import MAX_SCENARIO_BYTES
from tests.gcs.conftest import hand_made_scenario_data

pytestmark = pytest.mark.timeout(120)
REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "swarm10_straight.json"
# A wait well beyond what any refusal takes; a command that started for real instead would hit it.
PROCESS_TIMEOUT_S = 60


def _scenario_text(edit=None) -> str:
    data = hand_made_scenario_data()
    if edit is not None:
        edit(data)
    return json.dumps(data)


def _with_literal(path: tuple, literal: str) -> str:
    """The hand-made scenario as text, with the value at `path` replaced by a raw JSON literal."""
    marker = "__LITERAL__"

    def put(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = marker

    return _scenario_text(put).replace(f'"{marker}"', literal)


def _deep(levels: int) -> str:
    return _scenario_text().replace('"name": "hand-made"', '"name": ' + "[" * levels + "]" * levels)


# (id, file bytes, words the one error line must contain)
SCENARIO_CASES = [
    ("5000-digit id", _with_literal(("uavs", 0, "id"), "9" * 5000).encode(), ["uavs[0].id", "5000 digits"]),
    (
        "5000-digit position",
        _with_literal(("uavs", 1, "east_m"), "-" + "7" * 5000).encode(),
        ["uavs[1].east_m", "5000 digits"],
    ),
    (
        "int beyond float range",
        _with_literal(("mother", "speed_m_s"), "1" + "0" * 400).encode(),
        ["mother.speed_m_s", "401 digits"],
    ),
    (
        "float literal beyond float range",
        _with_literal(("uavs", 0, "north_m"), "1e400").encode(),
        ["uavs[0].north_m", "beyond the range"],
    ),
    (
        "1e308 in a position",
        _scenario_text(lambda d: d["uavs"][2].update(east_m=1e308)).encode(),
        ["uavs[2].east_m", "out of range"],
    ),
    (
        "-1e308 in a heading",
        _scenario_text(lambda d: d["uavs"][0].update(heading_deg=-1e308)).encode(),
        ["uavs[0].heading_deg", "out of range"],
    ),
    (
        "1e-300 mother speed",
        _scenario_text(lambda d: d["mother"].update(speed_m_s=1e-300)).encode(),
        ["mother.speed_m_s"],
    ),
    (
        "1e300 m segment",
        _scenario_text(lambda d: d["mother"]["route"]["segments"][0].update(length_m=1e300)).encode(),
        ["mother.route.segments[0].length_m", "out of range"],
    ),
    (
        "negative seed",
        _scenario_text(lambda d: d.update(solver={"method": "ga", "seed": -1})).encode(),
        ["solver.seed", "greater than or equal to 0"],
    ),
    ("NaN", _with_literal(("recovery",), '{"alpha": NaN}').encode(), ["recovery.alpha", "NaN"]),
    ("deep nesting beyond the JSON reader", _deep(100_000).encode(), ["nested far too deeply"]),
    ("deep nesting the reader takes", _deep(200).encode(), ["name[0]", "nested too deeply"]),
    ("not UTF-8", _scenario_text().encode().replace(b"hand-made", b"hand\xff\xfemade"), ["not UTF-8", "line 1 column"]),
    ("UTF-16", _scenario_text().encode("utf-16"), ["not UTF-8"]),
    ("not an object", b"[1, 2]", ["must be a JSON object"]),
    ("syntax error", b'{"uavs": [}', ["not valid JSON", "line 1 column 11"]),
    ("too large", b" " * (MAX_SCENARIO_BYTES + 1), ["larger than"]),
]


# `recovery sim` reads files with the same reader; these show it (each process costs a second of imports).
SIM_CASES = {
    "5000-digit id",
    "float literal beyond float range",
    "1e-300 mother speed",
    "1e300 m segment",
    "deep nesting beyond the JSON reader",
    "not UTF-8",
    "too large",
}


def _start(argv: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        **kwargs,
    )


def _assert_one_line_exit_2(process: subprocess.Popen, words: list[str]) -> str:
    try:
        out, err = process.communicate(timeout=PROCESS_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        raise AssertionError(f"{process.args} did not stop: it was not refused") from None
    assert process.returncode == 2, (process.returncode, err[-2000:])
    assert "Traceback" not in err and out == "", err[-2000:]
    lines = err.strip().splitlines()
    assert len(lines) == 1, err[-2000:]
    assert lines[0].startswith("recovery: error: "), lines[0]
    for word in words:
        assert word in lines[0], (word, lines[0][:500])
    return lines[0]


def _run_all(cases: list[tuple[list[str], list[str]]]) -> None:
    """Start every command at once, then check each: a few seconds in all instead of one per case."""
    started = [(_start(argv), words) for argv, words in cases]
    for process, words in started:
        _assert_one_line_exit_2(process, words)


def test_hostile_scenario_files_are_one_line_and_exit_2_for_plan_and_sim(tmp_path):
    cases = []
    for name, data, words in SCENARIO_CASES:
        file = tmp_path / f"{name.replace(' ', '_')}.json"
        file.write_bytes(data)
        cases.append((["plan", str(file)], words))
        if name in SIM_CASES:
            cases.append((["sim", str(file), "--duration-s", "1"], words))
    _run_all(cases)


def test_hostile_plan_files_are_one_line_and_exit_2_for_mission_and_upload(tmp_path):
    cases = []
    for name, data, words in [
        ("deep", b"[" * 100_000 + b"]" * 100_000, ["nested far too deeply"]),
        ("latin1", '{"uavs": [], "name": "Zürich"}'.encode("latin-1"), ["not UTF-8"]),
        ("digits", b'{"uavs": [{"id": ' + b"1" * 5000 + b"}]}", ["uavs[0].id", "5000 digits"]),
    ]:
        file = tmp_path / f"{name}.plan.json"
        file.write_bytes(data)
        cases.append((["mission", str(file), "--uav", "1"], ["invalid plan", *words]))
        cases.append((["upload", str(file), "--connect", "udpout:127.0.0.1:9"], ["invalid plan", *words]))
    _run_all(cases)


def test_mission_output_that_cannot_be_written_is_one_line_and_exit_2(tmp_path):
    plan = tmp_path / "plan.json"
    result = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "plan", str(EXAMPLE), "-o", str(plan)],
        capture_output=True,
        text=True,
        timeout=PROCESS_TIMEOUT_S,
        cwd=REPO,
    )
    assert result.returncode == 0, result.stderr
    recovered = json.loads(plan.read_text())["sequence"][0]
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    _assert_one_line_exit_2(
        _start(["mission", str(plan), "--uav", str(recovered), "-o", str(blocker / "mission.json")]),
        ["cannot write", "mission.json"],
    )


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _serve(*argv: str, database: Path | str) -> subprocess.Popen:
    env = {key: value for key, value in os.environ.items() if not key.startswith("RECOVERY_")}
    return _start(["serve", "--port", str(_free_port()), "--database", str(database), *argv], env=env)


def test_serve_refuses_bad_mavlink_urls_with_one_line(tmp_path):
    database = tmp_path / "ok.sqlite3"
    cases = [
        (["--mavlink", "bogus:1.2.3"], ["'bogus:1.2.3'", "udpin:HOST:PORT"]),
        (["--mavlink", "udpin:127.0.0.1:99999"], ["udpin:127.0.0.1:99999", "port in 0..65535"]),
        (["--mavlink", "udpout:no-such-host.invalid:14550"], ["unknown host", "no-such-host.invalid"]),
        (["--mavlink", "udpin:192.0.2.1:14550"], ["cannot listen on 192.0.2.1:14550"]),  # not this machine's
        (["--mavlink", "/dev/no-such-serial-port,57600"], ["/dev/no-such-serial-port", "does not exist"]),
        (["--mavlink", str(EXAMPLE)], ["regular file, not a serial device"]),
    ]
    started = [(_serve(*argv, database=database), words) for argv, words in cases]
    for process, words in started:
        _assert_one_line_exit_2(process, words)


def test_serve_refuses_a_database_it_cannot_write_with_one_line(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    directory = tmp_path / "a-directory"
    directory.mkdir()
    locked = tmp_path / "locked.sqlite3"
    holder = sqlite3.connect(locked)
    holder.execute("CREATE TABLE t (x)")
    holder.execute("BEGIN EXCLUSIVE")  # another process's write lock, held for the whole check
    try:
        started = [
            (_serve(database=blocker / "recovery.sqlite3"), ["cannot create the database directory", "a-file"]),
            (_serve(database=directory), ["is a directory"]),
            (_serve(database=locked), ["cannot write the database", "locked"]),
            (_serve("--port", "70000", database=tmp_path / "ok.sqlite3"), ["invalid settings", "RECOVERY_PORT"]),
        ]
        for process, words in started:
            _assert_one_line_exit_2(process, words)
    finally:
        holder.close()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_serve_refuses_a_read_only_directory_with_one_line(tmp_path):
    read_only = tmp_path / "read-only"
    read_only.mkdir()
    read_only.chmod(0o555)
    try:
        _assert_one_line_exit_2(_serve(database=read_only / "recovery.sqlite3"), ["cannot write the database"])
    finally:
        read_only.chmod(0o755)


def test_version_is_the_installed_distributions():
    result = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "--version"],
        capture_output=True,
        text=True,
        timeout=PROCESS_TIMEOUT_S,
        cwd=REPO,
    )
    assert result.returncode == 0 and result.stdout.strip() == f"recovery {package_version()}"
    assert package_version()[0].isdigit()
