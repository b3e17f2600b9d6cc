"""The service's Prometheus metrics (GET /metrics), in a CollectorRegistry of the app's own.

Each app has its own registry, never prometheus_client's global one: tests create many apps in one process,
and two services must not count into each other's series.

Two sources, so that no other module increments anything:

- **counted from the event log** (gcs.services.events): plans and replans with their latency and solver
  status, uploads and each vehicle's transfer, captures, misses, and every event by kind. A thread follows
  the log from the id it had when the service started (so a restarted service starts its counters at zero,
  as Prometheus expects of a new process), and every scrape first catches up, so a scrape sees every event
  published before it.
- **read at scrape time**: the vehicles heard and stale (the telemetry registry, through
  VehicleLink.vehicles()), each vehicle's messages and sequence gaps, and each link's counters
  (links.connection.LinkStatistics).

Cardinality is bounded: every label is a small closed set (event kind, plan source, solver status, role,
upload state, drop reason), a link URL (one per RECOVERY_MAVLINK_URLS entry), or a MAVLink system id, which
is one byte: at most 255 series per family, whatever the swarm does.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field, fields

from prometheus_client import CollectorRegistry, Counter, Histogram, ProcessCollector
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, Metric
from prometheus_client.exposition import choose_encoder
from pydantic import ValidationError

from gcs.api.models import UploadRecord
from gcs.schemas import JsonObject
from gcs.services.events import EventLog, ServiceEvent
from gcs.services.fleet_link import ROLE_MOTHER, ROLE_UAV, VehicleLink, VehicleView
from gcs.store import Store, StoreError
from links.connection import LinkStatistics

log = logging.getLogger(__name__)

# Plans take from tens of milliseconds (a few UAVs, the exact DP) to RECOVERY_PLAN_TIMEOUT_S (120 s by default).
PLAN_DURATION_BUCKETS_S = (0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, float("inf"))
# How long the event follower sleeps between looks at its stop flag when no event comes.
_EVENT_WAIT_S = 0.5
_ROLES = (ROLE_MOTHER, ROLE_UAV)


@dataclass(frozen=True)
class Exposition:
    """A scrape's answer: the metrics, and their content type (the format the scraper asked for)."""

    body: bytes
    content_type: str


@dataclass(frozen=True)
class LinkReport:
    """One MAVLink link as /health and /metrics report it: its URL, links' counters, and how long ago
    (ground seconds) it last passed a message on (None: never)."""

    url: str
    statistics: LinkStatistics
    last_message_age_s: float | None


def is_stale(view: VehicleView, stale_after_s: float) -> bool:
    """Unheard for longer than stale_after_s, or heard without a position: no live plan can use it."""
    return view.age_s > stale_after_s or not view.has_pose


def link_reports(link: VehicleLink) -> list[LinkReport]:
    """Every configured link's report, in RECOVERY_MAVLINK_URLS order (the order links opens them in); empty
    when no link is open."""
    now_s = time.monotonic()
    reports = []
    for url, statistics in zip(link.settings.mavlink_url_list, link.link_statistics(), strict=False):
        heard_s = statistics.last_message_s
        reports.append(LinkReport(url, statistics, None if heard_s is None else max(0.0, now_s - heard_s)))
    return reports


