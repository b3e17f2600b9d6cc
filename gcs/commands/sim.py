"""`recovery sim`: fly a scenario's UAVs and mother aircraft as simulated autopilots speaking MAVLink.

Prints one JSON line per MAVLink link ({"link": ..., "host", "port", "system_ids"}) as soon as the
sockets are bound, runs until Ctrl-C (or --duration-s of simulated time), then prints one JSON line
with the run statistics, the input counters and the recovery events (injected faults included).

Faults to inject (sim.faults) come from the scenario's `events`, from --events files and from --event flags,
checked together as one list.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import signal
import sys
import threading
from dataclasses import asdict, replace

from gcs.commands.common import EXIT_USER_ERROR, Subparsers, finite_float, positive_float, print_error
from gcs.scenario_io import DocumentError, read_json_file
from sim.ardupilot_storage import MISSION_STORAGE_VERBATIM, MISSION_STORAGES
from sim.config import DEFAULT_LINK_URL, DEFAULT_MOTHER_SYSTEM_ID, SimConfig
from sim.dynamics import DYNAMICS_KINEMATIC, DYNAMICS_MODELS
from sim.errors import ScenarioError, SimulatorError
from sim.lossy_link import LossSettings
from sim.recovery import DEFAULT_CAPTURE_RADIUS_M, DEFAULT_HEADING_TOLERANCE_DEG
from sim.scenario import SimScenario, check_wind, parse_event_flag, parse_scenario
from sim.simulator import Simulator
from sim.wind import GUST_INTENSITIES, DrydenGusts, WindField


def non_negative_float(text: str) -> float:
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def fraction(text: str) -> float:
    value = finite_float(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text!r}")
    return value


def signing_key(text: str) -> bytes:
    """64 hex digits are the key itself; anything else is a passphrase hashed with SHA-256 (as MAVProxy)."""
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode()).digest()


def register(subparsers: Subparsers) -> None:
    parser = subparsers.add_parser(
        "sim",
        help="simulate the scenario's aircraft as MAVLink autopilots (SITL)",
        description="Kinematic software-in-the-loop simulator: every UAV of the scenario (system id = UAV id) "
        "and the mother aircraft fly as curvature-bounded vehicles and speak MAVLink over UDP.",
    )
    parser.add_argument("scenario", help="scenario JSON file (the planner's format)")
    parser.add_argument(
        "--mavlink",
        action="append",
        metavar="URL",
        help=f"link serving all vehicles, udpin:HOST:PORT or udpout:HOST:PORT; repeatable (default {DEFAULT_LINK_URL})",
    )
    parser.add_argument(
        "--port-per-vehicle",
        type=int,
        metavar="BASE",
        help="one udpin port per vehicle instead: BASE+index (UAVs in scenario order, then the "
        "mothers); 0 picks free ports",
    )
    parser.add_argument("--host", default="127.0.0.1", help="address for --port-per-vehicle (default 127.0.0.1)")
    parser.add_argument(
        "--speedup",
        type=non_negative_float,
        default=1.0,
        help="simulated seconds per wall second (default 1; 0 = as fast as possible)",
    )
    parser.add_argument("--step-s", type=positive_float, default=0.1, help="integration step (default 0.1 s)")
    parser.add_argument("--duration-s", type=positive_float, help="stop after this much simulated time")
    parser.add_argument(
        "--mother-sysid",
        type=int,
        help="mother aircraft's MAVLink system id (default: the scenario's mother.system_id, else "
        f"{DEFAULT_MOTHER_SYSTEM_ID}, the service's default); a scenario's `mothers` give their own",
    )
    parser.add_argument(
        "--turn-radius-fraction",
        type=positive_float,
        default=0.95,
        help="vehicles' own minimum turn radius as a fraction of the planner's (default 0.95)",
    )
    parser.add_argument("--capture-radius-m", type=positive_float, default=DEFAULT_CAPTURE_RADIUS_M)
    parser.add_argument("--heading-tolerance-deg", type=positive_float, default=DEFAULT_HEADING_TOLERANCE_DEG)
    parser.add_argument("--event-log", metavar="PATH", help="JSON file of captures and near misses")
    parser.add_argument(
        "--signing-key",
        type=signing_key,
        metavar="HEX|PASSPHRASE",
        help="require MAVLink 2 signing: unsigned or badly signed commands are refused",
    )
    parser.add_argument("--drop", type=fraction, default=0.0, help="fraction of datagrams dropped (tests)")
    parser.add_argument("--duplicate", type=fraction, default=0.0, help="fraction of datagrams duplicated")
    parser.add_argument("--delay", type=fraction, default=0.0, help="fraction of datagrams delayed")
    parser.add_argument("--delay-s", type=non_negative_float, default=0.2, help="delay of delayed datagrams")
    parser.add_argument("--seed", type=int, default=0, help="seed of the lossy-link shim")
    parser.add_argument(
        "--mission-storage",
        choices=MISSION_STORAGES,
        default=MISSION_STORAGE_VERBATIM,
        help="how the UAVs store missions: verbatim (default), or as ArduPilot does (its home in "
        "item 0, flown from item 1; loiter radii in 10 m steps above 255 m; ground speed as a "
        "minimum)",
    )
    parser.add_argument(
        "--dynamics",
        choices=DYNAMICS_MODELS,
        default=DYNAMICS_KINEMATIC,
        help="what flies the aircraft: kinematic (default, the curvature-bounded model) or jsbsim (JSBSim's T-37 "
        "UAVs and C-130 mother on six-degree-of-freedom dynamics, flown by an ArduPlane-like autopilot; needs the "
        "`jsbsim` extra)",
    )
    parser.add_argument(
        "--event",
        action="append",
        default=[],
        metavar="KIND:KEY=VALUE,...|JSON",
        help="inject a fault, as an entry of the scenario's events list; repeatable. Flat form for the kinds "
        "with numeric fields: uav_loiter:at_s=300,uav_id=5,duration_s=120 (LOITER for duration_s, then AUTO) or "
        "capture_failed:at_s=0,uav_id=7 (its next capture fails) or uav_link_loss:at_s=300,uav_id=5,duration_s=30 "
        "(no radio contact for duration_s, both ways); any kind as a JSON object, e.g. "
        '\'{"kind": "mother_reroute", "at_s": 400, "segments": [{"kind": "line", "length_m": 20000}]}\' or '
        '\'{"kind": "uav_join", "at_s": 200, "uavs": [{"id": 31, "east_m": 0, "north_m": 0, "heading_deg": 90}]}\'',
    )
    parser.add_argument(
        "--events",
        action="append",
        default=[],
        metavar="FILE",
        help="JSON file of faults to inject: a list of events, or an object with an 'events' list; repeatable. "
        "Events kept apart leave the scenario as `recovery plan` reads it (it refuses an events field)",
    )
    wind = parser.add_argument_group("wind", "replaces the scenario's `wind` (sim.wind); the planner ignores wind")
    wind.add_argument("--wind-m-s", type=non_negative_float, metavar="W", help="steady wind speed, m/s")
    wind.add_argument(
        "--wind-from-deg", type=finite_float, metavar="D", help="compass direction the wind blows FROM (default 0)"
    )
    wind.add_argument("--gusts", choices=GUST_INTENSITIES, help="Dryden turbulence of this intensity (MIL-F-8785C)")
    wind.add_argument("--gust-seed", type=int, metavar="S", help="seed of the gusts (default 0): same seed, same gusts")
    parser.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> SimConfig:
    """Raises DocumentError for a file that is not sound JSON, SimulatorError for one it cannot fly."""
    # The same hardened reader as `recovery plan`: size limit, UTF-8, nesting and number checks.
    document = read_json_file(args.scenario, "scenario")
    scenario = with_wind_flags(parse_scenario(document, extra_events(args)), args)
    mother_system_id = args.mother_sysid
    if scenario.mothers_listed:
        if mother_system_id is not None:
            raise ScenarioError(
                "mothers", "--mother-sysid is for a single `mother`: each of `mothers` has her system_id"
            )
        mother_system_id = DEFAULT_MOTHER_SYSTEM_ID  # unused: the scenario's mothers bring theirs
    elif mother_system_id is None:
        mother_system_id = scenario.mother_system_id or DEFAULT_MOTHER_SYSTEM_ID
    return SimConfig(
        scenario=scenario,
        link_urls=tuple(args.mavlink or (DEFAULT_LINK_URL,)),
        port_per_vehicle_base=args.port_per_vehicle,
        port_per_vehicle_host=args.host,
        speedup=args.speedup,
        step_s=args.step_s,
        duration_s=args.duration_s,
        mother_system_id=mother_system_id,
        turn_radius_fraction=args.turn_radius_fraction,
        capture_radius_m=args.capture_radius_m,
        heading_tolerance_deg=args.heading_tolerance_deg,
        event_log_path=args.event_log,
        signing_key=args.signing_key,
        loss=LossSettings(args.drop, args.duplicate, args.delay, args.delay_s, args.seed),
        mission_storage=args.mission_storage,
        dynamics=args.dynamics,
    )


def with_wind_flags(scenario: SimScenario, args: argparse.Namespace) -> SimScenario:
    """The scenario with the wind the flags give, if any: --wind-m-s replaces its whole `wind`, gusts included."""
    if args.wind_m_s is None:
        if args.wind_from_deg is not None or args.gusts is not None or args.gust_seed is not None:
            raise ScenarioError("wind", "--wind-from-deg, --gusts and --gust-seed need --wind-m-s (0 for gusts alone)")
        return scenario
    if args.gust_seed is not None and args.gusts is None:
        raise ScenarioError("wind", "--gust-seed needs --gusts")
    if args.gust_seed is not None and args.gust_seed < 0:
        raise ScenarioError("wind", f"--gust-seed must be >= 0, got {args.gust_seed}")
    gusts = None if args.gusts is None else DrydenGusts.of_intensity(args.gusts, seed=args.gust_seed or 0)
    windy = replace(scenario, wind=WindField(args.wind_m_s, (args.wind_from_deg or 0.0) % 360.0, gusts))
    check_wind(windy)
    return windy


def extra_events(args: argparse.Namespace) -> list[tuple[str, object]]:
    """(field name for messages, event) of --events files, then of --event flags, in the order given."""
    events: list[tuple[str, object]] = []
    for path in args.events:
        data = read_json_file(path, "events file")
        entries = data.get("events") if isinstance(data, dict) else data
        if not isinstance(entries, list):
            raise ScenarioError(f"--events {path}", "must hold a list of events, or an object with an 'events' list")
        events.extend((f"--events {path}[{index}]", entry) for index, entry in enumerate(entries))
    for index, text in enumerate(args.event):
        field = f"--event[{index}]"
        events.append((field, parse_event_flag(text, field)))
    return events


def run(args: argparse.Namespace) -> int:
    try:
        simulator = Simulator(config_from_args(args))
    except (DocumentError, SimulatorError, ValueError) as error:
        print_error(str(error))
        return EXIT_USER_ERROR
    stop = threading.Event()
    previous_handlers = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        for address in simulator.addresses():
            print(
                json.dumps(
                    {
                        "link": address.mode,
                        "host": address.host,
                        "port": address.port,
                        "system_ids": list(address.system_ids),
                    }
                ),
                flush=True,
            )
        statistics = simulator.run(stop)
    finally:
        simulator.close()
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)
    summary = {
        "sim_time_s": statistics.sim_time_s,
        "wall_time_s": statistics.wall_time_s,
        "achieved_speedup": statistics.achieved_speedup,
        "counters": asdict(simulator.counters()),
        "events": [event.to_json() for event in simulator.recovery.events],
    }
    print(json.dumps(summary), flush=True)
    sys.stdout.flush()
    return 0
