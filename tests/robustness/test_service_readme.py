"""Issue 9, must-show: the README's error table covers 401, 404, 409, 413, 422, 503 and 504 with the limits
and the settings behind them, and every service setting is documented."""

from __future__ import annotations

import re

from gcs.core.config import Settings
from tests.robustness.service_helpers import REPO

REQUIRED = {
    "401": ["RECOVERY_API_TOKEN"],
    "404": [],
    "409": ["RECOVERY_STALE_AFTER_S"],
    "413": ["RECOVERY_MAX_BODY_BYTES"],
    "422": [
        "RECOVERY_MAX_GENERATIONS",
        "RECOVERY_MAX_POPULATION",
        "RECOVERY_MAX_SOLVER_TIME_LIMIT_S",
        "RECOVERY_MAX_UAVS",
        "RECOVERY_MAX_ROUTE_SAMPLES",
        "RECOVERY_MAX_WINDOW_CELLS",
        "RECOVERY_MAX_UAV_SECONDS",
        "RECOVERY_MAX_PLAN_MEMORY_MB",
        "RECOVERY_PLANNER_MEMORY_MB",
        "RECOVERY_MAX_MISSION_ITEMS",
    ],
    "503": ["RECOVERY_DATABASE_TIMEOUT_S"],
    "504": ["RECOVERY_PLAN_TIMEOUT_S", "RECOVERY_MISSION_BUILD_TIMEOUT_S"],
}


def _service_section() -> str:
    text = (REPO / "README.md").read_text()
    start = text.index("## Ground-control service")
    return text[start : text.index("\n## ", start + 1)]


def test_the_error_table_covers_every_status_with_its_settings():
    rows = {}
    for line in _service_section().splitlines():
        match = re.match(r"\| (\d{3}) \|", line)
        if match:
            rows[match.group(1)] = line
    assert set(REQUIRED) <= set(rows), sorted(rows)
    for status, settings in REQUIRED.items():
        missing = [name for name in settings if name not in rows[status]]
        assert not missing, f"the {status} row does not name {missing}"


def test_every_service_setting_is_in_the_readme():
    section = _service_section()

    # The origin's three settings share one row, written RECOVERY_ORIGIN_LAT_DEG / _LON_DEG / _ALT_M.
    def documented(name: str) -> bool:
        short = "_" + name.upper().removeprefix("ORIGIN_") if name.startswith("origin_") else name.upper()
        return name.upper() in section or short in section

    missing = [name for name in Settings.model_fields if not documented(name)]
    assert not missing, missing
