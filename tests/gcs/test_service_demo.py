"""tools/demo.py starts its service with an environment of its own (nothing RECOVERY_* inherited from the
caller) and does not keep the service log open."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path as FilePath

import pytest

REPO = FilePath(__file__).resolve().parents[2]


@pytest.fixture
def demo():
    spec = importlib.util.spec_from_file_location("demo_under_test", REPO / "tools" / "demo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_service_gets_no_recovery_variable_from_the_caller(demo, tmp_path, monkeypatch):
    for name, value in (
        ("RECOVERY_API_TOKEN", "callers-token"),
        ("RECOVERY_SIGNING_PASSPHRASE", "callers-key"),
        ("RECOVERY_ORIGIN_LAT_DEG", "45"),
        ("RECOVERY_UAV_SYSTEM_IDS", "1,2"),
        ("RECOVERY_MOTHER_SYSTEM_ID", "7"),
    ):
        monkeypatch.setenv(name, value)
    monkeypatch.setenv("DEMO_UNRELATED", "kept")
    started = {}

    class FakePopen:
        def __init__(self, command, cwd, env, stdout, stderr):
            started.update(command=command, env=env, log=stdout)

    monkeypatch.setattr(demo.subprocess, "Popen", FakePopen)
    origin = json.loads(demo.SCENARIO.read_text())["origin"]
    demo.start_service(14550, 8123, tmp_path, origin)
    env = started["env"]
    assert {name: value for name, value in env.items() if name.startswith("RECOVERY_")} == {
        "RECOVERY_DATABASE_PATH": str(tmp_path / "recovery.sqlite3"),
        "RECOVERY_MOTHER_SYSTEM_ID": str(demo.MOTHER_SYSTEM_ID),
        "RECOVERY_POSITION_RATE_HZ": str(demo.POSITION_RATE_HZ),
        "RECOVERY_ORIGIN_LAT_DEG": str(origin["lat_deg"]),
        "RECOVERY_ORIGIN_LON_DEG": str(origin["lon_deg"]),
        "RECOVERY_ORIGIN_ALT_M": str(origin["alt_m"]),
        "RECOVERY_TLOG_DIR": str(tmp_path / "tlogs"),
    }
    assert env["DEMO_UNRELATED"] == "kept"
    assert started["command"][:4] == [sys.executable, "-m", "gcs.cli", "serve"]
    assert "127.0.0.1" in started["command"]
    assert started["log"].closed  # the child has its own descriptor; ours is not leaked
