"""Telemetry tracks and capture reports kept in the store, so execution reports survive a restart.

The link's TrackRecorder holds tracks in memory only: after a crash or a restart every UAV showed "no
telemetry". TrackArchive copies the recorder's new samples and capture reports into the store about once a
second (on its own thread), and answers the execution report's questions from both: stored samples before
the first one the running service heard, the recorder's from then on. Samples older than
RECOVERY_TRACK_RETENTION_S (vehicle time) are forgotten.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Iterable

from gcs.services.fleet_link import CaptureReport, TrackRecorder, TrackSample
from gcs.store import Store, StoreError, TrackSampleRow

log = logging.getLogger(__name__)

DEFAULT_PERIOD_S = 1.0
# Old telemetry is forgotten once per this many copies.
_FORGET_EVERY = 60


class TrackArchive:
    def __init__(
        self,
        recorder: TrackRecorder,
        store: Store,
        system_ids: Callable[[], Iterable[int]],
        retention_s: float,
        period_s: float = DEFAULT_PERIOD_S,
    ):
        self._recorder = recorder
        self._store = store
        self._system_ids = system_ids
        self._retention_s = retention_s
        self._period_s = period_s
        self._lock = threading.Lock()  # one copy at a time (the thread's and close()'s last one)
        self._saved_until_utc_s: dict[int, float] = {}
        self._captures_saved = 0
        self._copies = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> TrackArchive:
        self._thread = threading.Thread(target=self._run, name="track-archive", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        self.copy_new()  # what arrived since the last copy

    def _run(self) -> None:
        while not self._stop.wait(self._period_s):
            self.copy_new()

    def copy_new(self) -> None:
        """Store what the recorder heard since the last copy. A store failure is logged and retried next time:
        the recorder still holds the samples."""
        with self._lock:
            try:
                self._copy_new()
            except StoreError:
                log.warning("telemetry could not be stored; retrying in %g s", self._period_s, exc_info=True)

    def _copy_new(self) -> None:
        newest_utc_s = -math.inf
        saved_until = dict(self._saved_until_utc_s)
        rows: list[TrackSampleRow] = []
        for system_id in list(self._system_ids()):
            after = saved_until.get(system_id, -math.inf)
            fresh = self._recorder.track_after(system_id, after)
            if fresh:
                rows.extend(
                    (system_id, s.utc_s, s.lat_deg, s.lon_deg, s.heading_deg, s.ground_speed_m_s) for s in fresh
                )
                saved_until[system_id] = fresh[-1].utc_s
                newest_utc_s = max(newest_utc_s, fresh[-1].utc_s)
        self._store.save_track_samples(rows)
        self._saved_until_utc_s = saved_until
        captures = self._recorder.captures()
        self._store.save_captures((c.system_id, c.utc_s, c.text) for c in captures[self._captures_saved :])
        self._captures_saved = len(captures)
        self._copies += 1
        if self._copies % _FORGET_EVERY == 0 and math.isfinite(newest_utc_s):
            self._store.forget_telemetry_before(newest_utc_s - self._retention_s)

    # -- what execution_report reads (TrackRecorder's interface) -----------------------------------------

    def track(self, system_id: int, since_utc_s: float = -math.inf) -> list[TrackSample]:
        live = self._recorder.track(system_id, since_utc_s)
        first_live_utc_s = live[0].utc_s if live else math.inf
        stored = self._store.track_samples(system_id, since_utc_s, first_live_utc_s)
        return [TrackSample(*row) for row in stored] + live

    def captures(self) -> list[CaptureReport]:
        live = self._recorder.captures()
        heard = {(c.system_id, c.utc_s, c.text) for c in live}
        stored = [CaptureReport(*row) for row in self._store.captures() if tuple(row) not in heard]
        return sorted(stored + live, key=lambda c: c.utc_s)

    def vehicle_now_utc_s(self, system_id: int) -> float | None:
        return self._recorder.vehicle_now_utc_s(system_id)
