"""The console in a real browser, on the service and the simulator over MAVLink: 30 UAVs and the mother
(examples/swarm30_maneuvering.json at 10x).

- the page loads with no console error and no request to anything but the service;
- every vehicle appears, with data-uav-id, where the simulator has it, and moves as it flies;
- Plan draws each recovered UAV's planned path (data-plan-uav-id) and its recovery point numbered in the plan's
  recovery order (data-recovery-order), the path ending at the planned recovery pose;
- Upload and Start change the execution states, to the ones GET /plans/{id}/execution gives.
Screenshots go to test-artifacts/browser/.
"""

from __future__ import annotations

import math
import statistics
import time

import pytest

from tests.browser.conftest import WatchedPage, watched_page
from tests.browser.console_stack import ConsoleStack, console_on_simulator
from tests.gcs.sitl_service import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.sitl, pytest.mark.timeout(240)]

SPEEDUP = 10.0
# Vehicle seconds to the plan's epoch: 40 wall seconds at 10x, for planning and two uploads of 30 missions on
# a loaded machine (with 15 s, a Start that came after the epoch was refused as stale, and the states never moved).
LEAD_TIME_S = 400
# awaiting_epoch: Start comes well before the epoch (LEAD_TIME_S), so the UAVs are first awaiting it.
MONITOR_STATES = {"awaiting_epoch", "on_track", "deviating", "off_plan", "lost", "captured", "missed"}


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> ConsoleStack:
    with console_on_simulator(tmp_path_factory.mktemp("console"), "swarm30_maneuvering.json", SPEEDUP) as running:
        yield running


@pytest.fixture(scope="module")
def console(browser, stack) -> WatchedPage:
    with watched_page(browser) as watched:
        watched.page.goto(stack.base_url + "/")
        watched.page.wait_for_selector("#stream-status[data-state=live]", timeout=15_000)
        yield watched


def _marker_count(console: WatchedPage) -> int:
    return console.page.locator(".leaflet-marker-pane [data-uav-id]").count()


def _positions_against_simulator(console: WatchedPage, stack: ConsoleStack) -> dict[int, tuple[float, float, float]]:
    """Each vehicle: where the page draws it, where the simulator has it just after, and how far apart."""
    shown = console.page.evaluate("window.recoveryConsole.vehiclePositions()")
    result = {}
    for sid in stack.system_ids:
        truth = stack.simulator.snapshot(sid).state
        drawn = shown[str(sid)]
        result[sid] = (
            drawn["east_m"],
            drawn["north_m"],
            math.hypot(drawn["east_m"] - truth.east_m, drawn["north_m"] - truth.north_m),
        )
    return result


def test_the_page_loads_with_no_console_error_and_no_external_request(console, stack):
    wait_for("a marker for every vehicle", 15, lambda: _marker_count(console) == len(stack.system_ids))
    console.page.wait_for_timeout(1000)  # a few more snapshots, the mother's route, the plan list
    console.screenshot("01-loaded")
    assert console.errors == []
    assert console.refused == []
    assert console.requests and all(url.startswith(stack.base_url + "/") for url in console.requests)
    paths = {url[len(stack.base_url) :] for url in console.requests}
    assert {"/", "/console/config.json", "/events?live=true"} <= paths
    # Everything live comes on the one stream: no vehicle, nor execution report, is polled.
    assert not [path for path in paths if path.startswith("/vehicles") or path.endswith("/execution")]


def test_every_vehicle_appears_where_the_simulator_has_it_and_moves_as_it_flies(console, stack):
    wait_for("a marker for every vehicle", 15, lambda: _marker_count(console) == len(stack.system_ids))
    markers = console.page.locator(".leaflet-marker-pane [data-uav-id]")
    shown_ids = {int(markers.nth(i).get_attribute("data-uav-id")) for i in range(markers.count())}
    assert shown_ids == stack.system_ids
    mother = console.page.locator(f"[data-uav-id='{250}']")
    assert mother.get_attribute("data-role") == "mother" and "mother" in mother.get_attribute("class")

    before = _positions_against_simulator(console, stack)
    console.page.wait_for_timeout(2000)
    after = _positions_against_simulator(console, stack)
    for sid in stack.system_ids:
        speed_m_s = 150.0 if sid == 250 else 100.0
        # The page is at most a snapshot (0.2 s) and the link's latency behind the simulator: 1 s of flight.
        tolerance_m = speed_m_s * SPEEDUP * 1.0 + 100.0
        assert before[sid][2] < tolerance_m, f"vehicle {sid} drawn {before[sid][2]:.0f} m from where it is"
        assert after[sid][2] < tolerance_m, f"vehicle {sid} drawn {after[sid][2]:.0f} m from where it is"
        moved_m = math.hypot(after[sid][0] - before[sid][0], after[sid][1] - before[sid][1])
        assert moved_m > speed_m_s * SPEEDUP * 1.0, f"vehicle {sid} moved only {moved_m:.0f} m in 2 s"
    # Each marker points along the vehicle's course (the simulator's heading: no wind), within what it turns in
    # half a second at 10x (2 km turns at 100 m/s: 14 degrees).
    rotations = console.page.evaluate(
        """() => Object.fromEntries([...document.querySelectorAll('.leaflet-marker-pane [data-uav-id]')].map(
            (m) => [m.dataset.uavId, parseFloat(m.querySelector('svg').style.transform.slice(7))]))"""
    )
    for sid in stack.system_ids:
        compass_deg = (90.0 - math.degrees(stack.simulator.snapshot(sid).state.heading_rad)) % 360.0
        off_deg = abs((rotations[str(sid)] - compass_deg + 180.0) % 360.0 - 180.0)
        assert off_deg < 25.0, f"vehicle {sid} drawn heading {rotations[str(sid)]:.0f}, flies {compass_deg:.0f}"
    renders = console.page.evaluate("window.recoveryConsole.renderTimes()")
    assert renders and {r["vehicles"] for r in renders} == {len(stack.system_ids)}
    frame_ms = [r["frame_ms"] for r in renders]
    print(
        f"\nconsole, live at 31 vehicles: {len(renders)} snapshots, refresh to the end of the frame median "
        f"{statistics.median(frame_ms):.1f} ms, worst {max(frame_ms):.1f} ms"
    )
    assert console.errors == []


