"""The service's capture reports (TrackRecorder): a capture report heard twice, or three times, is one capture;
its time is the instant the report gives (the simulator's `at <vehicle UTC s>`), so that a repeat heard seconds
later, after the first copy was lost, times the capture exactly; a report without one is timed when heard.
Frames are encoded and parsed by pymavlink, as a link delivers them."""

from __future__ import annotations

import pytest

from gcs.services.fleet_link import TrackRecorder
from links.connection import Received
from links.mavlink_dialect import get_dialect
from links.telemetry import RoleConfig, TelemetryRegistry
from sim.recovery import capture_report

d = get_dialect()
UAV = 7
START_UTC_S = 1_700_000_000.0


class _Vehicle:
    """UAV 7's frames, one vehicle second per ground second, from ground time 100 s."""

    def __init__(self):
        self.registry = TelemetryRegistry(RoleConfig(mother_system_id=250))
        self.recorder = TrackRecorder(self.registry)
        self._mav = d.MAVLink(None, srcSystem=UAV, srcComponent=1)
        self._parser = d.MAVLink(None)

    def deliver(self, message, ground_s: float) -> None:
        received = Received(self._parser.parse_char(message.pack(self._mav)), 0, ground_s, None)
        self.registry.on_message(received)
        self.recorder.on_message(received)

    def fly(self, ground_s: float) -> None:
        """A heartbeat, the vehicle's clock and a position at this ground second."""
        utc_s = START_UTC_S + ground_s - 100.0
        boot_ms = int((ground_s - 100.0) * 1000)
        self.deliver(
            d.MAVLink_heartbeat_message(
                d.MAV_TYPE_FIXED_WING,
                d.MAV_AUTOPILOT_ARDUPILOTMEGA,
                d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                10,
                d.MAV_STATE_ACTIVE,
                3,
            ),
            ground_s,
        )
        self.deliver(d.MAVLink_system_time_message(int(utc_s * 1e6), boot_ms), ground_s)
        self.deliver(
            d.MAVLink_global_position_int_message(boot_ms, 450_000_000, 70_000_000, 100_000, 100_000, 1000, 0, 0, 9000),
            ground_s,
        )

    def say(self, text: str, ground_s: float) -> None:
        self.deliver(d.MAVLink_statustext_message(d.MAV_SEVERITY_NOTICE, text.encode()), ground_s)


def test_repeats_of_a_capture_report_are_one_capture_at_the_reported_instant():
    vehicle = _Vehicle()
    for ground_s in range(100, 111):
        vehicle.fly(float(ground_s))
    captured_at_utc_s = START_UTC_S + 3.25
    report = capture_report(250, captured_at_utc_s)
    # The first copy (at ground 103.3 s) was lost: the repeats come with the next heartbeats.
    for ground_s in (104.0, 105.0, 106.0):
        vehicle.say(report, ground_s)
    (capture,) = vehicle.recorder.captures()
    assert capture.system_id == UAV and capture.text == report
    assert capture.utc_s == pytest.approx(captured_at_utc_s, abs=1e-6)


def test_a_report_without_an_instant_is_timed_when_heard_and_repeats_are_still_one():
    vehicle = _Vehicle()
    for ground_s in range(100, 111):
        vehicle.fly(float(ground_s))
    vehicle.say("Captured by mother aircraft", 104.0)
    vehicle.say("Captured by mother aircraft", 105.0)
    (capture,) = vehicle.recorder.captures()
    assert capture.utc_s == pytest.approx(START_UTC_S + 4.0, abs=0.05)


@pytest.mark.parametrize(
    "text",
    [f"Captured by mother 250 at {START_UTC_S + 5000:.3f}", "Captured by mother 250 at 12", "Captured at nan"],
)
def test_an_instant_far_from_when_the_report_was_heard_is_not_believed(text):
    vehicle = _Vehicle()
    for ground_s in range(100, 111):
        vehicle.fly(float(ground_s))
    vehicle.say(text, 104.0)
    (capture,) = vehicle.recorder.captures()
    assert capture.utc_s == pytest.approx(START_UTC_S + 4.0, abs=0.05)
