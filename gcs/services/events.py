"""The service's event log: typed events, stored in SQLite and streamed to subscribers (GET /events, SSE).

An event is what an operator watching the swarm needs to hear about without polling: a vehicle seen or
lost, a UAV's monitor state changing (deviation), a capture, a miss, the mother's route changing, a plan, a
replan, an upload. Each has an increasing id (the SSE `id:`, so a client that reconnects with Last-Event-ID
misses nothing that was stored), the ground time it was published, and a JSON `data` object. Publishing
never fails the caller: an event the store refuses is still streamed, and the refusal is logged.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

from gcs.schemas import JsonObject
from gcs.store import Store, StoreError

log = logging.getLogger(__name__)

EventKind = Literal[
    "vehicle_seen",
    "vehicle_lost",
    "deviation",
    "capture",
    "miss",
    "mother_route_change",
    "plan",
    "replan",
    "upload",
]
# Events kept in memory for subscribers that are behind; older ones are read from the store.
_RECENT_EVENTS_KEPT = 10_000
# How often (in events published) the store forgets the events older than the retention.
_PRUNE_EVERY_EVENTS = 1_000
DEFAULT_RETENTION_S = 7 * 86400.0


@dataclass(frozen=True)
class ServiceEvent:
    id: int
    kind: EventKind
    utc_s: float  # ground time of publication
    data: JsonObject = field(default_factory=dict)

    def to_json(self) -> JsonObject:
        return {"id": self.id, "kind": self.kind, "utc_s": self.utc_s, "data": self.data}


class EventLog:
    """Thread-safe: published from the link's, the uploads' and the monitor's threads, read by SSE streams."""

    def __init__(self, store: Store | None, retention_s: float = DEFAULT_RETENTION_S):
        """retention_s: ground seconds a stored event is kept (RECOVERY_EVENT_RETENTION_S); older ones are
        forgotten at start and every _PRUNE_EVERY_EVENTS events, so a service that runs for months keeps a
        bounded table."""
        self._store = store
        self._retention_s = retention_s
        self._lock = threading.Condition()
        self._recent: deque[ServiceEvent] = deque(maxlen=_RECENT_EVENTS_KEPT)
        self._last_id = 0
        if store is not None:
            try:
                self._last_id = store.newest_event_id()  # ids keep increasing across restarts
            except StoreError as error:
                log.error("the event log cannot read the stored events: %s", error)
            self._forget_old()

    def _forget_old(self) -> None:
        if self._store is None:
            return
        try:
            forgotten = self._store.forget_events_before(time.time() - self._retention_s)
        except StoreError as error:
            log.error("old events not forgotten (they stay stored): %s", error)
            return
        if forgotten:
            log.info("forgot %d events older than %.0f s", forgotten, self._retention_s)

    def publish(self, kind: EventKind, data: JsonObject | None = None) -> ServiceEvent:
        payload = dict(data or {})
        utc_s = time.time()
        with self._lock:
            event_id = self._last_id + 1
            if self._store is not None:
                try:
                    document = {"kind": kind, "utc_s": utc_s, "data": payload}
                    event_id = self._store.save_event(utc_s, kind, document, min_id=event_id)
                except StoreError as error:
                    log.error("event %s not stored (it is still streamed): %s", kind, error)
            self._last_id = event_id
            event = ServiceEvent(id=event_id, kind=kind, utc_s=utc_s, data=payload)
            self._recent.append(event)
            self._lock.notify_all()
        log.info("event %d %s %s", event.id, kind, payload)
        if event_id % _PRUNE_EVERY_EVENTS == 0:
            self._forget_old()
        return event

    def after(self, after_id: int, limit: int = 1000) -> list[ServiceEvent]:
        """Events with an id above after_id, oldest first: from memory, or from the store when older."""
        with self._lock:
            # From the newest back: a subscriber is usually a few events behind, not 10 000.
            recent: list[ServiceEvent] = []
            for event in reversed(self._recent):
                if event.id <= after_id:
                    break
                recent.append(event)
            recent.reverse()
            oldest_kept = self._recent[0].id if self._recent else self._last_id + 1
        if after_id + 1 >= oldest_kept or self._store is None:
            return recent[:limit]
        try:
            stored = self._store.events_after(after_id, limit)
        except StoreError as error:
            log.error("stored events unreadable, streaming the recent ones only: %s", error)
            return recent[:limit]
        return [
            ServiceEvent(id=event_id, kind=document["kind"], utc_s=document["utc_s"], data=document["data"])
            for event_id, document in stored
        ]

    def wait(self, after_id: int, timeout_s: float) -> None:
        """Block until an event newer than after_id is published, or timeout_s passes."""
        with self._lock:
            self._lock.wait_for(lambda: self._last_id > after_id, timeout=timeout_s)

    @property
    def last_id(self) -> int:
        with self._lock:
            return self._last_id
