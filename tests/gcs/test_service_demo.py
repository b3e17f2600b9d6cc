"""tools/demo.py starts its service with an environment of its own (nothing RECOVERY_* inherited from the
caller) and does not keep the service log open; with several mothers it tells the service them all."""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path as FilePath

import pytest

REPO = FilePath(__file__).resolve().parents[2]


@pytest.fixture
def demo(monkeypatch):
    spec = importlib.util.spec_from_file_location("demo_under_test", REPO / "tools" / "demo.py")
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)  # its dataclasses look their module up there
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


def _fake_popen(demo, monkeypatch) -> dict:
    started: dict = {}

    class FakePopen:
        def __init__(self, command, cwd, env, stdout, stderr):
            started.update(command=command, env=env)

    monkeypatch.setattr(demo.subprocess, "Popen", FakePopen)
    return started


def test_the_default_scenario_is_flown_as_before(demo):
    args = demo.build_parser().parse_args([])
    settings = demo.demo_settings(args, demo.load_scenario(demo.SCENARIO))
    assert (settings.speedup, settings.lead_time_s, settings.out) == (25.0, 120.0, REPO / "demo-out")
    assert settings.mother_ids == (250,) and not settings.several_mothers
    assert settings.service_env == {}


def test_two_mothers_are_all_told_to_the_service(demo, tmp_path, monkeypatch):
    path = REPO / "examples" / "two_mothers_60.json"
    args = demo.build_parser().parse_args(["--scenario", str(path)])
    settings = demo.demo_settings(args, demo.load_scenario(path))
    assert settings.several_mothers and settings.mother_ids == (250, 251)
    assert settings.speedup == demo.MOTHERS_SPEEDUP and settings.lead_time_s == demo.MOTHERS_LEAD_TIME_S
    assert settings.out == REPO / "demo-out" / "two_mothers_60"
    started = _fake_popen(demo, monkeypatch)
    origin = json.loads(path.read_text())["origin"]
    demo.start_service(14550, 8123, tmp_path, origin, settings.service_env)
    env = started["env"]
    assert env["RECOVERY_MOTHER_SYSTEM_IDS"] == "250,251" and env["RECOVERY_MOTHER_SYSTEM_ID"] == "250"
    # One position every 1 / MOTHERS_POSITIONS_PER_SIM_S simulated seconds at the demo's speedup.
    rate_hz = float(env["RECOVERY_POSITION_RATE_HZ"])
    assert rate_hz == demo.MOTHERS_SPEEDUP * demo.MOTHERS_POSITIONS_PER_SIM_S
    assert env["RECOVERY_ORIGIN_LAT_DEG"] == str(origin["lat_deg"]) != "0.0"
    # What the service makes of that environment: both mothers, the example's origin.
    from gcs.core.config import Settings

    for name in [name for name in os.environ if name.startswith("RECOVERY_")]:
        monkeypatch.delenv(name)
    for name, value in env.items():
        if name.startswith("RECOVERY_"):
            monkeypatch.setenv(name, value)
    service = Settings()
    assert service.mother_system_id_list == (250, 251) and service.origin_lat_deg == origin["lat_deg"]


def test_a_uav_captured_by_another_mother_counts_against_the_one_it_was_planned_for(demo):
    def uav(uav_id, planned, by, error_m):
        return {
            "id": uav_id,
            "planned_recovered": planned is not None,
            "planned_mother_system_id": planned,
            "captured_by_mother_system_id": by,
            "error_at_planned_instant_m": error_m,
        }

    uavs = [uav(1, 250, 250, 2.0), uav(2, 250, 251, 4.0), uav(3, 251, 251, 1.0), uav(4, None, None, None)]
    summaries = demo._mother_summaries(uavs, (250, 251))
    assert summaries == [
        {
            "system_id": 250,
            "planned": 2,
            "captured": 1,
            "error_at_planned_instant_median_m": 3.0,
            "error_at_planned_instant_worst_m": 4.0,
        },
        {
            "system_id": 251,
            "planned": 1,
            "captured": 1,
            "error_at_planned_instant_median_m": 1.0,
            "error_at_planned_instant_worst_m": 1.0,
        },
    ]
