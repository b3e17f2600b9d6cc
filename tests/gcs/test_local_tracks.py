"""TrackCache: each look converts only the samples that are new, and answers what converting afresh would."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.services.fleet_link import TrackSample
from gcs.services.local_tracks import TrackCache, local_track
from links.geodesy import GeodeticPoint, LocalFrame

FRAME = LocalFrame(GeodeticPoint(45.0, 7.0, 0.0))


def _sample(utc_s: float, lat_deg: float = 45.0) -> TrackSample:
    return TrackSample(utc_s, lat_deg, 7.0 + utc_s * 1e-4, 90.0, 100.0)


class _Recorder:
    """A source that counts the samples it hands out."""

    def __init__(self, samples: list[TrackSample]):
        self.samples = samples
        self.handed_out = 0

    def track(self, system_id: int, since_utc_s: float = -math.inf) -> list[TrackSample]:
        given = [s for s in self.samples if s.utc_s >= since_utc_s]
        self.handed_out += len(given)
        return given

    def captures(self):
        return []

    def vehicle_now_utc_s(self, system_id: int):
        return None


def _same(got, samples: list[TrackSample]) -> None:
    expected = local_track(FRAME, samples)
    for name in ("utc_s", "east_m", "north_m", "heading_deg", "ground_speed_m_s"):
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name))


def test_a_growing_track_is_converted_once_and_equals_a_fresh_conversion():
    recorder = _Recorder([_sample(float(t)) for t in range(100)])
    cache = TrackCache(recorder)
    _same(cache.track(FRAME, 7, 10.0), recorder.samples[10:])
    recorder.samples += [_sample(float(t)) for t in range(100, 103)]
    recorder.handed_out = 0
    _same(cache.track(FRAME, 7, 10.0), recorder.samples[10:])
    # Only the newest sample held (to check that the track goes on from it) and the three new ones.
    assert recorder.handed_out == 4
    # A later `since` is a slice of what is held; an earlier one converts afresh.
    _same(cache.track(FRAME, 7, 50.5), recorder.samples[51:])
    _same(cache.track(FRAME, 7, 0.0), recorder.samples)


def test_equal_time_stamps_at_the_end_are_not_taken_for_a_new_flight():
    # The recorder keeps a sample stamped as the one before it: both are held, and the next look goes on.
    recorder = _Recorder([_sample(0.0), _sample(1.0), _sample(1.0, lat_deg=45.001)])
    cache = TrackCache(recorder)
    _same(cache.track(FRAME, 7), recorder.samples)
    recorder.samples.append(_sample(2.0))
    recorder.handed_out = 0
    _same(cache.track(FRAME, 7), recorder.samples)
    assert recorder.handed_out == 3


def test_a_track_that_does_not_go_on_from_the_newest_sample_held_is_converted_afresh():
    recorder = _Recorder([_sample(float(t)) for t in range(10)])
    cache = TrackCache(recorder)
    cache.track(FRAME, 7)
    # Another flight's samples (a simulator restarted into the same recorder): the newest held is gone.
    recorder.samples = [_sample(float(t), lat_deg=45.01) for t in range(5)]
    _same(cache.track(FRAME, 7), recorder.samples)
    recorder.samples = []
    assert len(cache.track(FRAME, 7)) == 0


def test_end_look_forgets_what_the_look_did_not_ask_for():
    recorder = _Recorder([_sample(float(t)) for t in range(50)])
    cache = TrackCache(recorder)
    cache.track(FRAME, 7, 0.0)
    cache.track(FRAME, 8, 0.0)
    cache.end_look()
    cache.track(FRAME, 7, 20.0)  # the next look asks for vehicle 7 from 20 s only
    cache.end_look()
    recorder.handed_out = 0
    _same(cache.track(FRAME, 7, 20.0), recorder.samples[20:])
    assert recorder.handed_out == 1  # still held
    _same(cache.track(FRAME, 8, 0.0), recorder.samples)
    assert recorder.handed_out == 51  # forgotten: converted afresh
    _same(cache.track(FRAME, 7, 10.0), recorder.samples[10:])  # trimmed to 20 s: afresh from 10 s


def test_frames_are_kept_apart():
    recorder = _Recorder([_sample(float(t)) for t in range(5)])
    cache = TrackCache(recorder)
    other = LocalFrame(GeodeticPoint(45.1, 7.0, 0.0))
    here = cache.track(FRAME, 7)
    there = cache.track(other, 7)
    assert there.north_m[0] == pytest.approx(here.north_m[0] - 11_120.0, abs=20.0)


def test_samples_beyond_the_local_plane_are_left_out_and_the_rest_kept():
    # 45 N 7 E: 1e-4 deg of longitude per second is about 7.9 m; a latitude 5 deg north is about 556 km away.
    near = [_sample(float(t)) for t in range(10)]
    far = [_sample(10.0, lat_deg=50.0), _sample(11.0, lat_deg=49.0)]  # 556 km and 445 km north
    track = local_track(FRAME, near + far)
    assert list(track.utc_s) == [float(t) for t in range(10)] + [11.0]
    assert track.north_m[-1] == pytest.approx(FRAME.to_local(49.0, 7.0011)[1])
    _same(track.between(0.0, 9.5), near)
    # Through the cache too: a far sample arriving in a later look is left out, the near ones after it kept.
    recorder = _Recorder(list(near))
    cache = TrackCache(recorder)
    cache.track(FRAME, 3)
    recorder.samples += [far[0], _sample(12.0)]
    assert list(cache.track(FRAME, 3).utc_s) == [float(t) for t in range(10)] + [12.0]


def test_range_is_the_geodesic_distance_from_the_origin():
    ranges = FRAME.range_m(np.array([45.0, 50.0]), np.array([7.0, 7.0]))
    assert ranges[0] == 0.0 and ranges[1] == pytest.approx(556_000.0, rel=0.002)  # 5 deg of meridian
