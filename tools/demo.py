"""`make demo`: the whole loop on the simulator, over real MAVLink and the REST API.

1. starts the SITL simulator (sim's Python API, on a thread of this process) with
   examples/swarm10_maneuvering.json at a high speedup, speaking MAVLink on a free UDP port;
2. starts the service (`recovery serve`, uvicorn on 127.0.0.1 and a free port) as a subprocess;
3. waits for telemetry from every vehicle, asks for a live plan by REST, uploads it with start;
4. lets the swarm fly, then prints a per-UAV table and writes demo-out/: plan.json, the plots,
   execution.json (the service's view), sim-events.json (the simulator's own capture log) and
   report.json;
5. stops what it started (the service by its PID, the simulator by its handle).

Every wait is bounded; a failure says what did not happen. Exit code 0 when every UAV the plan recovers
was captured.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any, TypeVar

import httpx
from prometheus_client.parser import text_string_to_metric_families

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.config import SimConfig  # noqa: E402
from sim.recovery import RecoveryEvent  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.simulator import SimulatorProcess  # noqa: E402

SCENARIO = ROOT / "examples" / "swarm10_maneuvering.json"
MOTHER_SYSTEM_ID = 250
# The service asks each vehicle for positions at 25 Hz of wall time: one per simulated second at 25x,
# enough to measure miss distances from telemetry.
POSITION_RATE_HZ = 25
FLIGHT_MARGIN_S = 60.0  # simulated seconds flown after the last planned recovery


T = TypeVar("T")


class DemoError(RuntimeError):
    pass


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def wait_until(what: str, timeout_s: float, check: Callable[[], T | None], period_s: float = 0.25) -> T:
    """check() until it returns something truthy; DemoError naming `what` after timeout_s."""
    deadline = time.monotonic() + timeout_s
    last_error: Exception | None = None
    while time.monotonic() < deadline:
        try:
            value = check()
            if value:
                return value
        except (httpx.HTTPError, OSError) as error:
            last_error = error
        time.sleep(period_s)
    cause = f" ({last_error})" if last_error else ""
    raise DemoError(f"timed out after {timeout_s:.0f} s waiting for {what}{cause}")


def service_environment(out: FilePath, origin: dict[str, float], extra: dict[str, str] | None = None) -> dict[str, str]:
    """The service's environment: the caller's without any RECOVERY_* (a token, a signing passphrase or an
    origin set for another service must not change the demo), plus exactly what the demo needs."""
    env = {name: value for name, value in os.environ.items() if not name.startswith("RECOVERY_")}
    env.update(
        RECOVERY_DATABASE_PATH=str(out / "recovery.sqlite3"),
        RECOVERY_MOTHER_SYSTEM_ID=str(MOTHER_SYSTEM_ID),
        RECOVERY_POSITION_RATE_HZ=str(POSITION_RATE_HZ),
        RECOVERY_ORIGIN_LAT_DEG=str(origin["lat_deg"]),
        RECOVERY_ORIGIN_LON_DEG=str(origin["lon_deg"]),
        RECOVERY_ORIGIN_ALT_M=str(origin["alt_m"]),
        RECOVERY_TLOG_DIR=str(out / "tlogs"),  # every link's MAVLink frames, for mavlogdump.py or `recovery replay`
    )
    env.update(extra or {})
    return env


def start_service(
    sim_port: int, api_port: int, out: FilePath, origin: dict[str, float], extra_env: dict[str, str] | None = None
) -> subprocess.Popen[bytes]:
    # The child gets its own copy of the log's descriptor: ours is closed as soon as it has started.
    with (out / "service.log").open("w") as log:
        return subprocess.Popen(
            [
                sys.executable,
                "-m",
                "gcs.cli",
                "serve",
                "--mavlink",
                f"udpout:127.0.0.1:{sim_port}",
                "--host",
                "127.0.0.1",
                "--port",
                str(api_port),
            ],
            cwd=ROOT,
            env=service_environment(out, origin, extra_env),
            stdout=log,
            stderr=subprocess.STDOUT,
        )


def stop_service(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=5)


def check_ok(response: httpx.Response, what: str) -> dict[str, Any]:
    if response.status_code >= 400:
        raise DemoError(f"{what} failed with HTTP {response.status_code}: {response.text[:500]}")
    document: dict[str, Any] = response.json()
    return document


def fmt(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _simulator_view(
    event: RecoveryEvent | None, epoch_sim_s: float, planned_time_s: float | None
) -> dict[str, float | None]:
    """The simulator's own log of the capture, as a check on what the service measured from telemetry."""
    if event is None:
        return {"sim_capture_distance_m": None, "sim_time_error_s": None}
    error = None if planned_time_s is None else event.time_s - epoch_sim_s - planned_time_s
    return {"sim_capture_distance_m": event.miss_distance_m, "sim_time_error_s": error}


