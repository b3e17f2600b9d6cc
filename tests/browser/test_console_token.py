"""The console against a service that requires its API token (no MAVLink link: explicit-scenario plans only).

The page, its scripts and its config load without the token; it asks for the token before it opens the stream,
sends it as a header (the stream is read with fetch, not EventSource), and with it shows a plan made through the
API, its plots and its mission files, byte for byte as the API serves them. A wrong token is refused and the
page asks again.
"""

from __future__ import annotations

import json
import math
from pathlib import Path as FilePath

import httpx
import pytest

from links.geodesy import GeodeticPoint, LocalFrame
from tests.browser.conftest import watched_page
from tests.browser.plan_colours import drawn_colours, expected_colours, plotted_colours
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import settings_for
from tests.gcs.sitl_service import wait_for
from tests.robustness.service_helpers import served

pytestmark = [pytest.mark.browser, pytest.mark.timeout(120)]

TOKEN = "console-token-for-tests"


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    with served(settings_for(tmp_path_factory.mktemp("token"), api_token=TOKEN)) as (base, _app):
        yield base


def test_the_console_asks_for_the_token_and_shows_plans_plots_and_missions_with_it(browser, service):
    authorization = {"Authorization": f"Bearer {TOKEN}"}
    with httpx.Client(base_url=service, headers=authorization, timeout=30) as api:
        record = api.post("/plans", json=hand_made_scenario_data()).json()
        paths_png = api.get(f"/plans/{record['id']}/plot/paths.png").content
        mission = api.get(f"/plans/{record['id']}/missions/1", params={"format": "json"}).text
    with watched_page(browser) as console:
        page = console.page
        page.goto(service + "/")
        page.wait_for_selector("#stream-status[data-state=unauthorized]", timeout=10_000)
        assert page.is_visible("#token-form")
        assert not any("/events" in url for url in console.requests)  # no stream without the token
        page.fill("#token-input", TOKEN)
        page.click("#token-form button")
        page.wait_for_selector("#stream-status[data-state=live]", timeout=10_000)
        # Polled from here: the page's Content-Security-Policy (no eval) rules out wait_for_function.
        wait_for("the plan shown", 10, lambda: page.evaluate("window.recoveryConsole?.shownPlanId()") == record["id"])
        recovered = {u["id"] for u in record["plan"]["uavs"] if u["recovered"]}
        shown = page.locator("[data-plan-uav-id]")
        assert {int(shown.nth(i).get_attribute("data-plan-uav-id")) for i in range(shown.count())} == recovered
        assert "plan" in page.locator("#event-log li").first.get_attribute("data-kind")
        # A plan for one mother is drawn as it always was: her route red, no mother column, no mothers' rows.
        assert page.get_attribute("[data-mother-route]", "stroke") == "#d84315"
        assert page.locator("td.mother, [data-timeline-mother]").count() == 0
        assert not page.is_visible("#mother-heading") and not page.is_visible("#mothers-table")

        page.click("[data-plot=paths]")
        wait_for(
            "the plot shown", 10, lambda: page.evaluate("document.querySelector('#viewer-body img')?.naturalWidth")
        )
        with page.expect_download() as download:
            page.click("#viewer-download")
        assert FilePath(download.value.path()).read_bytes() == paths_png
        console.screenshot("10-token-plot")
        page.click("#viewer button")

        page.select_option("#mission-format", "json")
        page.click("#mission-view")
        page.wait_for_selector("#viewer-body pre", timeout=10_000)
        assert page.inner_text("#viewer-body pre") == mission
        page.click("#viewer button")
        assert console.errors == [] and console.refused == []


def test_a_wrong_token_is_refused_and_the_console_asks_again(browser, service):
    with watched_page(browser) as console:
        page = console.page
        page.goto(service + "/")
        page.wait_for_selector("#token-form:not([hidden])", timeout=10_000)
        page.fill("#token-input", "not-the-token")
        page.click("#token-form button")
        page.wait_for_selector("#stream-status[data-state=unauthorized]", timeout=10_000)
        assert "refused the token" in page.inner_text("#action-message")
        # The browser logs the refused requests themselves; nothing else went wrong.
        assert all("401" in error for error in console.errors), console.errors


def test_the_basemap_placement_of_local_metres_matches_the_services_projection(browser, service):
    # The page's localToLatLon (for a basemap) against links.geodesy's azimuthal equidistant plane on WGS-84.
    points = [
        (origin_lat_deg, distance_m * math.sin(math.radians(bearing)), distance_m * math.cos(math.radians(bearing)))
        for origin_lat_deg in (0.0, 45.0, -60.0)
        for distance_m in (10_000.0, 100_000.0, 200_000.0)
        for bearing in range(0, 360, 30)
    ]
    with watched_page(browser) as console:
        console.page.goto(service + "/")
        placed = console.page.evaluate(
            """async (points) => {
                const { localToLatLon } = await import('./console/static/geometry.js');
                return points.map(([lat, east, north]) => localToLatLon({ lat_deg: lat, lon_deg: 10 }, east, north));
            }""",
            points,
        )
    worst_m: dict[float, float] = {}
    for (origin_lat_deg, east_m, north_m), (lat_deg, lon_deg) in zip(points, placed, strict=True):
        local = LocalFrame(GeodeticPoint(origin_lat_deg, 10.0)).point_to_local(GeodeticPoint(lat_deg, lon_deg))
        distance_m = round(math.hypot(east_m, north_m))
        error_m = math.hypot(local.east_m - east_m, local.north_m - north_m)
        worst_m[distance_m] = max(worst_m.get(distance_m, 0.0), error_m)
    assert worst_m[10_000] < 0.2 and worst_m[100_000] < 10.0 and worst_m[200_000] < 40.0, worst_m


