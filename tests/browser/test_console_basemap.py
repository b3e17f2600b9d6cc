"""The console with a basemap (RECOVERY_CONSOLE_TILE_URL): the page asks that host for its tiles and nothing
else, its Content-Security-Policy lets the tiles in, and the plan is drawn on the geographic map. The tile server
is stood in for by the test (playwright answers its requests with one PNG); no request leaves the machine."""

from __future__ import annotations

from urllib.parse import urlsplit

import pytest

from tests.browser.conftest import watched_page
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import settings_for
from tests.gcs.sitl_service import wait_for
from tests.robustness.service_helpers import REPO, served

pytestmark = [pytest.mark.browser, pytest.mark.timeout(120)]

TILE_HOST = "tiles.basemap.invalid"  # .invalid: never resolves, whatever the network
TILE_PNG = (REPO / "gcs/static/vendor/leaflet-1.9.4/images/layers.png").read_bytes()


def test_a_tile_url_gives_a_geographic_map_with_tiles_from_that_host_only(browser, tmp_path):
    settings = settings_for(tmp_path, console_tile_url=f"https://{{s}}.{TILE_HOST}/{{z}}/{{x}}/{{y}}.png")
    with served(settings) as (base, _app), watched_page(browser) as console:
        import httpx

        record = httpx.post(f"{base}/plans", json=hand_made_scenario_data(), timeout=30).json()
        tiles: list[str] = []

        def tile(route) -> None:
            tiles.append(route.request.url)
            route.fulfill(status=200, content_type="image/png", body=TILE_PNG)

        console.page.route(f"https://*.{TILE_HOST}/**", tile)  # the newest route is tried first
        console.page.goto(base + "/")
        wait_for("the plan shown", 10, lambda: console.page.evaluate("window.recoveryConsole?.shownPlanId()"))
        wait_for("tiles", 10, lambda: console.page.locator("img.leaflet-tile-loaded").count() > 0)
        recovered = {u["id"] for u in record["plan"]["uavs"] if u["recovered"]}
        assert console.page.locator("[data-plan-uav-id]").count() == len(recovered)
        assert tiles and all(urlsplit(url).hostname.endswith("." + TILE_HOST) for url in tiles)
        assert console.refused == [] and console.errors == []
        console.screenshot("20-basemap")