def run(args: argparse.Namespace) -> int:
    out = FilePath(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # A fresh database each run: the simulator's clock starts anew, and a kept one would mix two flights.
    for stale in [*out.glob("recovery.sqlite3*"), *out.glob("tlogs/*.tlog")]:  # tlogs/ too: this run's flight only
        stale.unlink()
    scenario = load_scenario(SCENARIO)
    start_utc_s = round(time.time())  # the simulator's SYSTEM_TIME at its time 0, to compare its log with the plan
    config = SimConfig(
        scenario,
        link_urls=("udpin:127.0.0.1:0",),
        speedup=args.speedup,
        mother_system_id=MOTHER_SYSTEM_ID,
        start_utc_s=start_utc_s,
        event_log_path=str(out / "sim-events.json"),
    )
    expected = {start.uav_id for start in scenario.uavs} | {MOTHER_SYSTEM_ID}
    started = time.monotonic()
    with SimulatorProcess(config) as simulator:
        sim_port = simulator.addresses()[0].port
        api_port = free_tcp_port()
        print(f"simulator: {len(expected) - 1} UAVs and the mother on udpin:127.0.0.1:{sim_port}, {args.speedup:g}x")
        service = start_service(sim_port, api_port, out, json.loads(SCENARIO.read_text())["origin"])
        try:
            base = f"http://127.0.0.1:{api_port}"
            with httpx.Client(base_url=base, timeout=30.0) as api:
                wait_until(
                    "the service to answer /health (see demo-out/service.log)",
                    60,
                    lambda: service.poll() is None and api.get("/health").status_code == 200,
                )
                print(f"service:   {base} (OpenAPI at {base}/docs), PID {service.pid}")
                print(f"console:   {base}/ (open it in a browser: live while the swarm flies)", flush=True)

                def all_fresh() -> bool:
                    vehicles = api.get("/vehicles").json()
                    fresh = {v["system_id"] for v in vehicles if not v["stale"] and v["vehicle_utc_s"]}
                    return expected <= fresh

                wait_until(f"telemetry from all {len(expected)} vehicles", 30, all_fresh)
                print(f"telemetry: all {len(expected)} vehicles heard (sim time {simulator.sim_time_s:.0f} s)")
                metrics_before = api.get("/metrics").text

                record = check_ok(
                    api.post(
                        "/plans",
                        json={
                            "source": "live",
                            "lead_time_s": args.lead_time_s,
                            "name": "demo: swarm10_maneuvering, live",
                        },
                    ),
                    "live plan",
                )
                plan = record["plan"]
                solver = plan["solver"]
                print(
                    f"plan {record['id']}: {plan['recovered']}/{plan['uav_count']} recovered, "
                    f"J = {plan['objective']:.4f}, completion {plan['completion_time_s']:.0f} s after the epoch, "
                    f"solver {solver['method']} ({solver['status']})"
                )
                upload = check_ok(
                    api.post(f"/plans/{record['id']}/upload", json={"start": True}, timeout=120), "upload"
                )
                failed = [v for v in upload["vehicles"] if not v["ok"]]
                late = [v["uav_id"] for v in upload["vehicles"] if v["late"]]
                print(
                    f"upload:    {upload['state']}, {len(upload['vehicles']) - len(failed)} of "
                    f"{len(upload['vehicles'])} missions verified and started" + (f"; late: {late}" if late else "")
                )
                for vehicle in failed:
                    print(f"  UAV {vehicle['uav_id']}: {vehicle['reason']}")

                planned = {u["id"] for u in plan["uavs"] if u["recovered"]}
                flight_s = plan["completion_time_s"] + FLIGHT_MARGIN_S

                def flown() -> dict[str, Any] | None:
                    execution = api.get(f"/plans/{record['id']}/execution").json()
                    now = execution["vehicle_time_s"] or 0.0
                    captured = {u["id"] for u in execution["uavs"] if u["captured"]}
                    return execution if (planned <= captured or now >= flight_s) else None

                wall_budget_s = flight_s / args.speedup * 2 + 60
                print(f"flying:    up to {flight_s:.0f} s of vehicle time (about {flight_s / args.speedup:.0f} s)...")
                execution = wait_until("the swarm to fly the plan", wall_budget_s, flown, period_s=1.0)
                metrics_after = api.get("/metrics").text
                (out / "metrics-before.prom").write_text(metrics_before)
                (out / "metrics-after.prom").write_text(metrics_after)
                print(metrics_line(metrics_before, metrics_after))

                (out / "plan.json").write_text(json.dumps(plan, indent=2) + "\n")
                (out / "plan-record.json").write_text(json.dumps(record, indent=2) + "\n")
                (out / "upload.json").write_text(json.dumps(upload, indent=2) + "\n")
                (out / "execution.json").write_text(json.dumps(execution, indent=2) + "\n")
                for name in ("paths", "timeline", "distance"):
                    png = api.get(f"/plans/{record['id']}/plot/{name}.png")
                    if png.status_code == 200:
                        (out / f"{name}.png").write_bytes(png.content)
        finally:
            stop_service(service)
        captures = {e.uav_id: e for e in simulator.events() if e.kind == "capture"}
    epoch_sim_s = record["epoch_utc_s"] - start_utc_s

    report_uavs = []
    for uav in execution["uavs"]:
        report_uavs.append(
            {
                "id": uav["id"],
                "planned_recovered": uav["planned_recovered"],
                "planned_time_s": uav["planned_time_s"],
                "captured": uav["captured"],
                "capture_time_s": uav["capture_time_s"],
                "error_at_planned_instant_m": uav["error_at_planned_instant_m"],
                "along_track_error_m": uav["along_track_error_m"],
                "cross_track_error_m": uav["cross_track_error_m"],
                "miss_distance_m": uav["miss_distance_m"],
                "lateral_offset_m": uav["lateral_offset_m"],
                "time_error_s": uav["time_error_s"],
                "status": uav["status"],
                **_simulator_view(captures.get(uav["id"]), epoch_sim_s, uav["planned_time_s"]),
            }
        )
    missed = [u["id"] for u in report_uavs if u["planned_recovered"] and not u["captured"]]
    report = {
        "plan_id": record["id"],
        "speedup": args.speedup,
        "lead_time_s": args.lead_time_s,
        "recovered_planned": len(planned),
        "captured": sum(u["captured"] for u in report_uavs),
        "simulator_captures": len(captures),
        "wall_time_s": round(time.monotonic() - started, 1),
        **_error_summary(report_uavs),
        "uavs": report_uavs,
    }
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")

    print()
    print("                                  at the planned instant (m)      service, at capture     simulator's log")
    print(
        f"{'UAV':>4} {'planned':>8} {'captured':>9} {'planned t (s)':>14} {'error':>7} {'along':>7} {'across':>7}"
        f" {'miss (m)':>9} {'time err (s)':>13} {'miss (m)':>9} {'time err (s)':>13}"
    )
    for uav in report_uavs:
        planned_text = "yes" if uav["planned_recovered"] else "no"
        captured_text = "yes" if uav["captured"] else "no"
        print(
            f"{uav['id']:>4} {planned_text:>8} {captured_text:>9} "
            f"{fmt(uav['planned_time_s']):>14} {fmt(uav['error_at_planned_instant_m']):>7}"
            f" {fmt(uav['along_track_error_m']):>7} {fmt(uav['cross_track_error_m']):>7}"
            f" {fmt(uav['miss_distance_m']):>9} {fmt(uav['time_error_s'], 2):>13}"
            f" {fmt(uav['sim_capture_distance_m']):>9} {fmt(uav['sim_time_error_s'], 2):>13}"
        )
    print(
        "(the error at the planned instant is the UAV, from telemetry, against its planned meeting point beside the "
        "mother, along and across her heading; captures happen when the mother, closing at 50 m/s, is within the "
        "100 m capture radius, about 2 s before that instant)"
    )
    if report["error_at_planned_instant_median_m"] is not None:
        print(
            f"error at the planned instant: median {report['error_at_planned_instant_median_m']:.1f} m, "
            f"worst {report['error_at_planned_instant_worst_m']:.1f} m"
        )
    print(
        f"\n{report['captured']}/{len(planned)} planned recoveries captured in {report['wall_time_s']:.0f} s; "
        f"wrote {out}/ (plan.json, report.json, plots, execution.json, sim-events.json, tlogs/)"
    )
    if missed:
        print(f"NOT captured: UAVs {missed}", file=sys.stderr)
        return 1
    return 0


def _error_summary(report_uavs: list[dict]) -> dict[str, float | None]:
    """Median and worst error at the planned instant over the UAVs that have one."""
    errors = [u["error_at_planned_instant_m"] for u in report_uavs if u["error_at_planned_instant_m"] is not None]
    return {
        "error_at_planned_instant_median_m": round(statistics.median(errors), 2) if errors else None,
        "error_at_planned_instant_worst_m": round(max(errors), 2) if errors else None,
    }


# GET /metrics before the plan and after the flight, read with prometheus_client's own parser: the counters move.
# Sample name -> what the demo calls it; labelled series are summed.
WATCHED = {
    "recovery_plans_total": "plans",
    "recovery_uploads_total": "uploads",
    "recovery_vehicle_uploads_total": "vehicle transfers",
    "recovery_vehicle_upload_retries_total": "retries",
    "recovery_captures_total": "captures",
    "recovery_misses_total": "misses",
    "recovery_link_messages_total": "link messages",
}


def metric_totals(text: str) -> dict[str, float]:
    """The WATCHED samples of a scrape, each summed over its labels (0 when absent)."""
    totals = dict.fromkeys(WATCHED, 0.0)
    for family in text_string_to_metric_families(text):
        for sample in family.samples:
            if sample.name in totals:
                totals[sample.name] += sample.value
    return totals


def metrics_line(before: str, after: str) -> str:
    """'metrics:   plans 0 -> 1, uploads 0 -> 1, ...' from two scrapes."""
    start, end = metric_totals(before), metric_totals(after)
    return "metrics:   " + ", ".join(f"{label} {start[name]:g} -> {end[name]:g}" for name, label in WATCHED.items())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speedup", type=float, default=25.0, help="simulated seconds per wall second")
    parser.add_argument(
        "--lead-time-s",
        type=float,
        default=120.0,
        help="vehicle seconds between the newest telemetry and the plan's epoch",
    )
    parser.add_argument("--out", default=str(ROOT / "demo-out"))
    parser.add_argument(
        "--faults",
        action="store_true",
        help="the closed loop: 25 UAVs with auto-replan, and faults injected in flight (tools/demo_faults.py)",
    )
    args = parser.parse_args()
    try:
        if args.faults:
            from demo_faults import run_faults  # noqa: PLC0415 - the faults demo only when asked

            return run_faults(args)
        return run(args)
    except DemoError as error:
        print(f"demo failed: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