@dataclass(frozen=True)
class _LiveFamilies:
    """The families read at scrape time, new for each scrape."""

    mavlink_open: GaugeMetricFamily = field(
        default_factory=lambda: GaugeMetricFamily("recovery_mavlink_open", "1 when the MAVLink links are open, else 0")
    )
    vehicles: GaugeMetricFamily = field(
        default_factory=lambda: GaugeMetricFamily(
            "recovery_vehicles", "vehicles heard within RECOVERY_VEHICLE_EXPIRY_S, by role", labels=["role"]
        )
    )
    vehicles_stale: GaugeMetricFamily = field(
        default_factory=lambda: GaugeMetricFamily(
            "recovery_vehicles_stale",
            "vehicles heard, but not within RECOVERY_STALE_AFTER_S (or without a position), by role",
            labels=["role"],
        )
    )
    vehicle_age: GaugeMetricFamily = field(
        default_factory=lambda: GaugeMetricFamily(
            "recovery_vehicle_age_seconds", "ground seconds since the vehicle was last heard", labels=["system_id"]
        )
    )
    vehicle_messages: CounterMetricFamily = field(
        default_factory=lambda: CounterMetricFamily(
            "recovery_vehicle_messages", "MAVLink messages received from the vehicle", labels=["system_id"]
        )
    )
    vehicle_messages_lost: CounterMetricFamily = field(
        default_factory=lambda: CounterMetricFamily(
            "recovery_vehicle_messages_lost",
            "messages lost from the vehicle, from the gaps in its MAVLink sequence numbers",
            labels=["system_id"],
        )
    )
    link_datagrams: CounterMetricFamily = field(
        default_factory=lambda: CounterMetricFamily(
            "recovery_link_datagrams", "datagrams (or stream reads) received", labels=["url"]
        )
    )
    link_messages: CounterMetricFamily = field(
        default_factory=lambda: CounterMetricFamily(
            "recovery_link_messages", "whole MAVLink frames parsed", labels=["url"]
        )
    )
    link_dropped: CounterMetricFamily = field(
        default_factory=lambda: CounterMetricFamily(
            "recovery_link_dropped",
            "frames dropped, by reason: signature (failed the signature check), bad_data (not a whole valid "
            "frame: prefix, length, CRC, truncated), foreign_system (a system id not allowed), address_conflict "
            "(a live vehicle's id from another address)",
            labels=["url", "reason"],
        )
    )
    link_bad_crc: CounterMetricFamily = field(
        default_factory=lambda: CounterMetricFamily(
            "recovery_link_bad_crc", "frames whose checksum was wrong (counted in bad_data too)", labels=["url"]
        )
    )
    link_last_message_age: GaugeMetricFamily = field(
        default_factory=lambda: GaugeMetricFamily(
            "recovery_link_last_message_age_seconds",
            "ground seconds since the link last passed a message on (absent before the first)",
            labels=["url"],
        )
    )

    def all(self) -> list[Metric]:
        return [getattr(self, item.name) for item in fields(self)]


class _LiveStateCollector:
    """The vehicles and the links, read when Prometheus scrapes (a copy of the registry under its lock, and
    the links' counters: cheap)."""

    def __init__(self, link: VehicleLink):
        self._link = link

    def describe(self) -> Iterable[Metric]:
        return _LiveFamilies().all()

    def collect(self) -> Iterable[Metric]:
        families = _LiveFamilies()
        vehicles = self._link.vehicles()
        stale_after_s = self._link.settings.stale_after_s
        families.mavlink_open.add_metric([], 1.0 if self._link.is_open else 0.0)
        for role in sorted({*_ROLES, *(view.role for view in vehicles.values())}):
            views = [view for view in vehicles.values() if view.role == role]
            families.vehicles.add_metric([role], len(views))
            families.vehicles_stale.add_metric([role], sum(is_stale(view, stale_after_s) for view in views))
        for system_id, view in sorted(vehicles.items()):
            label = [str(system_id)]
            families.vehicle_age.add_metric(label, view.age_s)
            families.vehicle_messages.add_metric(label, view.received)
            families.vehicle_messages_lost.add_metric(label, view.lost)
        for report in link_reports(self._link):
            url, counts = [report.url], report.statistics
            families.link_datagrams.add_metric(url, counts.datagrams)
            families.link_messages.add_metric(url, counts.messages)
            for reason, count in (
                ("signature", counts.rejected_signature),
                ("bad_data", counts.bad_data),
                ("foreign_system", counts.foreign_system),
                ("address_conflict", counts.address_conflicts),
            ):
                families.link_dropped.add_metric([report.url, reason], count)
            families.link_bad_crc.add_metric(url, counts.bad_crc)
            if report.last_message_age_s is not None:
                families.link_last_message_age.add_metric(url, report.last_message_age_s)
        return families.all()


