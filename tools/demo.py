"""`make demo`: the whole loop on the simulator, over real MAVLink and the REST API.

1. starts the SITL simulator (sim's Python API, on a thread of this process) with
   examples/swarm10_maneuvering.json (or --scenario) at a high speedup, speaking MAVLink on a free UDP port;
2. starts the service (`recovery serve`, uvicorn on 127.0.0.1 and a free port) as a subprocess;
3. waits for telemetry from every vehicle, asks for a live plan by REST, uploads it with start;
4. lets the swarm fly, then prints a per-UAV table and writes demo-out/: plan.json, the plots,
   execution.json (the service's view), sim-events.json (the simulator's own capture log) and
   report.json;
5. stops what it started (the service by its PID, the simulator by its handle).

`--dynamics jsbsim` flies it on JSBSim (sim.jsbsim_dynamics) at JSBSIM_SPEEDUP, `--wind-m-s W --wind-from-deg D`
in a steady wind (sim.wind; the planner plans in calm air, as always), `--auto-replan` with the service's closed
loop on (RECOVERY_AUTO_REPLAN: deviations and misses replanned), and `--fidelity` (tools/fidelity.py) flies the
demo kinematic and on JSBSim, calm and in 10 m/s of wind, side by side in demo-out/fidelity.json.

A scenario with `mothers` (`make demo-mothers`: examples/two_mothers_60.json, written to
demo-out/two_mothers_60/) flies every mother: the service is told them all (RECOVERY_MOTHER_SYSTEM_IDS), the
live plan is made across them, and the table says, per UAV, the mother the plan gives it and the one that
captured it (the simulator's capture log), then a line per mother.

Every wait is bounded; a failure says what did not happen. Exit code 0 when every UAV the plan recovers
was captured (with several mothers: by the mother the plan gives it).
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
from dataclasses import dataclass, replace
from pathlib import Path as FilePath
from typing import Any, TypeVar

import httpx
from prometheus_client.parser import text_string_to_metric_families

ROOT = FilePath(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.config import DEFAULT_MOTHER_SYSTEM_ID, DEFAULT_TURN_RADIUS_FRACTION, SimConfig  # noqa: E402
from sim.dynamics import DYNAMICS_JSBSIM, DYNAMICS_KINEMATIC, DYNAMICS_MODELS  # noqa: E402
from sim.errors import ScenarioError  # noqa: E402
from sim.recovery import RecoveryEvent  # noqa: E402
from sim.scenario import SimScenario, check_wind, load_scenario  # noqa: E402
from sim.simulator import SimulatorProcess  # noqa: E402
from sim.wind import WindField  # noqa: E402

SCENARIO = ROOT / "examples" / "swarm10_maneuvering.json"
MOTHER_SYSTEM_ID = 250
# The service asks each vehicle for positions at 25 Hz of wall time: one per simulated second at 25x,
# enough to measure miss distances from telemetry.
POSITION_RATE_HZ = 25
FLIGHT_MARGIN_S = 60.0  # simulated seconds flown after the last planned recovery
# Several mothers (examples/two_mothers_60.json: 60 UAVs, recoveries until about 3200 s after the epoch): 40x flies
# it in under 2 minutes of wall time. One position a simulated second, as above, would be 2500 messages a second
# from 62 vehicles for the service, with the simulator on the same two cores: one every second simulated second
# (20 Hz of wall time) halves that and still measures the error at the planned instant to about a metre.
MOTHERS_SPEEDUP = 40.0
MOTHERS_POSITIONS_PER_SIM_S = 0.5
# 7.5 s of wall time at MOTHERS_SPEEDUP for the mothers' route downloads, the plan and 60 uploads.
MOTHERS_LEAD_TIME_S = 300.0
# JSBSim (120 Hz per aircraft) runs the demo's 11 aircraft at about 20x flat out on this machine with nothing else
# (bench/bench_sim.py: 8x for 31); with the service on the same two cores, 8x is held with room to spare.
JSBSIM_SPEEDUP = 10.0
# The closed loop (--auto-replan), as tools/demo_faults.py runs it: a replan's lead time is 4.8 s of wall time at
# 25x (15 s at 8x) to plan and upload, and a failed capture is a miss 3 s after its planned time (captures come
# about 2 s early), not the default 15 s. It flies on for up to this long after the first plan's last recovery.
AUTO_REPLAN_SETTINGS = {
    "RECOVERY_AUTO_REPLAN": "true",
    "RECOVERY_AUTO_REPLAN_LEAD_TIME_S": "120",
    "RECOVERY_AUTO_REPLAN_MIN_INTERVAL_S": "0.5",
    "RECOVERY_MONITOR_MISSED_AFTER_S": "3",
}
AUTO_REPLAN_EXTRA_FLIGHT_S = 900.0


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


@dataclass(frozen=True)
class DemoSettings:
    """What the demo flies, and how fast: the defaults of one scenario, with the command line's overrides."""

    scenario_path: FilePath
    mother_ids: tuple[int, ...]  # every mother's system id, the first the service's RECOVERY_MOTHER_SYSTEM_ID
    several_mothers: bool  # the scenario lists `mothers`
    speedup: float
    lead_time_s: float
    out: FilePath
    dynamics: str = DYNAMICS_KINEMATIC
    wind: WindField = WindField()
    auto_replan: bool = False  # the service's closed loop (AUTO_REPLAN_SETTINGS)
    # The UAVs hold their planned speed over the ground (the missions' speed_type), and the mothers theirs
    # (wind.mother_speed_type) unless mothers_hold_airspeed.
    ground_speed: bool = False
    mothers_hold_airspeed: bool = False
    turn_radius_fraction: float = DEFAULT_TURN_RADIUS_FRACTION  # the vehicles' own radius, of the planned one
    # Ask for the plan once the simulator has flown this long (None: as soon as every vehicle is heard), so that
    # runs that differ only in their dynamics plan from the same states (tools/fidelity.py).
    plan_at_sim_s: float | None = None

    @property
    def upload_options(self) -> dict[str, str]:
        """What the upload asks beyond start (the service's auto-replan reuses it)."""
        return {"speed_type": "ground_speed"} if self.ground_speed else {}

    @property
    def service_env(self) -> dict[str, str]:
        """What the service needs beyond service_environment's defaults: nothing with one mother and no closed
        loop."""
        env = dict(AUTO_REPLAN_SETTINGS) if self.auto_replan else {}
        if not self.several_mothers:
            return env
        return {
            **env,
            "RECOVERY_MOTHER_SYSTEM_ID": str(self.mother_ids[0]),
            "RECOVERY_MOTHER_SYSTEM_IDS": ",".join(map(str, self.mother_ids)),
            "RECOVERY_POSITION_RATE_HZ": f"{self.speedup * MOTHERS_POSITIONS_PER_SIM_S:g}",
        }


