"""`make demo-faults`: the closed loop on the simulator, with auto-replan on and faults injected in flight.

examples/swarm20_maneuvering.json, flown at 10x, with the simulator's fault events (sim.faults):
- the first capture of UAV 1 fails (capture_failed);
- UAV 2 is switched to LOITER for 120 s (uav_loiter);
- 5 UAVs join mid-flight (uav_join);
- the mother gets a new leg on her route (mother_reroute).

The service runs with RECOVERY_AUTO_REPLAN=true. For each injected fault the report gives when the simulator
injected it, when the service's event stream first said so (detected), when the replan that followed was made,
the wall seconds between the two, which UAVs were re-uploaded and the plan. Then, per UAV, whether the last plan
in force recovers it and whether it was captured. Written to demo-out/faults/report.json and printed.
"""

from __future__ import annotations

import argparse
import bisect
import json
import time
from pathlib import Path as FilePath
from typing import Any

import httpx
from demo import (
    MOTHER_SYSTEM_ID,
    ROOT,
    check_ok,
    fmt,
    free_tcp_port,
    recoverable_by_plans_in_force,
    start_service,
    stop_service,
    wait_until,
)

from sim.config import SimConfig
from sim.scenario import parse_scenario
from sim.simulator import SimulatorProcess

SCENARIO = ROOT / "examples" / "swarm20_maneuvering.json"
SPEEDUP = 10.0
LEAD_TIME_S = 150.0
FAILED_CAPTURE_UAV = 12  # the first the plan recovers
LOITER_UAV = 2
LOITER_AT_S, LOITER_FOR_S = 400.0, 120.0
JOIN_AT_S = 500.0
JOINING_IDS = (21, 22, 23, 24, 25)
REROUTE_AT_S = 900.0
FLIGHT_LIMIT_S = 3000.0  # simulated seconds: the flight ends here whatever is left
SERVICE_SETTINGS = {
    "RECOVERY_AUTO_REPLAN": "true",
    # 12 s of wall time at 10x to plan and upload a replan before its epoch.
    "RECOVERY_AUTO_REPLAN_LEAD_TIME_S": "120",
    "RECOVERY_AUTO_REPLAN_MIN_INTERVAL_S": "0.5",
    # A failed capture is a miss 3 s after its planned time (captures come 2 s early), not the default 15 s.
    "RECOVERY_MONITOR_MISSED_AFTER_S": "3",
    "RECOVERY_POSITION_RATE_HZ": str(SPEEDUP),
}
# Which service event detects each injected fault, and for which vehicle.
_DETECTED_BY = {
    "uav_loiter": ("deviation", "uav_id"),
    "capture_failed": ("miss", "uav_id"),
    "uav_join": ("vehicle_seen", "system_id"),
    "mother_reroute": ("mother_route_change", "system_id"),
}


def faulty_scenario() -> dict[str, Any]:
    document: dict[str, Any] = json.loads(SCENARIO.read_text())
    joining = [
        {**{k: v for k, v in uav.items() if k != "system_id"}, "id": new_id, "east_m": uav["east_m"] + 4000.0}
        for new_id, uav in zip(JOINING_IDS, document["uavs"][2:7], strict=True)
    ]
    document["events"] = [
        {"kind": "capture_failed", "at_s": 0.0, "uav_id": FAILED_CAPTURE_UAV},
        {"kind": "uav_loiter", "at_s": LOITER_AT_S, "uav_id": LOITER_UAV, "duration_s": LOITER_FOR_S},
        {"kind": "uav_join", "at_s": JOIN_AT_S, "uavs": joining},
        {
            "kind": "mother_reroute",
            "at_s": REROUTE_AT_S,
            # A 15 km straight leg where she was turning, then the rest of her route as it was (she is 55 km
            # into her first 141.4 km arc at 900 s): her meeting points all move, and the swarm can still meet her.
            "segments": [
                {"kind": "line", "length_m": 15000.0},
                {"kind": "arc", "length_m": 86371.7, "radius_m": 30000.0, "turn": "left"},
                {"kind": "line", "length_m": 60000.0},
                {"kind": "arc", "length_m": 141371.669412, "radius_m": 30000.0, "turn": "right"},
                {"kind": "line", "length_m": 100000.0},
            ],
        },
    ]
    return document


