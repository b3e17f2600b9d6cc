"""The console in a real browser with two mothers on the simulator over MAVLink (RECOVERY_MOTHER_SYSTEM_IDS=250,251):

- both mothers are drawn as mothers (data-role, label M250 / M251), each in her colour of the config's palette
  (the plots'), with her route as read from her autopilot;
- a live plan across them colours each UAV's path, recovery point and marker by the mother the plan gives it;
- started, the execution table's mother column is the REST execution report's (the UAVs first awaiting the
  epoch), and the timeline's "now" is on the report's clock;
- the mothers' rows take the report's `mothers` states once they are judged (the live stream's `execution` event
  carries the report's `mothers`).

Geometry (local metres; mothers east at 150 m/s, UAVs at 100 m/s): mother 250 along north = 0, mother 251 along
north = -40 km; three UAVs ahead of each, flying west towards her, so each recovers some.
"""

from __future__ import annotations

import json

import pytest

from tests.browser.conftest import WatchedPage, watched_page
from tests.browser.console_stack import ConsoleStack, console_on_simulator
from tests.browser.plan_colours import drawn_colours, expected_colours
from tests.gcs.sitl_service import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.sitl, pytest.mark.timeout(120)]

SPEEDUP = 20.0
LEAD_TIME_S = 100.0  # 5 s of wall time: the plan and six uploads, so that the UAVs are first awaiting the epoch
MOTHERS = (250, 251)


def _line(north_m: float) -> dict:
    start = {"east_m": 0.0, "north_m": north_m, "heading_deg": 90.0}
    return {"start": start, "segments": [{"kind": "line", "length_m": 300_000.0}]}


def _uav(uav_id: int, east_m: float, north_m: float) -> dict:
    return {"id": uav_id, "east_m": east_m, "north_m": north_m, "heading_deg": 270.0}


SCENARIO = {
    "name": "two mothers side by side, three UAVs ahead of each",
    "mothers": [
        {"system_id": MOTHERS[0], "speed_m_s": 150.0, "route": _line(0.0)},
        {"system_id": MOTHERS[1], "speed_m_s": 150.0, "route": _line(-40_000.0)},
    ],
    "uavs": [
        _uav(1, 45_000.0, 3_000.0),
        _uav(2, 60_000.0, -3_000.0),
        _uav(3, 75_000.0, 2_000.0),
        _uav(4, 45_000.0, -37_000.0),
        _uav(5, 60_000.0, -43_000.0),
        _uav(6, 75_000.0, -38_000.0),
    ],
}


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> ConsoleStack:
    directory = tmp_path_factory.mktemp("console-mothers")
    file = directory / "two_mothers_side_by_side.json"
    file.write_text(json.dumps(SCENARIO))
    with console_on_simulator(directory, str(file), SPEEDUP) as running:
        yield running


@pytest.fixture(scope="module")
def console(browser, stack) -> WatchedPage:
    with watched_page(browser) as watched:
        watched.page.goto(stack.base_url + "/")
        watched.page.wait_for_selector("#stream-status[data-state=live]", timeout=15_000)
        yield watched


def _fills(console: WatchedPage) -> dict[int, str]:
    """Each vehicle marker's fill, as #rrggbb."""
    fills = console.page.evaluate(
        """() => Object.fromEntries([...document.querySelectorAll('.leaflet-marker-pane [data-uav-id]')].map(
            (m) => [m.dataset.uavId, getComputedStyle(m.querySelector('.body')).fill]))"""
    )
    return {int(sid): "#" + "".join(f"{int(c):02x}" for c in rgb[4:-1].split(",")) for sid, rgb in fills.items()}


def _shown_column(console: WatchedPage, selector: str, attribute: str) -> dict[int, str]:
    return console.page.evaluate(
        """([selector, attribute]) => Object.fromEntries(
            [...document.querySelectorAll('tr[data-execution-uav-id]')].map(
                (row) => [row.dataset.executionUavId, row.querySelector(selector)?.getAttribute(attribute) ?? null],
            ))""",
        [selector, attribute],
    )


def test_both_mothers_are_drawn_as_mothers_in_their_colours_with_their_routes(console, stack):
    config = stack.api.get("/console/config.json").json()
    assert config["mother_system_ids"] == list(MOTHERS) and config["mother_system_id"] == MOTHERS[0]
    page = console.page
    wait_for(
        "a marker for every vehicle",
        15,
        lambda: page.locator(".leaflet-marker-pane [data-uav-id]").count() == len(stack.system_ids),
    )
    for sid in MOTHERS:
        marker = page.locator(f"[data-uav-id='{sid}']")
        assert marker.get_attribute("data-role") == "mother" and "mother" in marker.get_attribute("class")
        assert marker.inner_text() == f"M{sid}"
    uav_roles = {page.get_attribute(f"[data-uav-id='{u['id']}']", "data-role") for u in SCENARIO["uavs"]}
    assert uav_roles == {"uav"}
    fills = _fills(console)
    assert [fills[sid] for sid in MOTHERS] == config["mother_colours"][:2]
    # Each route, read from her autopilot (GET /mothers/{id}/route), in her colour.
    wait_for("both mothers' routes", 15, lambda: page.locator("[data-mother-route]").count() == 2)
    routes = {name: colour for name, colour in drawn_colours(page).items() if name.startswith("route")}
    assert routes == {f"route {sid}": config["mother_colours"][i] for i, sid in enumerate(MOTHERS)}
    console.screenshot("30-two-mothers-live")
    assert console.errors == [] and console.refused == []