def demo_settings(args: argparse.Namespace, scenario: SimScenario) -> DemoSettings:
    """The defaults for the scenario (one mother: 25x, 120 s of lead, demo-out/; several: MOTHERS_SPEEDUP,
    MOTHERS_LEAD_TIME_S, demo-out/<scenario name>/; on JSBSim: JSBSIM_SPEEDUP) with what the command line gives."""
    path = FilePath(args.scenario)
    several = scenario.mothers_listed
    if several:
        mother_ids = tuple(mother.system_id for mother in scenario.mothers if mother.system_id is not None)
    else:
        mother_ids = (MOTHER_SYSTEM_ID,)
    default_out = ROOT / "demo-out" if path.resolve() == SCENARIO else ROOT / "demo-out" / path.stem
    default_speedup = MOTHERS_SPEEDUP if several else 25.0
    if args.dynamics == DYNAMICS_JSBSIM:
        default_speedup = JSBSIM_SPEEDUP
    return DemoSettings(
        scenario_path=path,
        mother_ids=mother_ids,
        several_mothers=several,
        speedup=args.speedup if args.speedup is not None else default_speedup,
        lead_time_s=args.lead_time_s if args.lead_time_s is not None else (MOTHERS_LEAD_TIME_S if several else 120.0),
        out=FilePath(args.out) if args.out else default_out,
        dynamics=args.dynamics,
        wind=wind_of(args),
        auto_replan=args.auto_replan,
        ground_speed=args.ground_speed,
        mothers_hold_airspeed=args.mothers_hold_airspeed,
        turn_radius_fraction=(
            args.turn_radius_fraction if args.turn_radius_fraction is not None else DEFAULT_TURN_RADIUS_FRACTION
        ),
        plan_at_sim_s=args.plan_at_sim_s,
    )