class SimClock:
    """Ground (wall UTC) time -> simulated time, from pairs sampled as the demo runs."""

    def __init__(self) -> None:
        self._ground: list[float] = []
        self._sim: list[float] = []

    def sample(self, sim_time_s: float) -> None:
        self._ground.append(time.time())
        self._sim.append(sim_time_s)

    def sim_at(self, ground_utc_s: float) -> float:
        index = min(max(bisect.bisect_left(self._ground, ground_utc_s), 1), len(self._ground) - 1)
        g0, g1, s0, s1 = self._ground[index - 1], self._ground[index], self._sim[index - 1], self._sim[index]
        return s0 + (s1 - s0) * (ground_utc_s - g0) / (g1 - g0) if g1 > g0 else s1


def _service_events(api: httpx.Client) -> list[dict[str, Any]]:
    text = api.get("/events", params={"follow": "false"}).text
    return [json.loads(line[len("data: ") :]) for line in text.splitlines() if line.startswith("data: ")]


def _fault_rows(injected: list[Any], events: list[dict[str, Any]], clock: SimClock) -> list[dict[str, Any]]:
    """Per injected fault: when the service's events detected it, the replan that followed, what it uploaded."""
    rows = []
    for fault in injected:
        kind = fault.kind
        detector, key = _DETECTED_BY[kind]
        detected = next(
            (
                e
                for e in events
                if e["kind"] == detector
                and clock.sim_at(e["utc_s"]) >= fault.time_s - 1.0
                and (kind == "mother_reroute" or e["data"].get(key) == fault.uav_id)
            ),
            None,
        )
        replan = None
        if detected is not None:
            # The replan made for it: the first after the detection whose reason names the UAV (any, for the
            # mother). A UAV held in LOITER is replanned once back in AUTO, on the event that says so.
            name = "mother route" if kind == "mother_reroute" else f"UAV {fault.uav_id} "
            replan = next(
                (
                    e
                    for e in events
                    if e["kind"] == "replan"
                    and e["id"] > detected["id"]
                    and "outcome" not in e["data"]
                    and name in (e["data"].get("reason") or "")
                ),
                None,
            )
        trigger = None if replan is None else _trigger_of(replan, events)
        upload = None
        if replan is not None:
            upload = next(
                (e for e in events if e["kind"] == "upload" and e["data"]["plan_id"] == replan["data"]["plan_id"]),
                None,
            )
        rows.append(
            {
                "kind": kind,
                "uav_id": fault.uav_id,
                "injected_at_s": round(fault.time_s, 1),
                "detected_at_s": None if detected is None else round(clock.sim_at(detected["utc_s"]), 1),
                "replanned_at_s": None if replan is None else round(clock.sim_at(replan["utc_s"]), 1),
                # Wall seconds from the event that triggered the replan to the replan made.
                "replan_latency_s": (
                    None if trigger is None or replan is None else round(replan["utc_s"] - trigger["utc_s"], 2)
                ),
                "uploaded_uavs": [] if upload is None else upload["data"]["uploaded_uavs"],
                "plan_id": None if replan is None else replan["data"]["plan_id"],
            }
        )
    return rows