def _click_plan(console: WatchedPage, stack: ConsoleStack) -> dict:
    page = console.page
    before = page.evaluate("window.recoveryConsole?.shownPlanId()")
    page.fill("#lead-time", str(LEAD_TIME_S))
    page.click("#plan-button")
    plan_id = wait_for(
        "the console to show its new plan",
        30,
        lambda: (shown := page.evaluate("window.recoveryConsole?.shownPlanId()")) != before and shown,
    )
    return stack.api.get(f"/plans/{plan_id}").json()


def test_plan_draws_the_planned_paths_and_the_recovery_points_numbered_in_recovery_order(console, stack):
    record = _click_plan(console, stack)
    plan = record["plan"]
    assert record["source"] == "live" and plan["recovered"] > 20
    recovered = {u["id"] for u in plan["uavs"] if u["recovered"]}
    page = console.page
    paths = page.locator("[data-plan-uav-id]")
    assert {int(paths.nth(i).get_attribute("data-plan-uav-id")) for i in range(paths.count())} == recovered
    points = page.locator("[data-recovery-order]")
    by_order = {
        int(points.nth(i).get_attribute("data-recovery-order")): int(
            points.nth(i).get_attribute("data-recovery-uav-id")
        )
        for i in range(points.count())
    }
    assert by_order == {order: uav_id for order, uav_id in enumerate(plan["sequence"], start=1)}
    assert page.locator("[data-recovery-order='1']").inner_text() == "1"
    # The page's own path sampler ends each path at the planner's recovery pose.
    ends = page.evaluate(
        """async (uavs) => {
            const { samplePath } = await import('./console/static/geometry.js');
            return uavs.map((u) => samplePath(u.path.start, u.path.segments).at(-1));
        }""",
        [u for u in plan["uavs"] if u["recovered"]],
    )
    for uav, (east_m, north_m) in zip([u for u in plan["uavs"] if u["recovered"]], ends, strict=True):
        pose = uav["recovery_pose"]
        assert math.hypot(east_m - pose["east_m"], north_m - pose["north_m"]) < 0.5, uav["id"]
    assert page.locator("[data-timeline-order]").count() == len(recovered)
    console.screenshot("02-planned")
    assert console.errors == []


def _shown_states(console: WatchedPage) -> dict[int, str]:
    rows = console.page.locator("#execution-table tr[data-execution-uav-id]")
    return {
        int(rows.nth(i).get_attribute("data-execution-uav-id")): rows.nth(i).get_attribute("data-state")
        for i in range(rows.count())
    }


def test_upload_and_start_change_the_execution_states(console, stack):
    record = _click_plan(console, stack)
    recovered = {u["id"] for u in record["plan"]["uavs"] if u["recovered"]}
    states = _shown_states(console)
    assert {states[uav_id] for uav_id in recovered} == {"planned"}

    console.page.click("#upload-button")
    wait_for(
        "the uploaded states",
        60,
        lambda: {_shown_states(console)[uav_id] for uav_id in recovered} == {"uploaded"},
    )
    upload = stack.api.get(f"/plans/{record['id']}/upload").json()
    assert upload["state"] == "done" and not upload["start"]

    started_at = time.monotonic()
    console.page.click("#start-button")

    def states_as_the_api_says() -> bool:
        shown = _shown_states(console)
        execution = stack.api.get(f"/plans/{record['id']}/execution").json()
        expected = {u["id"]: u["state"] for u in execution["uavs"] if u["id"] in recovered}
        return all(shown[uav_id] in MONITOR_STATES for uav_id in recovered) and shown == {**shown, **expected}

    wait_for("the execution states of the started plan, as the API gives them", 60, states_as_the_api_says)
    print(f"\nexecution states on the page {time.monotonic() - started_at:.1f} s after Start")
    modes = console.page.locator("#execution-table tr[data-execution-uav-id] td.mode").all_inner_texts()
    assert "AUTO" in modes
    # The timeline's "now" is the mother's clock against the plan's epoch, as the execution report has it.
    now_s = float(console.page.get_attribute("#timeline line.now", "data-now-s"))
    vehicle_time_s = stack.api.get(f"/plans/{record['id']}/execution").json()["vehicle_time_s"]
    assert abs(now_s - vehicle_time_s) < 2 * SPEEDUP, (now_s, vehicle_time_s)
    console.screenshot("03-started")
    assert console.errors == []


def test_replan_makes_a_live_plan_that_replaces_the_shown_one(console, stack):
    shown = console.page.evaluate("window.recoveryConsole?.shownPlanId()")
    console.page.click("#replan-button")
    replan_id = wait_for(
        "the replan shown",
        30,
        lambda: (now := console.page.evaluate("window.recoveryConsole?.shownPlanId()")) != shown and now,
    )
    record = stack.api.get(f"/plans/{replan_id}").json()
    assert record["replaces"] == shown and record["source"] == "live"
    assert f"replaces {shown}" in console.page.inner_text("#plan-summary")
    wait_for("the replan event in the log", 10, lambda: console.page.locator("#event-log li[data-kind=replan]").count())
    assert console.errors == []