def _monitored_states(console: WatchedPage) -> set[str]:
    shown = set(_shown_column(console, ".badge", "data-state").values())
    return shown - {"planned", "not recovered", "uploaded", "started"}


def _execution(stack: ConsoleStack, plan_id: str) -> dict:
    return stack.api.get(f"/plans/{plan_id}/execution").json()


def test_a_started_live_plan_is_drawn_by_mother_and_the_mother_column_is_the_execution_reports(console, stack):
    config = stack.api.get("/console/config.json").json()
    page = console.page
    made = stack.api.post("/plans", json={"source": "live", "lead_time_s": LEAD_TIME_S, "name": "two mothers"})
    assert made.status_code == 201, made.text
    record = made.json()
    plan = record["plan"]
    assert [m["system_id"] for m in plan["mothers"]] == list(MOTHERS)
    assert all(m["recovered"] >= 1 for m in plan["mothers"]), plan["mothers"]
    wait_for("the plan shown", 15, lambda: page.evaluate("window.recoveryConsole?.shownPlanId()") == record["id"])

    # Each path and recovery point in its mother's colour, and each UAV's marker too.
    expected = expected_colours(plan, config["mother_colours"], config["mother_system_ids"])
    assert drawn_colours(page) == expected
    fills = _fills(console)
    recovered = [u for u in plan["uavs"] if u["recovered"]]
    assert {u["id"]: fills[u["id"]] for u in recovered} == {u["id"]: expected[f"path {u['id']}"] for u in recovered}

    upload = stack.api.post(f"/plans/{record['id']}/upload", json={"start": True}, timeout=60)
    assert upload.status_code == 200 and upload.json()["state"] == "done", upload.text

    def mother_column_as_the_api_says() -> bool:
        report = {str(u["id"]): str(u["mother_system_id"] or "") for u in _execution(stack, record["id"])["uavs"]}
        shown = _shown_column(console, "td.mother", "data-mother-system-id")
        return shown == report and bool(_monitored_states(console))

    wait_for("the mother column of the monitored plan, as the API gives it", 20, mother_column_as_the_api_says)
    first_states = _monitored_states(console)
    print(f"\nthe first monitored states shown: {sorted(first_states)}")
    # Before the epoch: "awaiting epoch", with a tooltip that says what it means.
    for badge in page.locator("#execution-table .badge[data-state=awaiting_epoch]").all():
        assert badge.inner_text() == "awaiting epoch" and "epoch" in badge.get_attribute("title")

    # The timeline's "now": the first fresh mother's clock against the epoch, as the report's clock is.
    def now_s() -> float | None:
        shown = page.get_attribute("#timeline line.now", "data-now-s")
        return float(shown) if shown and float(shown) > 0 else None

    wait_for("the timeline past the epoch", LEAD_TIME_S / SPEEDUP + 15, now_s)
    shown_now_s, vehicle_time_s = now_s(), _execution(stack, record["id"])["vehicle_time_s"]
    assert abs(shown_now_s - vehicle_time_s) < 2 * SPEEDUP, (shown_now_s, vehicle_time_s)
    console.screenshot("31-two-mothers-started")
    assert console.errors == [] and console.refused == []


def test_the_mothers_rows_take_the_execution_reports_mothers_states(console, stack):
    plan_id = console.page.evaluate("window.recoveryConsole?.shownPlanId()")
    # What the page is sent: one execution event of the live stream (follow=false ends it after one).
    answer = stack.api.get("/events", params={"live": "true", "follow": "false"})
    frames = answer.text.split("\n\n")
    execution_event = next(json.loads(f.split("data: ", 1)[1]) for f in frames if f.startswith("event: execution"))
    assert "mothers" in execution_event["data"], sorted(execution_event["data"])

    def mothers_as_the_api_says() -> dict | None:
        judged = _execution(stack, plan_id)["mothers"] or []
        report = {str(m["system_id"]): "on_route" if m["on_route"] else "off_route" for m in judged}
        shown = console.page.evaluate(
            """() => Object.fromEntries([...document.querySelectorAll('tr[data-execution-mother-id]')].map(
                (row) => [row.dataset.executionMotherId, row.dataset.state]))"""
        )
        return report if len(judged) == len(MOTHERS) and shown == report else None

    states = wait_for("both mothers judged on the page, as the API judges them", 15, mothers_as_the_api_says)
    assert states == {str(sid): "on_route" for sid in MOTHERS}  # they fly the routes the plan was made on
