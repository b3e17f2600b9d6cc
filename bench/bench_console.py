"""Benchmark of the console's refresh at 31 vehicles, in a real browser (Debian's chromium, through playwright).

The simulator flies examples/swarm30_maneuvering.json (30 UAVs and the mother: 31 vehicles) at 10x over MAVLink;
the service runs under uvicorn on 127.0.0.1 with its telemetry stream at 5 Hz; the console is open in headless
chromium, with a live plan of the 30 UAVs uploaded, started and drawn. For --wall-s seconds it applies the
stream's snapshots as they come. For each snapshot the page records (window.recoveryConsole.renderTimes):
- `handled_ms`: the page's whole refresh, every marker, heading, trail, staleness, the count and the timeline's
  cursor, from the parsed snapshot to the DOM updated;
- `frame_ms`: from the same start to the end of the browser frame that shows it (requestAnimationFrame, then a
  task): style, layout and paint included, and the wait for the frame.
Printed with the snapshots received per second (5 when the page keeps up), and the time the execution table takes
to apply each execution update (1 Hz).

The peer, in the same page and measured the same way: Leaflet alone, 31 plain divIcon markers moved by setLatLng
per update, nothing else: the least a Leaflet map can do per snapshot.

Usage: .venv/bin/python bench/bench_console.py [--wall-s 20]
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import uvicorn

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.core.config import Settings  # noqa: E402
from gcs.main import create_app  # noqa: E402
from sim.config import SimConfig  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.simulator import SimulatorProcess  # noqa: E402

SCENARIO = ROOT / "examples" / "swarm30_maneuvering.json"
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
SPEEDUP = 10.0
MOTHER_SYSTEM_ID = 250
TELEMETRY_RATE_HZ = 5.0

# Leaflet alone: 31 markers moved `count` times, each timed to the end of its frame as the console's are.
PEER_SCRIPT = """async (count) => {
    const box = document.createElement("div");
    box.style.cssText = "position:fixed;left:0;top:0;width:900px;height:600px;z-index:2000";
    document.body.append(box);
    const map = L.map(box, { crs: L.CRS.Simple, minZoom: -14 }).setView([50000, 100000], -9);
    const svg = '<svg width="24" height="24" viewBox="0 0 24 24"><path d="M12 3 L18 19 L12 15.5 L6 19 Z"/></svg>';
    const markers = Array.from({ length: 31 }, (_, i) =>
        L.marker([i * 3000, i * 5000], { icon: L.divIcon({ html: svg, iconSize: [24, 24] }) }).addTo(map));
    const times = [];
    for (let k = 0; k < count; k += 1) {
        const started = performance.now();
        markers.forEach((marker, i) => marker.setLatLng([i * 3000 + k * 150, i * 5000 + k * 100]));
        const handled = performance.now() - started;
        await new Promise((resolve) => requestAnimationFrame(() => setTimeout(resolve, 0)));
        times.push({ handled_ms: handled, frame_ms: performance.now() - started });
        await new Promise((resolve) => setTimeout(resolve, 1000 / 5));
    }
    map.remove();
    box.remove();
    return times;
}"""


def free_tcp_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def wait_until(what: str, timeout_s: float, check: Callable[[], Any]) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(0.2)
    raise SystemExit(f"bench_console: timed out after {timeout_s} s waiting for {what}")


@contextmanager
def serving(settings: Settings) -> Iterator[str]:
    port = free_tcp_port()
    server = uvicorn.Server(uvicorn.Config(create_app(settings), host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, name="uvicorn-bench", daemon=True)
    thread.start()
    try:
        wait_until("the service to start", 30, lambda: server.started)
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(20)


def summary(name: str, times: list[dict[str, float]]) -> str:
    handled = sorted(t["handled_ms"] for t in times)
    frame = sorted(t["frame_ms"] for t in times)

    def p95(values: list[float]) -> float:
        return values[min(len(values) - 1, int(0.95 * len(values)))]

    return (
        f"{name:<34} {len(times):>5}  refresh median {statistics.median(handled):5.2f} ms, p95 {p95(handled):5.2f}, "
        f"worst {handled[-1]:6.2f}  |  to the end of the frame median {statistics.median(frame):5.2f} ms, "
        f"p95 {p95(frame):5.2f}, worst {frame[-1]:6.2f}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--wall-s", type=float, default=20.0, help="wall seconds of live stream measured")
    args = parser.parse_args()
    if not CHROMIUM.exists():
        print(f"bench_console: skipped, {CHROMIUM} is missing (make browser installs it)")
        return 0
    from playwright.sync_api import sync_playwright  # noqa: PLC0415 - a test extra, only for this bench

    scenario = load_scenario(SCENARIO)
    expected = {start.uav_id for start in scenario.uavs} | {MOTHER_SYSTEM_ID}
    config = SimConfig(scenario, link_urls=("udpin:127.0.0.1:0",), speedup=SPEEDUP, mother_system_id=MOTHER_SYSTEM_ID)
    with tempfile.TemporaryDirectory() as scratch, SimulatorProcess(config) as simulator:
        settings = Settings(
            database_path=str(Path(scratch) / "bench.sqlite3"),
            mavlink_urls=f"udpout:127.0.0.1:{simulator.addresses()[0].port}",
            mother_system_id=MOTHER_SYSTEM_ID,
            position_rate_hz=SPEEDUP,
            planning_executor="thread",
            stream_telemetry_rate_hz=TELEMETRY_RATE_HZ,
            api_token=None,
        )
        with serving(settings) as base, httpx.Client(base_url=base, timeout=60) as api:
            wait_until(
                f"telemetry from all {len(expected)} vehicles",
                30,
                lambda: expected <= {v["system_id"] for v in api.get("/vehicles").json() if not v["stale"]},
            )
            record = api.post("/plans", json={"source": "live", "lead_time_s": 120, "name": "bench"}).json()
            upload = api.post(f"/plans/{record['id']}/upload", json={"start": True}, timeout=120).json()
            if upload["state"] != "done":
                raise SystemExit(f"bench_console: the upload ended {upload['state']}")
            with sync_playwright() as playwright:
                browser = playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={"width": 1500, "height": 950})
                errors: list[str] = []
                page.on("console", lambda message: errors.extend([message.text] if message.type == "error" else []))
                page.goto(base + "/")
                wait_until("the plan on the page", 20, lambda: page.evaluate("window.recoveryConsole?.shownPlanId()"))
                page.wait_for_timeout(2000)  # trails start, the first fit is done
                page.evaluate("window.recoveryConsole.clearRenderTimes()")
                count_before = page.evaluate("window.recoveryConsole.telemetryCount()")
                started = time.monotonic()
                page.wait_for_timeout(args.wall_s * 1000)
                elapsed_s = time.monotonic() - started
                live = page.evaluate("window.recoveryConsole.renderTimes()")
                execution = page.evaluate("window.recoveryConsole.executionTimes()")
                received = page.evaluate("window.recoveryConsole.telemetryCount()") - count_before
                vehicles = {entry["vehicles"] for entry in live}
                peer = page.evaluate(PEER_SCRIPT, max(len(live), 20))
                browser.close()
    print(
        f"console at {sorted(vehicles)} vehicles, plan of {record['plan']['recovered']} paths drawn, chromium "
        f"{chromium_version()}: {received / elapsed_s:.2f} snapshots per second received "
        f"(stream at {TELEMETRY_RATE_HZ:g} Hz), console errors: {len(errors)}"
    )
    print(summary("console, full refresh (live stream)", live))
    print(summary("peer: Leaflet alone, 31 markers", peer))
    handled = sorted(t["handled_ms"] for t in execution)
    print(
        f"{'execution table, 30 UAVs (1 Hz)':<34} {len(execution):>5}  update median "
        f"{statistics.median(handled):5.2f} ms, worst {handled[-1]:6.2f}"
    )
    return 0


def chromium_version() -> str:
    return subprocess.run([str(CHROMIUM), "--version"], capture_output=True, text=True, check=False).stdout.strip()


if __name__ == "__main__":
    sys.exit(main())
