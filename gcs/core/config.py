"""Service settings, read from environment variables with the RECOVERY_ prefix (pydantic-settings).

| variable | default | meaning |
|---|---|---|
| RECOVERY_MAVLINK_URLS | "" | comma-separated MAVLink links, e.g. `udpin:127.0.0.1:14550,udpout:10.0.0.2:14555`; |
|  |  | empty: no links (explicit-scenario plans only) |
| RECOVERY_HOST / RECOVERY_PORT | 127.0.0.1 / 8000 | where `recovery serve` listens |
| RECOVERY_API_TOKEN | unset | when set, every route except /health needs `Authorization: Bearer TOKEN`; |
|  |  | must not be empty; required when RECOVERY_HOST is not a loopback address |
| RECOVERY_DATABASE_PATH | recovery.sqlite3 | SQLite file holding plans, upload records and telemetry tracks |
| RECOVERY_DATABASE_TIMEOUT_S | 5 | how long a write waits for another connection's lock before the request is |
|  |  | answered 503 (the database is locked) |
| RECOVERY_MAX_BODY_BYTES | 5242880 | largest request body (5 MiB); larger ones are 413, refused before they are read |
| RECOVERY_MOTHER_SYSTEM_ID | 250 | the mother aircraft's MAVLink system id (one mother) |
| RECOVERY_MOTHER_SYSTEM_IDS | "" | comma-separated system ids of several mothers, e.g. `250,251`; the first is the |
|  |  | one of GET /mother/route. Empty: the one of RECOVERY_MOTHER_SYSTEM_ID; both set: that one must be the first |
| RECOVERY_UAV_SYSTEM_IDS | "" | comma-separated UAV system ids; empty: every other vehicle heard is a UAV |
| RECOVERY_GCS_SYSTEM_ID | 255 | the service's own MAVLink system id |
| RECOVERY_SIGNING_PASSPHRASE | unset | sign MAVLink 2 traffic with the SHA-256 of this passphrase |
| RECOVERY_REQUIRE_SIGNING | true | with a passphrase, drop unsigned or badly signed traffic before it reaches the |
|  |  | registry; `false` (explicitly) accepts unsigned traffic too, e.g. a mixed fleet during migration |
| RECOVERY_STALE_AFTER_S | 3.0 | a vehicle unheard for longer (ground seconds) is stale: live plans that name it are |
|  |  | refused (409), others leave it out and say so |
| RECOVERY_VEHICLE_EXPIRY_S | 30 | a vehicle unheard this long is forgotten (a one-off spoofed HEARTBEAT leaves |
|  |  | nothing behind) |
| RECOVERY_LEAD_TIME_S | 30.0 | lead time of live plans (vehicle seconds from the newest telemetry to the epoch) |
| RECOVERY_ORIGIN_LAT_DEG / _LON_DEG / _ALT_M | 0 / 0 / 0 | default geodetic origin of the local plane for live plans |
| RECOVERY_MISSION_ALTITUDE_M | 100.0 | altitude of uploaded missions (relative to home), -500 to 20000 m |
| RECOVERY_MAX_MISSION_ITEMS | 10000 | most items in one UAV's mission (422 beyond, before anything is built or sent); |
|  |  | MAVLink counts items in 16 bits, so at most 65535 |
| RECOVERY_MISSION_BUILD_TIMEOUT_S | 30 | longest the encoding of one request's missions may take (504 beyond) |
| RECOVERY_MOTHER_ROUTE_SKIP_ITEMS | 0 | items before the route in the mother's mission (ArduPilot: 1, its home) |
| RECOVERY_POSITION_RATE_HZ | 0 | ask each vehicle for GLOBAL_POSITION_INT at this rate (0: leave its rates alone) |
| RECOVERY_UPLOAD_SHUTDOWN_TIMEOUT_S | 10 | at shutdown, how long running uploads may take to finish before the links |
|  |  | are closed; uploads still running then are recorded as failed |
| RECOVERY_PLANNING_WORKERS | 2 | planner processes; plans run there, never on the event loop |
| RECOVERY_PLAN_TIMEOUT_S | 120 | longest a plan computation may take (504 beyond; the worker pool is then |
|  |  | replaced) |
| RECOVERY_PLANNING_EXECUTOR | process | `process` (default, the planner never holds the service's GIL), `thread`, |
|  |  | or `dask`: plans go to the Dask cluster of RECOVERY_DASK_SCHEDULER (gcs.services.dask_planning) |
| RECOVERY_DASK_SCHEDULER | "" | the Dask scheduler's address, `tcp://HOST:PORT`; required with |
|  |  | RECOVERY_PLANNING_EXECUTOR=dask |
| RECOVERY_PLANNER_MEMORY_MB | 6144 | address-space limit (RLIMIT_AS) of each planner process: a plan that needs more |
|  |  | fails alone (422) and the worker lives on; 0: no limit. Keep it above RECOVERY_MAX_PLAN_MEMORY_MB |
| RECOVERY_MAX_GENERATIONS / RECOVERY_MAX_POPULATION | 20000 / 2000 | caps on solver.generations and |
|  |  | solver.population in a request (422 beyond) |
| RECOVERY_MAX_SOLVER_TIME_LIMIT_S | 3600 | cap on solver.time_limit_s in a request (422 beyond) |
| RECOVERY_TRACK_RETENTION_S | 21600 | vehicle seconds of telemetry tracks kept in the database for execution reports |
| RECOVERY_EVENT_RETENTION_S | 604800 | ground seconds of events (GET /events) kept in the database |
| RECOVERY_MAX_UAVS | 2000 | most UAVs one plan may hold (422 beyond) |
| RECOVERY_MAX_ROUTE_SAMPLES | 500000 | most route samples (route length / sample spacing) in one plan (422 beyond) |
| RECOVERY_MAX_WINDOW_CELLS | 5e8 | most UAVs x route samples one plan may evaluate (422 beyond) |
| RECOVERY_MAX_UAV_SECONDS | 3e8 | most UAVs x route duration (route length / mother speed) in one plan (422 beyond) |
| RECOVERY_MAX_PLAN_MEMORY_MB | 4096 | a plan whose estimated memory is larger is refused up front (422) |
| RECOVERY_LOG_FORMAT | text | `recovery serve`'s log lines on stderr: `text`, or `json` (one JSON object a line: |
|  |  | time, level, logger, message and the record's extras; gcs.core.logs) |
| RECOVERY_TLOG_DIR | unset | record every MAVLink frame of every link to .tlog files in this directory (created |
|  |  | if missing); unset or empty: no logs. A write error stops the logs, never the links |
| RECOVERY_TLOG_ROTATE_MB / RECOVERY_TLOG_ROTATE_S | 64 / 3600 | start a link's next .tlog file at this size, |
|  |  | or when the current one holds this many seconds |
| RECOVERY_STREAM_TELEMETRY_RATE_HZ | 5 | GET /events?live=true: telemetry snapshots (every vehicle in one) per second |
| RECOVERY_STREAM_EXECUTION_RATE_HZ | 1 | GET /events?live=true: execution updates of the active plan per second |
| RECOVERY_CONSOLE_TILE_URL | "" | the console's basemap tiles, e.g. `https://tile.example/{z}/{x}/{y}.png`; |
|  |  | empty (default): no basemap, the local plane in metres, and no request leaves the service |
| RECOVERY_CONSOLE_TILE_ATTRIBUTION | "" | the attribution the tiles' licence asks for, shown on the map |
"""