def _trigger_of(replan: dict[str, Any], events: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The last event the replan's reason names ("(event N)")."""
    ids = [int(part.split(")")[0]) for part in (replan["data"].get("reason") or "").split("(event ")[1:]]
    by_id = {e["id"]: e for e in events}
    named = [by_id[i] for i in ids if i in by_id]
    return max(named, key=lambda e: e["id"]) if named else None


def run_faults(args: argparse.Namespace) -> int:
    out = FilePath(args.out) / "faults"
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob("recovery.sqlite3*"):
        stale.unlink()
    document = faulty_scenario()
    scenario = parse_scenario(document)
    start_utc_s = round(time.time())
    config = SimConfig(
        scenario,
        link_urls=("udpin:127.0.0.1:0",),
        speedup=SPEEDUP,
        mother_system_id=MOTHER_SYSTEM_ID,
        start_utc_s=start_utc_s,
        event_log_path=str(out / "sim-events.json"),
    )
    expected = {start.uav_id for start in scenario.uavs} | {MOTHER_SYSTEM_ID}
    clock = SimClock()
    started = time.monotonic()
    with SimulatorProcess(config) as simulator:
        sim_port = simulator.addresses()[0].port
        api_port = free_tcp_port()
        print(f"simulator: {len(scenario.uavs)} UAVs, 5 more joining, faults injected; {SPEEDUP:g}x")
        service = start_service(sim_port, api_port, out, document["origin"], SERVICE_SETTINGS)
        try:
            with httpx.Client(base_url=f"http://127.0.0.1:{api_port}", timeout=60.0) as api:
                wait_until("the service to answer /health", 60, lambda: api.get("/health").status_code == 200)

                def all_fresh() -> bool:
                    clock.sample(simulator.sim_time_s)
                    fresh = {
                        v["system_id"] for v in api.get("/vehicles").json() if not v["stale"] and v["vehicle_utc_s"]
                    }
                    return expected <= fresh

                wait_until(f"telemetry from all {len(expected)} vehicles", 60, all_fresh)
                record = check_ok(
                    api.post("/plans", json={"source": "live", "lead_time_s": LEAD_TIME_S, "auto_replan": True}),
                    "live plan",
                )
                first_id = record["id"]
                print(f"plan {first_id}: {record['plan']['recovered']}/{record['plan']['uav_count']} recovered")
                check_ok(api.post(f"/plans/{first_id}/upload", json={"start": True}, timeout=120), "upload")

                def flown() -> bool:
                    clock.sample(simulator.sim_time_s)
                    return simulator.sim_time_s >= FLIGHT_LIMIT_S or _all_recoverable_captured(api, simulator)

                print(f"flying:    up to {FLIGHT_LIMIT_S:.0f} s of vehicle time, with faults...")
                wait_until("the flight", FLIGHT_LIMIT_S / SPEEDUP * 2 + 120, flown, period_s=1.0)
                events = _service_events(api)
                lineage = _lineage(api)
                errors = _errors_at_planned_instant(api, lineage)
        finally:
            stop_service(service)
        sim_log = simulator.events()
    injected = [e for e in sim_log if e.kind in _DETECTED_BY]
    captured = {e.uav_id for e in sim_log if e.kind == "capture"}
    recoverable = recoverable_by_plans_in_force(lineage)
    faults = _fault_rows(injected, events, clock)
    uavs = [
        {
            "id": uid,
            "recoverable": uid in recoverable,
            "captured": uid in captured,
            "error_at_planned_instant_m": errors.get(uid),
        }
        for uid in sorted({start.uav_id for start in scenario.uavs} | set(JOINING_IDS))
    ]
    report = {
        "events": faults,
        "uavs": uavs,
        "recoverable": len(recoverable),
        "captured": len(recoverable & captured),
        "plans": [r["id"] for r in lineage],
        "wall_time_s": round(time.monotonic() - started, 1),
    }
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    (out / "service-events.json").write_text(json.dumps(events, indent=2) + "\n")
    print()
    print(f"{'fault':>15} {'UAV':>4} {'injected':>9} {'detected':>9} {'replanned':>10} {'latency (s)':>12}  uploaded")
    for row in faults:
        print(
            f"{row['kind']:>15} {row['uav_id'] or '-':>4} {fmt(row['injected_at_s']):>9} {fmt(row['detected_at_s']):>9}"
            f" {fmt(row['replanned_at_s']):>10} {fmt(row['replan_latency_s'], 2):>12}  {row['uploaded_uavs']}"
        )
    print(
        f"\n{report['captured']}/{report['recoverable']} recoverable UAVs captured (by the last plan in force), "
        f"{len(lineage)} plans; wrote {out}/report.json"
    )
    captured_count, recoverable_count = len(recoverable & captured), len(recoverable)
    return 0 if captured_count >= 0.95 * recoverable_count else 1


def _lineage(api: httpx.Client) -> list[dict[str, Any]]:
    """The plans in force, newest first: the last plan and the plans it replaced."""
    summaries = api.get("/plans").json()
    if not summaries:
        return []
    newest = max(summaries, key=lambda s: s["created_utc_s"])
    records = [api.get(f"/plans/{newest['id']}").json()]
    while records[-1].get("replaces") and len(records) < 50:
        records.append(api.get(f"/plans/{records[-1]['replaces']}").json())
    return records


def _errors_at_planned_instant(api: httpx.Client, lineage: list[dict[str, Any]]) -> dict[int, float | None]:
    """Each UAV's error at its planned instant, by the newest plan that holds it."""
    errors: dict[int, float | None] = {}
    for record in lineage:
        for uav in api.get(f"/plans/{record['id']}/execution").json()["uavs"]:
            if uav["id"] not in errors:
                value = uav["error_at_planned_instant_m"]
                errors[uav["id"]] = None if value is None else round(value, 1)
    return errors


def _all_recoverable_captured(api: httpx.Client, simulator: SimulatorProcess) -> bool:
    captured = {e.uav_id for e in simulator.events() if e.kind == "capture"}
    lineage = _lineage(api)
    recoverable = recoverable_by_plans_in_force(lineage)
    return bool(recoverable) and recoverable <= captured and simulator.sim_time_s > REROUTE_AT_S + 60.0
