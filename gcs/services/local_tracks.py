"""Telemetry tracks in a plan's local plane, kept from one look of the execution monitor to the next.

Turning a track into local metres (a geodesic per sample) is most of what an execution report costs, and a
track only grows: the watcher looks four times a second at tracks of thousands of samples, of which a handful
are new. TrackCache keeps each vehicle's track converted, as numpy arrays, and converts only the samples that
arrived since the last look. What it answers is what converting the source's samples afresh would give: the
same samples (those at or after `since`), the same numbers (the conversion is per sample).

A cache trusts that a source's track only grows at its end. When the track it is asked for does not go on from
the last sample it holds (the source lost it, or holds another flight's), or is asked from earlier than it
holds, it converts the track afresh. end_look() forgets what the last look did not ask for, so the cache holds
no more than one look needs.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gcs.services.fleet_link import CaptureReport, TrackSample
from links.geodesy import MAX_RANGE_M, GeodesyError, GeodeticPoint, LocalFrame


class TrackSource(Protocol):
    """Where tracks come from: the link's TrackRecorder, or TrackArchive (the recorder plus what the store
    kept from before a restart)."""

    def track(self, system_id: int, since_utc_s: float = ...) -> list[TrackSample]: ...

    def captures(self) -> list[CaptureReport]: ...

    def vehicle_now_utc_s(self, system_id: int) -> float | None: ...


@dataclass(frozen=True)
class LocalTrack:
    """A vehicle's samples in the local plane, oldest first: one entry per sample in each array."""

    utc_s: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    heading_deg: np.ndarray
    ground_speed_m_s: np.ndarray

    def __len__(self) -> int:
        return len(self.utc_s)

    def between(self, since_utc_s: float, until_utc_s: float = math.inf) -> LocalTrack:
        """The samples with since_utc_s <= utc_s <= until_utc_s (views, not copies)."""
        low = int(np.searchsorted(self.utc_s, since_utc_s, side="left"))
        high = int(np.searchsorted(self.utc_s, until_utc_s, side="right"))
        high = max(low, high)
        return LocalTrack(*(values[low:high] for values in self._arrays()))

    def _arrays(self) -> tuple[np.ndarray, ...]:
        return (self.utc_s, self.east_m, self.north_m, self.heading_deg, self.ground_speed_m_s)