def test_vehicles_are_drawn_from_snapshots_the_mother_apart_stale_ones_grey_and_gone_ones_removed(browser, service):
    # Snapshots fed to the page's own render hook (no token given, so the page has no stream to overwrite them).
    def vehicle(system_id: int, role: str, east_m: float, stale: bool = False) -> dict:
        return {
            "system_id": system_id, "role": role, "mode": "AUTO", "armed": True, "lat_deg": 0.0, "lon_deg": 0.0,
            "alt_m": 100.0, "east_m": east_m, "north_m": 1000.0, "heading_deg": 90.0, "course_deg": 90.0,
            "ground_speed_m_s": 100.0, "vehicle_utc_s": 1.0, "age_s": 9.0 if stale else 0.1, "stale": stale,
            "mission_current_seq": None, "mission_total_items": None,
        }  # fmt: skip

    with watched_page(browser) as console:
        page = console.page
        page.goto(service + "/")
        page.wait_for_selector("#stream-status[data-state=unauthorized]", timeout=10_000)
        first = [vehicle(1, "uav", 0.0), vehicle(2, "uav", 5000.0), vehicle(250, "mother", -5000.0)]
        page.evaluate("(data) => window.recoveryConsole.applyTelemetry(data)", {"vehicles": first})
        markers = page.locator(".leaflet-marker-pane [data-uav-id]")
        assert sorted(int(markers.nth(i).get_attribute("data-uav-id")) for i in range(markers.count())) == [1, 2, 250]
        assert page.get_attribute("[data-uav-id='250']", "data-role") == "mother"
        second = [vehicle(1, "uav", 1000.0), vehicle(250, "mother", -4000.0, stale=True)]
        page.evaluate("(data) => window.recoveryConsole.applyTelemetry(data)", {"vehicles": second})
        assert page.locator("[data-uav-id='2']").count() == 0  # no longer heard (expired): removed
        fills = page.evaluate(
            """() => Object.fromEntries([...document.querySelectorAll('[data-uav-id]')].map(
                (m) => [m.dataset.uavId, getComputedStyle(m.querySelector('.body')).fill]))"""
        )
        assert fills["250"] == "rgb(154, 160, 166)" and fills["1"] == "rgb(21, 101, 192)"  # grey; the UAV blue
        assert page.evaluate("window.recoveryConsole.vehiclePositions()")["1"] == {"east_m": 1000.0, "north_m": 1000.0}
        assert "2 vehicles, 1 stale" in page.inner_text("#vehicle-count")
        assert console.errors == []


def test_a_plan_for_two_mothers_is_drawn_each_uav_in_its_mothers_colour(browser, service):
    scenario = json.loads((FilePath(__file__).resolve().parents[2] / "examples" / "two_mothers_60.json").read_text())
    authorization = {"Authorization": f"Bearer {TOKEN}"}
    with httpx.Client(base_url=service, headers=authorization, timeout=60) as api:
        made = api.post("/plans", json=scenario)
        assert made.status_code == 201, made.text
        record = made.json()
        config = api.get("/console/config.json").json()
    plan = record["plan"]
    assert [m["system_id"] for m in plan["mothers"]] == [250, 251]
    assert config["mother_system_ids"] == [250] and config["mother_system_id"] == 250
    plotted = plotted_colours(plan)
    # The config's palette is the plots': mother 250 (configured) the first colour, 251 (not) the next.
    assert config["mother_colours"][:2] == [plotted["route 250"], plotted["route 251"]]
    expected = expected_colours(plan, config["mother_colours"], config["mother_system_ids"])
    with watched_page(browser) as console:
        page = console.page
        page.goto(service + "/")
        page.wait_for_selector("#token-form:not([hidden])", timeout=10_000)
        page.fill("#token-input", TOKEN)
        page.click("#token-form button")
        page.wait_for_selector("#stream-status[data-state=live]", timeout=10_000)
        wait_for("the plan shown", 10, lambda: page.evaluate("window.recoveryConsole?.shownPlanId()") == record["id"])
        assert page.locator("[data-mother-route]").count() == 2
        recovered = [u for u in plan["uavs"] if u["recovered"]]
        assert page.locator("[data-plan-uav-id]").count() == len(recovered)
        assert page.locator("[data-recovery-order]").count() == len(recovered)
        drawn = drawn_colours(page)
        assert drawn == expected
        # Each path, recovery point and route as the plots colour it (gcs.plots.paths_figure).
        assert drawn == {name: plotted[name] for name in drawn}
        assert {expected[f"path {u['id']}"] for u in recovered} == set(config["mother_colours"][:2])
        # The table names each UAV's mother; the timeline has a lane group per mother, then the unrecovered.
        mothers = page.evaluate(
            """() => Object.fromEntries([...document.querySelectorAll('tr[data-execution-uav-id]')].map(
                (row) => [row.dataset.executionUavId, row.querySelector('td.mother').dataset.motherSystemId]))"""
        )
        assert mothers == {str(u["id"]): str(u["mother_system_id"] or "") for u in plan["uavs"]}
        assert page.is_visible("#mother-heading") and page.is_visible("#mothers-table")
        lanes = page.locator("[data-timeline-mother]")
        assert [lanes.nth(i).get_attribute("data-timeline-mother") for i in range(lanes.count())] == (
            ["250", "251"] + ([""] if len(recovered) < len(plan["uavs"]) else [])
        )
        assert page.locator("[data-timeline-order]").count() == len(recovered)
        console.screenshot("11-two-mothers")
        assert console.errors == [] and console.refused == []