class ServiceMetrics:
    """The registry, the counters fed from the event log, and the thread that follows it.

    Parameters
    ----------
    link
        The fleet link, read at each scrape (vehicles, link counters).
    events
        The service's event log; only events published after this object is made are counted.
    store
        Where the finished upload records are read, for each vehicle's outcome and attempts.
    """

    def __init__(self, link: VehicleLink, events: EventLog, store: Store):
        self._events = events
        self._store = store
        self._cursor = events.last_id
        self._lock = threading.Lock()  # one catch-up at a time: the follower thread's or a scrape's
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.registry = CollectorRegistry()
        registry = self.registry
        self.events = Counter("recovery_events", "events published (GET /events), by kind", ["kind"], registry=registry)
        self.plans = Counter(
            "recovery_plans",
            "plans made and stored, by kind (plan, or replan of an earlier one), source (scenario, live) and the "
            "solver's status (optimal, feasible, infeasible)",
            ["kind", "source", "solver_status"],
            registry=registry,
        )
        self.plan_duration = Histogram(
            "recovery_plan_duration_seconds",
            "from a plan request's start to its stored plan (for live plans: telemetry checks, the mother's route "
            "and the planner), by source",
            ["source"],
            buckets=PLAN_DURATION_BUCKETS_S,
            registry=registry,
        )
        self.uploads = Counter(
            "recovery_uploads", "uploads finished, by state (done, partial, failed)", ["state"], registry=registry
        )
        self.vehicle_uploads = Counter(
            "recovery_vehicle_uploads",
            "mission transfers finished, per UAV system id",
            ["system_id"],
            registry=registry,
        )
        self.vehicle_upload_retries = Counter(
            "recovery_vehicle_upload_retries",
            "whole-transfer attempts after the first (a transfer that broke off), per UAV system id",
            ["system_id"],
            registry=registry,
        )
        self.vehicle_upload_failures = Counter(
            "recovery_vehicle_upload_failures",
            "mission transfers that failed in the end, per UAV system id",
            ["system_id"],
            registry=registry,
        )
        # By mother (her system id), each configured one there from the start at 0; one mother: hers.
        self._first_mother_label = str(link.mother_system_ids[0])
        self.captures = Counter(
            "recovery_captures",
            "UAVs captured (the execution monitor), by mother",
            ["mother_system_id"],
            registry=registry,
        )
        self.misses = Counter(
            "recovery_misses",
            "UAVs that missed their recovery (the execution monitor), by the mother they missed",
            ["mother_system_id"],
            registry=registry,
        )
        for mother_system_id in link.mother_system_ids:
            self.captures.labels(str(mother_system_id))
            self.misses.labels(str(mother_system_id))
        registry.register(_LiveStateCollector(link))
        ProcessCollector(registry=registry)  # this process's CPU, memory and file descriptors, from /proc

    def start(self) -> ServiceMetrics:
        self._thread = threading.Thread(target=self._follow, name="metrics-events", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def render(self, accept: str | None = None) -> Exposition:
        """The registry after counting every event published so far, in the format the `accept` header asks
        for: OpenMetrics when it names application/openmetrics-text (as Prometheus does), else the Prometheus
        text format 0.0.4 (prometheus_client's own choice)."""
        self.catch_up()
        encoder, content_type = choose_encoder(accept or "")
        return Exposition(encoder(self.registry), content_type)

    def catch_up(self) -> None:
        """Count the events published since the last call."""
        with self._lock:
            while batch := self._events.after(self._cursor):
                for event in batch:
                    try:
                        self._count(event)
                    except Exception:  # one event the counters cannot read must not stop the metrics
                        log.exception("event %d (%s) not counted in the metrics", event.id, event.kind)
                    self._cursor = event.id

    def _follow(self) -> None:
        while not self._stop.is_set():
            self._events.wait(self._cursor, _EVENT_WAIT_S)
            self.catch_up()

    def _count(self, event: ServiceEvent) -> None:
        self.events.labels(event.kind).inc()
        data = event.data
        if event.kind in ("plan", "replan") and data.get("plan_id") is not None:
            # Auto-replan's own "replan" events (nothing to replan, a failure) carry no plan_id: no plan was made.
            source = str(data.get("source"))
            self.plans.labels(event.kind, source, str(data.get("solver_status", "unknown"))).inc()
            duration_s = data.get("duration_s")
            if isinstance(duration_s, int | float):
                self.plan_duration.labels(source).observe(duration_s)
        elif event.kind == "upload":
            self.uploads.labels(str(data.get("state"))).inc()
            self._count_vehicle_uploads(event)
        elif event.kind == "capture":
            self.captures.labels(self._mother_label(data)).inc()
        elif event.kind == "miss":
            self.misses.labels(self._mother_label(data)).inc()

    def _mother_label(self, data: JsonObject) -> str:
        """The mother a capture or miss event names (several mothers), else the one mother."""
        mother_system_id = data.get("mother_system_id")
        return self._first_mother_label if mother_system_id is None else str(mother_system_id)

    def _count_vehicle_uploads(self, event: ServiceEvent) -> None:
        """Each vehicle's outcome and attempts, from the upload's final record (the event names UAV ids only).
        The follower reads it as the event arrives; a record replaced since by another upload of the same
        plan is not this event's, and is not counted."""
        plan_id = str(event.data.get("plan_id"))
        try:
            document = self._store.upload(plan_id)
            record = UploadRecord.model_validate(document) if document is not None else None
        except (StoreError, ValidationError) as error:
            log.warning("plan %s: the upload record is unreadable, its vehicles are not counted: %s", plan_id, error)
            return
        if record is None or record.finished_utc_s is None or record.finished_utc_s > event.utc_s:
            log.warning("plan %s: no finished record for this upload event; its vehicles are not counted", plan_id)
            return
        for vehicle in record.vehicles:
            label = str(vehicle.system_id)
            self.vehicle_uploads.labels(label).inc()
            self.vehicle_upload_retries.labels(label).inc(max(vehicle.attempts - 1, 0))
            if not vehicle.ok:
                self.vehicle_upload_failures.labels(label).inc()