def wind_of(args: argparse.Namespace) -> WindField:
    """The steady wind the command line gives (calm without --wind-m-s)."""
    if args.wind_m_s is None:
        if args.wind_from_deg is not None:
            raise DemoError("--wind-from-deg needs --wind-m-s")
        return WindField()
    try:
        return WindField(args.wind_m_s, (args.wind_from_deg or 0.0) % 360.0)
    except ValueError as error:
        raise DemoError(str(error)) from error


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    demo = demo_settings(args, scenario)
    if not demo.wind.is_calm:
        scenario = replace(scenario, wind=demo.wind)
        try:
            check_wind(scenario)
        except ScenarioError as error:
            raise DemoError(str(error)) from error
    if demo.ground_speed and not demo.mothers_hold_airspeed:
        scenario = replace(scenario, mother_speed_type="ground_speed")
    out = demo.out
    out.mkdir(parents=True, exist_ok=True)
    # A fresh database each run: the simulator's clock starts anew, and a kept one would mix two flights.
    for stale in [*out.glob("recovery.sqlite3*"), *out.glob("tlogs/*.tlog")]:  # tlogs/ too: this run's flight only
        stale.unlink()
    start_utc_s = round(time.time())  # the simulator's SYSTEM_TIME at its time 0, to compare its log with the plan
    config = SimConfig(
        scenario,
        link_urls=("udpin:127.0.0.1:0",),
        speedup=demo.speedup,
        # Several mothers fly as their own system ids: SimConfig's is the single `mother` block's.
        mother_system_id=DEFAULT_MOTHER_SYSTEM_ID if demo.several_mothers else MOTHER_SYSTEM_ID,
        start_utc_s=start_utc_s,
        event_log_path=str(out / "sim-events.json"),
        dynamics=demo.dynamics,
        turn_radius_fraction=demo.turn_radius_fraction,
    )
    expected = {start.uav_id for start in scenario.uavs} | set(demo.mother_ids)
    started = time.monotonic()
    # The simulator binds its link now and flies from start(), once the service answers: the swarm must not fly
    # on while the service starts (seconds of wall time on a loaded machine, minutes of simulated time at 40x,
    # enough for a UAV to lose its last window).
    simulator = SimulatorProcess(config)
    try:
        sim_port = simulator.addresses()[0].port
        api_port = free_tcp_port()
        flying = (
            f"{len(demo.mother_ids)} mothers ({', '.join(map(str, demo.mother_ids))})"
            if demo.several_mothers
            else "the mother"
        )
        print(
            f"simulator: {len(scenario.uavs)} UAVs and {flying} on udpin:127.0.0.1:{sim_port}, {demo.speedup:g}x, "
            f"{demo.dynamics} dynamics, wind {demo.wind.describe()}"
            + (", ground speeds held" if demo.ground_speed else "")
            + (" (mothers: airspeed)" if demo.ground_speed and demo.mothers_hold_airspeed else "")
            + (", auto-replan" if demo.auto_replan else "")
        )
        origin = json.loads(demo.scenario_path.read_text())["origin"]
        service = start_service(sim_port, api_port, out, origin, demo.service_env)
        try:
            base = f"http://127.0.0.1:{api_port}"
            with httpx.Client(base_url=base, timeout=30.0) as api:
                wait_until(
                    f"the service to answer /health (see {out / 'service.log'})",
                    60,
                    lambda: service.poll() is None and api.get("/health").status_code == 200,
                )
                simulator.start()
                print(f"service:   {base} (OpenAPI at {base}/docs), PID {service.pid}")
                print(f"console:   {base}/ (open it in a browser: live while the swarm flies)", flush=True)

                def all_fresh() -> bool:
                    vehicles = api.get("/vehicles").json()
                    fresh = {v["system_id"] for v in vehicles if not v["stale"] and v["vehicle_utc_s"]}
                    return expected <= fresh

                wait_until(f"telemetry from all {len(expected)} vehicles", 30, all_fresh)
                print(f"telemetry: all {len(expected)} vehicles heard (sim time {simulator.sim_time_s:.0f} s)")
                plan_at_s = demo.plan_at_sim_s
                if plan_at_s is not None:
                    wait_until(
                        f"sim time {plan_at_s:g} s",
                        60 + plan_at_s / demo.speedup,
                        lambda: simulator.sim_time_s >= plan_at_s,
                    )
                metrics_before = api.get("/metrics").text

                record = check_ok(
                    api.post(
                        "/plans",
                        json={
                            "source": "live",
                            "lead_time_s": demo.lead_time_s,
                            "name": f"demo: {demo.scenario_path.stem}, live",
                            **({"auto_replan": True} if demo.auto_replan else {}),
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
                for mother in plan.get("mothers") or []:
                    print(
                        f"  mother {mother['system_id']}: {mother['recovered']} UAVs, "
                        f"completion {mother['completion_time_s']:.0f} s"
                    )
                upload = check_ok(
                    api.post(f"/plans/{record['id']}/upload", json={"start": True, **demo.upload_options}, timeout=120),
                    "upload",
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
                if demo.auto_replan:
                    flight_s += AUTO_REPLAN_EXTRA_FLIGHT_S

                def flown() -> dict[str, Any] | None:
                    execution = check_ok(api.get(f"/plans/{record['id']}/execution"), "the execution report")
                    now = execution["vehicle_time_s"] or 0.0
                    if demo.auto_replan:
                        # Replans move recoveries, and a UAV a replan gave up on may be planned again: done when
                        # the simulator's log has every UAV of the first plan, or at the flight's end.
                        done = planned <= {e.uav_id for e in simulator.events() if e.kind == "capture"}
                    else:
                        done = planned <= {u["id"] for u in execution["uavs"] if u["captured"]}
                    return execution if (done or now >= flight_s) else None

                wall_budget_s = flight_s / demo.speedup * 2 + 60
                print(f"flying:    up to {flight_s:.0f} s of vehicle time (about {flight_s / demo.speedup:.0f} s)...")
                execution = wait_until("the swarm to fly the plan", wall_budget_s, flown, period_s=1.0)
                lineage = plans_in_force(api) if demo.auto_replan else [record]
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
    finally:
        simulator.stop()
    epoch_sim_s = record["epoch_utc_s"] - start_utc_s

    report_uavs = []
    for uav in execution["uavs"]:
        capture = captures.get(uav["id"])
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
                **_simulator_view(capture, epoch_sim_s, uav["planned_time_s"]),
                **(
                    {
                        "planned_mother_system_id": uav["mother_system_id"] if uav["planned_recovered"] else None,
                        "captured_by_mother_system_id": capture.mother_id if capture else None,
                    }
                    if demo.several_mothers
                    else {}
                ),
            }
        )
    if demo.several_mothers:
        # The simulator's capture log says which mother caught each UAV: it must be the one the plan gives it.
        missed = [
            u["id"]
            for u in report_uavs
            if u["planned_recovered"] and u["captured_by_mother_system_id"] != u["planned_mother_system_id"]
        ]
    else:
        missed = [u["id"] for u in report_uavs if u["planned_recovered"] and not u["captured"]]
    report = {
        "plan_id": record["id"],
        "scenario": str(demo.scenario_path),
        "speedup": demo.speedup,
        "lead_time_s": demo.lead_time_s,
        "recovered_planned": len(planned),
        "captured": sum(u["captured"] for u in report_uavs),
        "simulator_captures": len(captures),
        "wall_time_s": round(time.monotonic() - started, 1),
        "dynamics": demo.dynamics,
        "wind": {"speed_m_s": demo.wind.speed_m_s, "from_deg": demo.wind.from_deg},
        "speed_type": "ground_speed" if demo.ground_speed else "airspeed",
        "mother_speed_type": scenario.mother_speed_type,
        **_error_summary(report_uavs),
        **_timing_summary(report_uavs),
        **({"closed_loop": _closed_loop_summary(lineage, captures)} if demo.auto_replan else {}),
        **({"mothers": _mother_summaries(report_uavs, demo.mother_ids)} if demo.several_mothers else {}),
        "uavs": report_uavs,
    }
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")

    print()
    if demo.several_mothers:
        print_mothers_table(report)
    else:
        print_table(report)
    if report["error_at_planned_instant_median_m"] is not None:
        print(
            f"error at the planned instant: median {report['error_at_planned_instant_median_m']:.1f} m, "
            f"worst {report['error_at_planned_instant_worst_m']:.1f} m"
        )
    if demo.several_mothers:
        by_planned = sum(m["captured"] for m in report["mothers"])
        print(
            f"\n{by_planned}/{len(planned)} planned recoveries captured by the mother the plan gives them (the "
            f"simulator's log), {report['captured']} of them heard by the service, in {report['wall_time_s']:.0f} s; "
            f"wrote {out}/ (plan.json, report.json, plots, execution.json, sim-events.json, tlogs/)"
        )
        unheard = [
            u["id"] for u in report["uavs"] if u["captured_by_mother_system_id"] is not None and not u["captured"]
        ]
        if unheard:
            # The capture report is one STATUSTEXT: a datagram lost on the link (see the metrics line's "lost") is
            # a capture the service never hears of, and judges missed.
            print(f"the service did not hear the capture report of UAVs {unheard} (see {out / 'execution.json'})")
    else:
        print(
            f"\n{report['captured']}/{len(planned)} planned recoveries captured in {report['wall_time_s']:.0f} s; "
            f"wrote {out}/ (plan.json, report.json, plots, execution.json, sim-events.json, tlogs/)"
        )
    if demo.auto_replan:
        loop = report["closed_loop"]
        print(
            f"closed loop: {loop['captured']}/{loop['recoverable']} of the first plan's recoveries captured "
            f"({loop['capture_rate']:.0%}), {len(loop['plans'])} plans; the plans in force at the end recover "
            f"{loop['recoverable_by_last_plans']} (captured {loop['captured_of_last_plans']}), gave up on UAVs "
            f"{loop['given_up']}"
        )
        # The closed loop's target (issue 15): >= 90 % of the recoverable UAVs captured.
        return 0 if loop["capture_rate"] >= CLOSED_LOOP_TARGET_RATE else 1
    if missed:
        print(
            f"NOT captured{' by the mother the plan gives them' if demo.several_mothers else ''}: UAVs {missed}",
            file=sys.stderr,
        )
        return 1
    return 0


_ERROR_NOTE = (
    "(the error at the planned instant is the UAV, from telemetry, against its planned meeting point beside the "
    "mother, along and across her heading; captures happen when the mother, closing at 50 m/s, is within the "
    "100 m capture radius, about 2 s before that instant)"
)


def print_table(report: dict[str, Any]) -> None:
    """One mother: the per-UAV table."""
    print("                                  at the planned instant (m)      service, at capture     simulator's log")
    print(
        f"{'UAV':>4} {'planned':>8} {'captured':>9} {'planned t (s)':>14} {'error':>7} {'along':>7} {'across':>7}"
        f" {'miss (m)':>9} {'time err (s)':>13} {'miss (m)':>9} {'time err (s)':>13}"
    )
    for uav in report["uavs"]:
        planned_text = "yes" if uav["planned_recovered"] else "no"
        captured_text = "yes" if uav["captured"] else "no"
        print(
            f"{uav['id']:>4} {planned_text:>8} {captured_text:>9} "
            f"{fmt(uav['planned_time_s']):>14} {fmt(uav['error_at_planned_instant_m']):>7}"
            f" {fmt(uav['along_track_error_m']):>7} {fmt(uav['cross_track_error_m']):>7}"
            f" {fmt(uav['miss_distance_m']):>9} {fmt(uav['time_error_s'], 2):>13}"
            f" {fmt(uav['sim_capture_distance_m']):>9} {fmt(uav['sim_time_error_s'], 2):>13}"
        )
    print(_ERROR_NOTE)


def print_mothers_table(report: dict[str, Any]) -> None:
    """Several mothers: the per-UAV table with the mother the plan gives each UAV and the one that captured it
    (the simulator's log), then a line per mother."""
    print(
        "                                         at the planned instant (m)      service, at capture     "
        "simulator's log"
    )
    print(
        f"{'UAV':>4} {'planned':>8} {'captured by':>12} {'planned t (s)':>14} {'error':>7} {'along':>7}"
        f" {'across':>7} {'miss (m)':>9} {'time err (s)':>13} {'miss (m)':>9} {'time err (s)':>13}"
    )
    for uav in report["uavs"]:
        planned_text = str(uav["planned_mother_system_id"]) if uav["planned_recovered"] else "no"
        by = uav["captured_by_mother_system_id"]
        captured_text = "no" if by is None else str(by)
        if by is not None and uav["planned_recovered"] and by != uav["planned_mother_system_id"]:
            captured_text += " (!)"
        print(
            f"{uav['id']:>4} {planned_text:>8} {captured_text:>12} "
            f"{fmt(uav['planned_time_s']):>14} {fmt(uav['error_at_planned_instant_m']):>7}"
            f" {fmt(uav['along_track_error_m']):>7} {fmt(uav['cross_track_error_m']):>7}"
            f" {fmt(uav['miss_distance_m']):>9} {fmt(uav['time_error_s'], 2):>13}"
            f" {fmt(uav['sim_capture_distance_m']):>9} {fmt(uav['sim_time_error_s'], 2):>13}"
        )
    print(_ERROR_NOTE.replace("the mother,", "its own mother,", 1))
    for mother in report["mothers"]:
        errors = (
            f"error at the planned instant median {mother['error_at_planned_instant_median_m']:.1f} m, "
            f"worst {mother['error_at_planned_instant_worst_m']:.1f} m"
            if mother["error_at_planned_instant_median_m"] is not None
            else "no error measured"
        )
        print(
            f"mother {mother['system_id']}: {mother['captured']}/{mother['planned']} of her planned UAVs captured by "
            f"her, {errors}"
        )


def _mother_summaries(report_uavs: list[dict], mother_ids: tuple[int, ...]) -> list[dict[str, Any]]:
    """Per mother: her planned UAVs, how many of them she captured, and their error at the planned instant."""
    summaries = []
    for mother_id in mother_ids:
        hers = [u for u in report_uavs if u["planned_recovered"] and u["planned_mother_system_id"] == mother_id]
        summaries.append(
            {
                "system_id": mother_id,
                "planned": len(hers),
                "captured": sum(u["captured_by_mother_system_id"] == mother_id for u in hers),
                **_error_summary(hers),
            }
        )
    return summaries


CLOSED_LOOP_TARGET_RATE = 0.9


def plans_in_force(api: httpx.Client) -> list[dict[str, Any]]:
    """The newest plan and the plans it replaced, newest first (full records)."""
    response = api.get("/plans")
    if response.status_code >= 400:
        raise DemoError(f"the plan list failed with HTTP {response.status_code}: {response.text[:500]}")
    summaries: list[dict[str, Any]] = response.json()
    if not summaries:
        return []
    newest = max(summaries, key=lambda s: s["created_utc_s"])
    records = [check_ok(api.get(f"/plans/{newest['id']}"), "the newest plan")]
    while records[-1].get("replaces") and len(records) < 200:
        records.append(check_ok(api.get(f"/plans/{records[-1]['replaces']}"), "a replaced plan"))
    return records


def recoverable_by_plans_in_force(lineage: list[dict[str, Any]]) -> set[int]:
    """The UAVs whose newest plan (the first of the lineage that holds them) recovers them."""
    recoverable: set[int] = set()
    covered: set[int] = set()
    for record in lineage:
        for entry in record["plan"]["uavs"]:
            if entry["id"] not in covered and entry["recovered"]:
                recoverable.add(entry["id"])
            covered.add(entry["id"])
    return recoverable


def _closed_loop_summary(lineage: list[dict[str, Any]], captures: dict[int, RecoveryEvent]) -> dict[str, Any]:
    """The capture rate of the closed loop (the simulator's log): of the UAVs the first plan recovers (those
    recoverable when the flight started: a replan that finds no slot for one gives up on it, which must count as
    a loss), and of those the plans in force still recover at the end."""
    first = lineage[-1] if lineage else None
    first_planned = {u["id"] for u in first["plan"]["uavs"] if u["recovered"]} if first else set()
    still = recoverable_by_plans_in_force(lineage)
    return {
        "plans": [r["id"] for r in reversed(lineage)],
        "recoverable": len(first_planned),
        "captured": len(first_planned & set(captures)),
        "capture_rate": round(len(first_planned & set(captures)) / len(first_planned), 3) if first_planned else 0.0,
        "recoverable_by_last_plans": len(still),
        "captured_of_last_plans": len(still & set(captures)),
        "given_up": sorted(first_planned - still),
    }


def _timing_summary(report_uavs: list[dict]) -> dict[str, float | None]:
    """Median and worst (largest in size) capture time error against the planned instant, the simulator's log."""
    errors: list[float] = [u["sim_time_error_s"] for u in report_uavs if u["sim_time_error_s"] is not None]
    if not errors:
        return {"capture_time_error_median_s": None, "capture_time_error_worst_s": None}
    worst: float = max(errors, key=abs)
    return {
        "capture_time_error_median_s": round(statistics.median(errors), 2),
        "capture_time_error_worst_s": round(worst, 2),
    }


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
    "recovery_vehicle_messages_lost_total": "lost (sequence gaps)",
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenario",
        default=str(SCENARIO),
        help="the scenario to fly (default: examples/swarm10_maneuvering.json); one with `mothers` flies them all",
    )
    parser.add_argument(
        "--speedup",
        type=float,
        default=None,
        help=f"simulated seconds per wall second (default: 25, with several mothers {MOTHERS_SPEEDUP:g})",
    )
    parser.add_argument(
        "--lead-time-s",
        type=float,
        default=None,
        help="vehicle seconds between the newest telemetry and the plan's epoch "
        f"(default: 120, with several mothers {MOTHERS_LEAD_TIME_S:g})",
    )
    parser.add_argument(
        "--out", default=None, help="where to write (default: demo-out/, or demo-out/<scenario name>/ for another)"
    )
    parser.add_argument(
        "--dynamics",
        choices=DYNAMICS_MODELS,
        default=DYNAMICS_KINEMATIC,
        help=f"what flies the aircraft (sim.dynamics; default kinematic); jsbsim flies at {JSBSIM_SPEEDUP:g}x",
    )
    parser.add_argument("--wind-m-s", type=float, default=None, metavar="W", help="a steady wind of W m/s (sim.wind)")
    parser.add_argument(
        "--wind-from-deg", type=float, default=None, metavar="D", help="the compass direction it blows FROM (default 0)"
    )
    parser.add_argument(
        "--turn-radius-fraction",
        type=float,
        default=None,
        metavar="F",
        help=f"the vehicles' own turn radius, of the planned one (default {DEFAULT_TURN_RADIUS_FRACTION:g}); in a wind "
        "W a kinematic vehicle holds a planned ground circle only below (V / (V + W))^2",
    )
    parser.add_argument(
        "--plan-at-sim-s",
        type=float,
        default=None,
        metavar="T",
        help="ask for the plan once the simulator has flown T s (default: as soon as every vehicle is heard)",
    )
    parser.add_argument(
        "--ground-speed",
        action="store_true",
        help="every aircraft holds its planned speed over the ground (DO_CHANGE_SPEED of the ground-speed type; the "
        "mothers' wind.mother_speed_type), so that the calm-air plan keeps its timing in wind; default: airspeeds",
    )
    parser.add_argument(
        "--mothers-hold-airspeed",
        action="store_true",
        help="with --ground-speed: the mothers hold their airspeed all the same (JSBSim's C-130 tops out at 152 m/s, "
        "short of 150 m/s over the ground into a 10 m/s wind)",
    )
    parser.add_argument(
        "--auto-replan",
        action="store_true",
        help="the closed loop: the service replans deviations and misses by itself (RECOVERY_AUTO_REPLAN)",
    )
    parser.add_argument(
        "--fidelity",
        action="store_true",
        help="kinematic and JSBSim, calm and in 10 m/s of wind, side by side in demo-out/fidelity.json",
    )
    parser.add_argument(
        "--faults",
        action="store_true",
        help="the closed loop: 25 UAVs with auto-replan, and faults injected in flight (tools/demo_faults.py)",
    )
    return parser


def main() -> int:
    args = build_parser().parse_args()
    try:
        if args.fidelity:
            from fidelity import run_fidelity  # noqa: PLC0415 - the fidelity report only when asked

            return run_fidelity(args.scenario, FilePath(args.out) if args.out else ROOT / "demo-out")
        if args.faults:
            from demo_faults import run_faults  # noqa: PLC0415 - the faults demo only when asked

            args.out = args.out or str(ROOT / "demo-out")  # it writes demo-out/faults/
            return run_faults(args)
        return run(args)
    except DemoError as error:
        print(f"demo failed: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