from __future__ import annotations

import ipaddress
from typing import Literal

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from gcs.services.monitor import MonitorThresholds
from planner.limits import PlannerLimits

_DEFAULT_LIMITS = PlannerLimits()


def is_loopback_host(host: str) -> bool:
    """127.0.0.0/8, ::1 or 'localhost': only this machine can reach a service bound there."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip().strip("[]")).is_loopback
    except ValueError:
        return False  # a host name other than localhost may resolve to anything


def _system_ids(text: str) -> tuple[int, ...]:
    return tuple(int(part) for part in text.split(",") if part.strip())


def _checked_system_ids(text: str, setting: str, example: str) -> tuple[int, ...]:
    """A comma-separated list of MAVLink system ids, or ValueError naming the setting."""
    try:
        system_ids = _system_ids(text)
    except ValueError:
        raise ValueError(f"{setting} must be comma-separated integers, e.g. '{example}', got {text!r}") from None
    outside = [sid for sid in system_ids if not 1 <= sid <= 255]
    if outside:
        raise ValueError(f"{setting}: MAVLink system ids are 1..255, got {outside}")
    return system_ids


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="RECOVERY_", extra="ignore")

    mavlink_urls: str = ""
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    api_token: SecretStr | None = None
    database_path: str = "recovery.sqlite3"
    database_timeout_s: float = Field(default=5.0, gt=0, le=60)
    # 5 MiB holds a scenario of about 20 000 UAVs, ten times the planner's default max_uavs.
    max_body_bytes: int = Field(default=5 * 2**20, ge=1024, le=2**30)
    mother_system_id: int = Field(default=250, ge=1, le=255)
    # Several mothers (issue 13); empty: the one of mother_system_id. See mother_system_id_list.
    mother_system_ids: str = ""
    uav_system_ids: str = ""
    gcs_system_id: int = Field(default=255, ge=1, le=255)
    signing_passphrase: SecretStr | None = None
    require_signing: bool = True
    stale_after_s: float = Field(default=3.0, gt=0)
    # Longer than staleness and than links' 5 s address takeover: a vehicle unheard this long is forgotten.
    vehicle_expiry_s: float = Field(default=30.0, gt=5.0)
    lead_time_s: float = Field(default=30.0, gt=0)
    # The execution monitor (gcs.services.monitor): a UAV further off its planned path than these, along track
    # (as a time) or across it, is deviating, and beyond the off-plan ones off_plan.
    monitor_deviating_time_s: float = Field(default=5.0, gt=0)
    monitor_deviating_cross_track_m: float = Field(default=100.0, gt=0)
    monitor_off_plan_time_s: float = Field(default=30.0, gt=0)
    monitor_off_plan_cross_track_m: float = Field(default=500.0, gt=0)
    monitor_missed_after_s: float = Field(default=15.0, gt=0, le=3600)
    monitor_mother_off_route_m: float = Field(default=1000.0, gt=0)
    monitor_mother_off_schedule_s: float = Field(default=15.0, gt=0)
    # A replan keeps the replaced plan's UAVs whose recovery is at most this far ahead (on final approach).
    commit_window_s: float = Field(default=60.0, ge=0, le=3600)
    # Auto-replan (gcs.services.auto_replan), opt-in: the lead time of its plans, and the least time between two.
    auto_replan: bool = False
    auto_replan_lead_time_s: float = Field(default=20.0, gt=0, le=600)
    auto_replan_min_interval_s: float = Field(default=10.0, ge=0, le=3600)
    origin_lat_deg: float = Field(default=0.0, ge=-89, le=89)
    origin_lon_deg: float = Field(default=0.0, ge=-180, le=180)
    origin_alt_m: float = 0.0
    mission_altitude_m: float = Field(default=100.0, ge=-500, le=20000)
    # MAVLink's MISSION_COUNT is a uint16: 65535 items at most, whatever the autopilot stores.
    max_mission_items: int = Field(default=10_000, ge=2, le=65_535)
    mission_build_timeout_s: float = Field(default=30.0, gt=0, le=600)
    # Items before the route in the mother's mission: 1 for ArduPilot, which keeps its home in item 0.
    mother_route_skip_items: int = Field(default=0, ge=0, le=10)
    # Where a live plan's mother route comes from (gcs.services.mother_route.RouteSource), and how far ahead a
    # route predicted from her track reaches.
    mother_route_source: Literal["mission", "predicted", "auto"] = "auto"
    mother_prediction_horizon_s: float = Field(default=900.0, gt=0, le=7200)
    position_rate_hz: float = Field(default=0.0, ge=0, le=100)
    upload_shutdown_timeout_s: float = Field(default=10.0, ge=0, le=600)
    planning_workers: int = Field(default=2, ge=1, le=16)
    planning_executor: Literal["process", "thread", "dask"] = "process"
    # The cluster that RECOVERY_PLANNING_EXECUTOR=dask sends the plans to, e.g. tcp://10.0.0.5:8786.
    dask_scheduler: str = ""
    plan_timeout_s: float = Field(default=120.0, gt=0, le=3600)
    # 0: no limit. Below 512 MB a worker could not even hold the planner's libraries once it starts work.
    planner_memory_mb: int = Field(default=6144, ge=0)
    max_generations: int = Field(default=20_000, ge=1)
    max_population: int = Field(default=2_000, ge=2)
    max_solver_time_limit_s: float = Field(default=3600.0, gt=0, le=3600)
    track_retention_s: float = Field(default=6 * 3600.0, gt=0)
    event_retention_s: float = Field(default=7 * 86400.0, gt=0)
    max_uavs: int = Field(default=_DEFAULT_LIMITS.max_uavs, ge=1)
    max_route_samples: int = Field(default=_DEFAULT_LIMITS.max_route_samples, ge=2)
    max_window_cells: int = Field(default=_DEFAULT_LIMITS.max_window_cells, ge=1)
    max_uav_seconds: float = Field(default=_DEFAULT_LIMITS.max_uav_seconds, gt=0)
    max_plan_memory_mb: int = Field(default=_DEFAULT_LIMITS.max_memory_bytes // 2**20, ge=64)
    log_format: Literal["text", "json"] = "text"
    # Telemetry logs (links.tlog), one series of files per link per session; None: none.
    tlog_dir: str | None = None
    tlog_rotate_mb: float = Field(default=64.0, gt=0, le=2**20)
    tlog_rotate_s: float = Field(default=3600.0, gt=0, le=7 * 86400)

    @field_validator("tlog_dir")
    @classmethod
    def _blank_tlog_dir_is_none(cls, directory: str | None) -> str | None:
        return directory if directory is not None and directory.strip() else None

    # The live part of GET /events (gcs.services.live_stream): computed for the open streams, never stored.
    stream_telemetry_rate_hz: float = Field(default=5.0, ge=0.1, le=50)
    stream_execution_rate_hz: float = Field(default=1.0, ge=0.1, le=10)
    # The console's basemap (gcs/static): off by default, so that the console works offline.
    console_tile_url: str = Field(default="", max_length=2000)
    console_tile_attribution: str = Field(default="", max_length=500)

    @field_validator("api_token")
    @classmethod
    def _token_not_empty(cls, token: SecretStr | None) -> SecretStr | None:
        # An empty token would compare equal to an absent Authorization header: auth silently off.
        if token is not None and not token.get_secret_value().strip():
            raise ValueError("RECOVERY_API_TOKEN is empty: set a real token, or unset it for no auth (loopback only)")
        return token

    @field_validator("console_tile_url")
    @classmethod
    def _tile_url_usable(cls, url: str) -> str:
        url = url.strip()
        if url and (not url.startswith(("https://", "http://")) or not all(f"{{{k}}}" in url for k in "zxy")):
            raise ValueError(
                f"RECOVERY_CONSOLE_TILE_URL must be an http(s) URL with {{z}}, {{x}} and {{y}}, e.g. "
                f"'https://tiles.example/{{z}}/{{x}}/{{y}}.png', got {url!r}; leave it empty for no basemap"
            )
        return url

    @field_validator("planner_memory_mb")
    @classmethod
    def _memory_limit_usable(cls, megabytes: int) -> int:
        if 0 < megabytes < 512:
            raise ValueError(
                f"RECOVERY_PLANNER_MEMORY_MB must be 0 (no limit) or at least 512, got {megabytes}: "
                "a planner process holds about 350 MB of address space before it plans anything"
            )
        return megabytes

    @field_validator("dask_scheduler")
    @classmethod
    def _dask_scheduler_address(cls, address: str) -> str:
        address = address.strip()
        host, _, port = address.removeprefix("tcp://").rpartition(":")
        if address and (not address.startswith("tcp://") or not host or not port.isdigit() or int(port) > 65535):
            raise ValueError(
                f"RECOVERY_DASK_SCHEDULER must be a Dask scheduler's address, tcp://HOST:PORT (e.g. "
                f"tcp://127.0.0.1:8786), got {address!r}"
            )
        return address

    @model_validator(mode="after")
    def _dask_has_a_scheduler(self) -> Settings:
        if self.planning_executor == "dask" and not self.dask_scheduler:
            raise ValueError(
                "RECOVERY_PLANNING_EXECUTOR=dask needs RECOVERY_DASK_SCHEDULER, the scheduler's address "
                "(e.g. tcp://127.0.0.1:8786, started with `dask scheduler`); or plan locally with "
                "RECOVERY_PLANNING_EXECUTOR=process"
            )
        return self

    @field_validator("uav_system_ids")
    @classmethod
    def _system_ids_valid(cls, text: str) -> str:
        _checked_system_ids(text, "RECOVERY_UAV_SYSTEM_IDS", "1,2,3")
        return text

    @field_validator("mother_system_ids")
    @classmethod
    def _mother_ids_valid(cls, text: str) -> str:
        system_ids = _checked_system_ids(text, "RECOVERY_MOTHER_SYSTEM_IDS", "250,251")
        repeated = sorted({sid for sid in system_ids if system_ids.count(sid) > 1})
        if repeated:
            raise ValueError(f"RECOVERY_MOTHER_SYSTEM_IDS names {repeated} more than once")
        return text

    @model_validator(mode="after")
    def _mothers_agree(self) -> Settings:
        mother_ids = _system_ids(self.mother_system_ids)
        if mother_ids:
            # Code that knows one mother reads mother_system_id: it is the first of the list.
            if "mother_system_id" in self.model_fields_set and self.mother_system_id != mother_ids[0]:
                raise ValueError(
                    f"RECOVERY_MOTHER_SYSTEM_ID ({self.mother_system_id}) and RECOVERY_MOTHER_SYSTEM_IDS "
                    f"({self.mother_system_ids!r}) disagree: the former must be the first of the latter, or unset"
                )
            self.mother_system_id = mother_ids[0]
        both = sorted(set(self.mother_system_id_list) & self.uav_system_id_set)
        if both:
            raise ValueError(f"system ids {both} are both a mother's and a UAV's (RECOVERY_UAV_SYSTEM_IDS)")
        return self

    @property
    def mother_system_id_list(self) -> tuple[int, ...]:
        """Every mother's system id, the first mother first (one: RECOVERY_MOTHER_SYSTEM_ID)."""
        return _system_ids(self.mother_system_ids) or (self.mother_system_id,)

    @property
    def monitor_thresholds(self) -> MonitorThresholds:
        return MonitorThresholds(
            deviating_time_s=self.monitor_deviating_time_s,
            deviating_cross_track_m=self.monitor_deviating_cross_track_m,
            off_plan_time_s=max(self.monitor_off_plan_time_s, self.monitor_deviating_time_s),
            off_plan_cross_track_m=max(self.monitor_off_plan_cross_track_m, self.monitor_deviating_cross_track_m),
            missed_after_s=self.monitor_missed_after_s,
            mother_off_route_m=self.monitor_mother_off_route_m,
            mother_off_schedule_s=self.monitor_mother_off_schedule_s,
        )

    @property
    def planner_limits(self) -> PlannerLimits:
        return PlannerLimits(
            max_uavs=self.max_uavs,
            max_route_samples=self.max_route_samples,
            max_window_cells=self.max_window_cells,
            max_uav_seconds=self.max_uav_seconds,
            max_memory_bytes=self.max_plan_memory_mb * 2**20,
        )

    @property
    def host_is_loopback(self) -> bool:
        return is_loopback_host(self.host)

    @property
    def mavlink_url_list(self) -> tuple[str, ...]:
        """The comma-separated links; a serial device keeps its baud rate (`/dev/ttyUSB0,57600` is one link)."""
        urls: list[str] = []
        for part in (part.strip() for part in self.mavlink_urls.split(",")):
            if not part:
                continue
            if part.isdigit() and urls and ":" not in urls[-1] and "," not in urls[-1]:
                urls[-1] = f"{urls[-1]},{part}"  # the baud rate of the serial device before it
            else:
                urls.append(part)
        return tuple(urls)

    @property
    def tlog_rotate_bytes(self) -> int:
        return max(1, round(self.tlog_rotate_mb * 2**20))

    @property
    def uav_system_id_set(self) -> frozenset[int]:
        return frozenset(_system_ids(self.uav_system_ids))