def local_track(frame: LocalFrame, samples: Sequence[TrackSample]) -> LocalTrack:
    """The samples converted to the frame, in one vectorised conversion. Samples beyond the local plane's range
    (links.geodesy.MAX_RANGE_M from the plan's origin) are left out: a UAV the plan left out may fly on that far,
    and it must not stop the report of the others (the plan's paths all lie within the plane)."""
    times = np.array([s.utc_s for s in samples], dtype=float)
    if not samples:
        return LocalTrack(times, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
    lat = np.array([s.lat_deg for s in samples])
    lon = np.array([s.lon_deg for s in samples])
    headings = np.array([s.heading_deg for s in samples], dtype=float)
    speeds = np.array([s.ground_speed_m_s for s in samples], dtype=float)
    try:
        east, north, _ = frame.to_local(lat, lon)
    except GeodesyError:
        # Rare (a vehicle hundreds of km out), so the ranges are only computed then.
        inside = frame.range_m(lat, lon) <= MAX_RANGE_M
        times, lat, lon, headings, speeds = (values[inside] for values in (times, lat, lon, headings, speeds))
        east, north, _ = frame.to_local(lat, lon)
    return LocalTrack(times, np.atleast_1d(east), np.atleast_1d(north), headings, speeds)


class _Kept:
    """One vehicle's converted track: every sample the source had at or after from_utc_s when last asked, in
    buffers that grow by doubling (so that a look appends its few new samples without copying the rest)."""

    def __init__(self, from_utc_s: float, track: LocalTrack, samples: Sequence[TrackSample]):
        self.from_utc_s = from_utc_s
        self._buffers = [np.array(values, dtype=float) for values in track._arrays()]
        self._count = len(track)
        self.newest: tuple[TrackSample, ...] = _newest_run(samples)
        # The earliest `since` asked for during the current look (end_look trims to it); None: not asked.
        self.asked_from_utc_s: float | None = None

    @property
    def track(self) -> LocalTrack:
        return LocalTrack(*(buffer[: self._count] for buffer in self._buffers))

    def append(self, more: LocalTrack, samples: Sequence[TrackSample]) -> None:
        needed = self._count + len(more)
        if needed > len(self._buffers[0]):
            capacity = max(needed, 2 * len(self._buffers[0]), 64)
            grown = [np.empty(capacity) for _ in self._buffers]
            for new, old in zip(grown, self._buffers, strict=True):
                new[: self._count] = old[: self._count]
            self._buffers = grown
        for buffer, values in zip(self._buffers, more._arrays(), strict=True):
            buffer[self._count : needed] = values
        self._count = needed
        self.newest = _newest_run(samples)


def _newest_run(samples: Sequence[TrackSample]) -> tuple[TrackSample, ...]:
    """The samples stamped with the newest time (the recorder keeps equal stamps, so there may be several)."""
    if not samples:
        return ()
    newest_utc_s = samples[-1].utc_s
    count = 1
    while count < len(samples) and samples[-1 - count].utc_s == newest_utc_s:
        count += 1
    return tuple(samples[-count:])


class TrackCache:
    """A TrackSource's tracks in local planes, converted once (module docstring). Thread-safe."""

    def __init__(self, source: TrackSource):
        self.source = source
        self._lock = threading.Lock()
        self._kept: dict[tuple[GeodeticPoint, int], _Kept] = {}

    def track(self, frame: LocalFrame, system_id: int, since_utc_s: float = -math.inf) -> LocalTrack:
        """The vehicle's samples at or after since_utc_s in the frame, as source.track would give them."""
        key = (frame.origin, system_id)
        with self._lock:
            kept = self._kept.get(key)
            asked = since_utc_s if kept is None or kept.asked_from_utc_s is None else kept.asked_from_utc_s
            if kept is None or since_utc_s < kept.from_utc_s or not self._grew(frame, system_id, kept):
                # Afresh, from as early as the look has asked for (this vehicle may serve several plans).
                from_utc_s = since_utc_s if kept is None else min(since_utc_s, kept.from_utc_s)
                kept = self._kept[key] = self._afresh(frame, system_id, from_utc_s)
            kept.asked_from_utc_s = min(asked, since_utc_s)
            return kept.track.between(since_utc_s)

    def _afresh(self, frame: LocalFrame, system_id: int, since_utc_s: float) -> _Kept:
        samples = self.source.track(system_id, since_utc_s)
        return _Kept(since_utc_s, local_track(frame, samples), samples)

    def _grew(self, frame: LocalFrame, system_id: int, kept: _Kept) -> bool:
        """Append what is new since the newest sample held; False when the source's track does not go on from
        there (then it must be converted afresh)."""
        held = kept.newest
        if not held:
            return False
        fresh = self.source.track(system_id, held[0].utc_s)
        if tuple(fresh[: len(held)]) != held:
            return False
        if len(fresh) > len(held):
            kept.append(local_track(frame, fresh[len(held) :]), fresh)
        return True

    def end_look(self) -> None:
        """Forget the vehicles the look did not ask for, and the samples before the earliest time it asked for."""
        with self._lock:
            kept_now: dict[tuple[GeodeticPoint, int], _Kept] = {}
            for key, kept in self._kept.items():
                asked = kept.asked_from_utc_s
                if asked is None:
                    continue
                if asked > kept.from_utc_s:
                    track = kept.track.between(asked)
                    kept = _Kept(asked, track, kept.newest)
                kept.asked_from_utc_s = None
                kept_now[key] = kept
            self._kept = kept_now
