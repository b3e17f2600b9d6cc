"""Generate examples/ from the paper's tables (tests/reference/paper_tables.json), and the two-mother example
from a seeded synthetic swarm (gcs.synthetic).

The default input is the repository's copy of the paper's tables, tests/reference/paper_tables.json;
--tables reads another.

    python tools/make_examples.py            # (re)write examples/*.json
    python tools/make_examples.py --check    # compare only: list each file and whether it is up to date;
                                             # exit 1 if any differs from what this would write

The paper (Liu et al., Appl. Sci. 2020) prints positions in km and headings in degrees counter-
clockwise from east. The project's formats use metres and compass headings (0 = north, clockwise), so
this is the one place where those paper units are converted: east_m = x_km * 1000, north_m = y_km * 1000,
heading_deg = (90 - ccw_deg) mod 360.

The paper only draws the mother aircraft's routes (Figure 11); the two routes below are ours. They were
chosen (with `recovery plan`) to behave like the paper's: with the straight route 4 of the first 10
UAVs and 10 of the 30 have no window; with the manoeuvring one every UAV is recovered for N = 10, 20, 30.
two_mothers_60.json is not the paper's: the 60 UAVs and the zig-zag route of gcs.synthetic's seed 0, with a
second mother on the same corridor, already 35 % of the way along the part the UAVs are beside (as
bench/bench_mothers.py strings its mothers): mother 250 flies the whole route, mother 251 its rest from there.
Output is deterministic: the same tables give byte-identical files.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Literal

from gcs.convert import path_from_model, pose_to_model, segment_to_model
from gcs.schemas import DEFAULT_ORIGIN_ALT_M, DEFAULT_ORIGIN_LAT_DEG, DEFAULT_ORIGIN_LON_DEG, ScenarioModel
from gcs.synthetic import SyntheticSwarm, synthetic_scenario
from links.geodesy import DEFAULT_ORIGIN, LocalFrame
from planner.route import route_ahead

REPO = Path(__file__).resolve().parents[1]
DEFAULT_TABLES = REPO / "tests" / "reference" / "paper_tables.json"
DEFAULT_OUT = REPO / "examples"
SWARM_SIZES = (10, 20, 30)
# The mother's MAVLink system id: the simulator's and the service's default (sim.config, RECOVERY_MOTHER_SYSTEM_ID),
# so that `recovery sim` and `recovery serve` agree with the examples out of the box.
MOTHER_SYSTEM_ID = 250
# The two-mother example: the first mother is the default one, the second the next system id.
TWO_MOTHERS_UAVS = 60
TWO_MOTHERS_SEED = 0
TWO_MOTHERS_SYSTEM_IDS = (MOTHER_SYSTEM_ID, MOTHER_SYSTEM_ID + 1)
# How far along the part of the route the UAVs are beside (gcs.synthetic's scattered_fraction) the second starts.
SECOND_MOTHER_AHEAD_FRACTION = 0.5
# gcs.synthetic starts the route at (0, 0), so its far end is 506 km away, beyond the 500 km links.geodesy's local
# plane is valid for. The example is translated by this much (the middle of the operation, rounded to the km:
# every route point and UAV within 267 km of it), and its origin is that point's latitude and longitude.
TWO_MOTHERS_CENTRE_M = (50_000.0, 235_000.0)  # (east, north) in gcs.synthetic's plane

# Mother routes in the paper's units: start (x_km, y_km, heading CCW from east in degrees), then
# ("line", length_km) or ("arc", radius_km, turn_deg) with turn_deg > 0 = left (CCW), < 0 = right.
PaperPose = tuple[float, float, float]
PaperSegment = tuple[Literal["line"], float] | tuple[Literal["arc"], float, float]
PaperRoute = tuple[PaperPose, tuple[PaperSegment, ...]]
# Both start at (100 km, 0), the middle of the southern edge of the 200 km x 200 km area, heading north.
STRAIGHT_ROUTE: PaperRoute = ((100.0, 0.0, 90.0), (("line", 300.0),))
# North 80 km, a 270 deg left turn of radius 30 km (now heading east at (70, 50) km), east 60 km, a
# 270 deg right turn of radius 30 km (now heading north at (100, 20) km), north 100 km to (100, 120) km.
MANOEUVRING_ROUTE: PaperRoute = (
    (100.0, 0.0, 90.0),
    (("line", 80.0), ("arc", 30.0, 270.0), ("line", 60.0), ("arc", 30.0, -270.0), ("line", 100.0)),
)
ROUTES: dict[str, PaperRoute] = {"straight": STRAIGHT_ROUTE, "maneuvering": MANOEUVRING_ROUTE}
ROUTE_WORDS = {
    "straight": "one straight line of 300 km from (100, 0) km heading north (non-manoeuvring mother)",
    "maneuvering": "lines and arcs of 30 km radius from (100, 0) km heading north, 523 km in all, "
    "within the area (manoeuvring mother)",
}


def metres(km: float) -> float:
    # Rounded to the micrometre so 112.14 km is written 112140.0, not 112140.00000000001.
    return round(km * 1000.0, 6)


def compass_deg(ccw_from_east_deg: float) -> float:
    return round((90.0 - ccw_from_east_deg) % 360.0, 9)


def pose(x_km: float, y_km: float, ccw_deg: float) -> dict[str, float]:
    return {"east_m": metres(x_km), "north_m": metres(y_km), "heading_deg": compass_deg(ccw_deg)}


def route_json(route: PaperRoute) -> dict[str, Any]:
    (x_km, y_km, ccw_deg), segments = route
    out: list[dict[str, Any]] = []
    for segment in segments:
        if segment[0] == "line":
            out.append({"kind": "line", "length_m": metres(segment[1])})
        else:
            _, radius_km, turn_deg = segment
            out.append(
                {
                    "kind": "arc",
                    "length_m": round(metres(radius_km) * math.radians(abs(turn_deg)), 6),
                    "radius_m": metres(radius_km),
                    "turn": "left" if turn_deg > 0 else "right",
                }
            )
    return {"start": pose(x_km, y_km, ccw_deg), "segments": out}


def swarm_scenario(tables: dict[str, Any], size: int, route_name: str) -> dict[str, Any]:
    settings = tables["common_settings"]
    ga = tables["table5_ga"]
    rows = tables["table4_swarm"][:size]
    table6 = tables["table6_monte_carlo_objective_x100"][
        "non_maneuvering" if route_name == "straight" else "maneuvering"
    ][f"N{size}"]
    description = (
        f"The first {size} UAVs of Table 4 of Liu et al. (Appl. Sci. 2020, 10, 4154), converted from the "
        f"paper's km and degrees counter-clockwise from east to metres and compass headings "
        f"(east_m = x_km * 1000, north_m = y_km * 1000, heading_deg = (90 - ccw) mod 360). Speeds, turn "
        f"radius (2 km), service time, sample spacing, alpha, beta and the GA settings are the paper's. "
        f"The mother's route is ours, since the paper only draws it (Figure 11): {ROUTE_WORDS[route_name]}. "
        f"The paper's Table 6 for this case (its own route): 100 * J mean {table6['mean']}, "
        f"best {table6['best']}. Generated by tools/make_examples.py."
    )
    return {
        "name": f"swarm{size}_{route_name}",
        "description": description,
        "origin": {"lat_deg": DEFAULT_ORIGIN_LAT_DEG, "lon_deg": DEFAULT_ORIGIN_LON_DEG, "alt_m": DEFAULT_ORIGIN_ALT_M},
        "uav": {"speed_m_s": float(settings["uav_speed_m_s"]), "turn_radius_m": float(settings["min_turn_radius_m"])},
        "mother": {
            "speed_m_s": float(settings["mother_speed_m_s"]),
            "route": route_json(ROUTES[route_name]),
            "system_id": MOTHER_SYSTEM_ID,
        },
        "recovery": {
            "service_time_s": float(settings["service_time_s"]),
            "sample_spacing_m": float(settings["route_sample_spacing_m"]),
            "alpha": float(settings["alpha"]),
            "beta": float(settings["beta"]),
            "safe_separation_m": 500.0,
        },
        "uavs": [
            {
                "id": row["id"],
                **pose(row["x_km"], row["y_km"], row["heading_deg_ccw_from_east"]),
                "system_id": row["id"],
            }
            for row in rows
        ],
        "solver": {
            "method": "auto",
            "generations": ga["generations"],
            "population": ga["population"],
            "elite": ga["elite"],
            "crossover_probability": ga["crossover_probability"],
            "mutation_probability": ga["mutation_probability"],
            "seed": 0,
        },
    }


def _command(start: dict[str, float], goal: dict[str, float], turn_radius_m: float) -> str:
    def args(p: dict[str, float]) -> str:
        return f"{p['east_m']:g} {p['north_m']:g} {p['heading_deg']:g}"

    return f"recovery path --start {args(start)} --goal {args(goal)} --turn-radius-m {turn_radius_m:g}"


def table1_cases(tables: dict[str, Any]) -> dict[str, Any]:
    source = tables["table1_table2_path_length_coverage"]
    turn_radius_m = float(tables["common_settings"]["min_turn_radius_m"])
    start_row = source["uav_start"]
    start = pose(start_row["x_km"], start_row["y_km"], start_row["heading_deg_ccw_from_east"])
    cases = []
    for case in source["cases"]:
        recovery = case["recovery"]
        goal = pose(recovery["x_km"], recovery["y_km"], recovery["heading_deg_ccw_from_east"])
        lo_km, hi_km = case["homotopy1_extra_length_km"]
        cases.append(
            {
                "index": case["index"],
                "goal": goal,
                "paper_ccw_heading_deg": recovery["heading_deg_ccw_from_east"],
                "paper_table2": {
                    "homotopy1_extra_length_m": [metres(lo_km), metres(hi_km)],
                    "homotopy2_min_extra_length_m": metres(case["homotopy2_extra_length_km_min"]),
                },
                "command": _command(start, goal, turn_radius_m),
            }
        )
    return {
        "description": (
            "Table 1 of Liu et al. (Appl. Sci. 2020): one UAV start and eight recovery poses, with the "
            "extra-length coverage the paper reports in Table 2 (km there, metres here). Converted to metres "
            "and compass headings (heading_deg = (90 - ccw) mod 360). Run each 'command' to compare: "
            "homotopy_coverage '1' should end near homotopy1_extra_length_m[1] and '2' start at "
            "homotopy2_min_extra_length_m (2 * pi * R; the paper rounds it to 12.56 km). "
            "Generated by tools/make_examples.py."
        ),
        "turn_radius_m": turn_radius_m,
        "start": start,
        "paper_start_ccw_heading_deg": start_row["heading_deg_ccw_from_east"],
        "cases": cases,
    }


def two_mothers_scenario() -> dict[str, Any]:
    """60 synthetic UAVs (gcs.synthetic, seed 0) and two mothers along the synthetic route's corridor."""
    swarm = SyntheticSwarm(TWO_MOTHERS_UAVS, TWO_MOTHERS_SEED)
    synthetic = synthetic_scenario(swarm)
    assert synthetic.mother is not None  # gcs.synthetic gives one mother
    route = path_from_model(synthetic.mother.route)
    ahead_m = SECOND_MOTHER_AHEAD_FRACTION * swarm.scattered_fraction * route.length_m
    second = route_ahead(route, ahead_m)
    routes = (route, second)
    document = synthetic.model_dump(mode="json", exclude={"mother", "events"})
    document["name"] = f"two_mothers_{TWO_MOTHERS_UAVS}"
    document["description"] = (
        f"Two mother aircraft (system ids {TWO_MOTHERS_SYSTEM_IDS[0]} and {TWO_MOTHERS_SYSTEM_IDS[1]}) share the "
        f"recovery of {TWO_MOTHERS_UAVS} UAVs. Not the paper's: the swarm and the route are gcs.synthetic's seed "
        f"{TWO_MOTHERS_SEED} (a {route.length_m / 1000:.0f} km zig-zag of lines and arcs, the UAVs 20-150 km beside "
        f"its first 70 %, random headings). Mother {TWO_MOTHERS_SYSTEM_IDS[0]} flies the whole route; mother "
        f"{TWO_MOTHERS_SYSTEM_IDS[1]} flies the same corridor from {ahead_m / 1000:.0f} km along it, half-way along "
        "the part the UAVs are beside, as bench/bench_mothers.py strings its mothers. Both have the paper's speed "
        "(150 m/s) and service time (60 s). Translated so that the local (0, 0), the origin, lies about the middle "
        f"of the operation ({TWO_MOTHERS_CENTRE_M[0] / 1000:.0f} km east and {TWO_MOTHERS_CENTRE_M[1] / 1000:.0f} km "
        "north of the synthetic route's start): everything is within 300 km of it, inside the local plane's 500 km. "
        "Generated by tools/make_examples.py."
    )
    document["mothers"] = [
        {
            "system_id": system_id,
            "speed_m_s": swarm.mother_speed_m_s,
            "route": {
                "start": pose_to_model(path.start).model_dump(mode="json"),
                # A line is {kind, length_m}, as in the other examples.
                "segments": [
                    segment_to_model(segment).model_dump(mode="json", exclude_none=True) for segment in path.segments
                ],
            },
        }
        for system_id, path in zip(TWO_MOTHERS_SYSTEM_IDS, routes, strict=True)
    ]
    # UAV n is system id n, as in the other examples.
    document["uavs"] = [{**uav, "system_id": uav["id"]} for uav in document["uavs"]]
    recentre(document, TWO_MOTHERS_CENTRE_M)
    keys = ("name", "description", "origin", "uav", "mothers", "recovery", "uavs", "solver")
    return {key: document[key] for key in keys}


def recentre(document: dict[str, Any], centre_m: tuple[float, float]) -> None:
    """Move the local plane's (0, 0) to `centre_m` of a scenario on the default origin: every UAV and route start
    translated by the same offset, and the origin set to that point's latitude and longitude (to 1e-9 deg, 0.1 mm).
    Headings and segments are unchanged, so the plan is the same plan translated."""
    east_m, north_m = centre_m
    for placed in [*document["uavs"], *(mother["route"]["start"] for mother in document["mothers"])]:
        placed["east_m"] = round(placed["east_m"] - east_m, 6)
        placed["north_m"] = round(placed["north_m"] - north_m, 6)
    lat_deg, lon_deg, alt_m = LocalFrame(DEFAULT_ORIGIN).to_geodetic(east_m, north_m)
    document["origin"] = {"lat_deg": round(lat_deg, 9), "lon_deg": round(lon_deg, 9), "alt_m": alt_m}


def render(tables: dict[str, Any]) -> dict[str, str]:
    """File name -> exact file text."""
    documents = {
        f"swarm{size}_{route}.json": swarm_scenario(tables, size, route) for route in ROUTES for size in SWARM_SIZES
    }
    documents[f"two_mothers_{TWO_MOTHERS_UAVS}.json"] = two_mothers_scenario()
    for document in documents.values():
        ScenarioModel.model_validate(document)  # never write an example the schema rejects
    documents["table1_cases.json"] = table1_cases(tables)
    return {name: json.dumps(document, indent=2) + "\n" for name, document in documents.items()}


def check(files: dict[str, str], out: Path, tables: Path) -> int:
    """Compare the files that would be written with those in `out`; print each verdict and a summary line."""
    stale = []
    for name, text in files.items():
        path = out / name
        if not path.exists():
            verdict = "missing"
        elif path.read_text(encoding="utf-8") != text:
            verdict = "out of date"
        else:
            verdict = "up to date"
        if verdict != "up to date":
            stale.append(name)
        print(f"{verdict:>11}: {path}")
    if stale:
        print(
            f"{len(stale)} of {len(files)} files differ from what {tables} gives; run "
            "`python tools/make_examples.py` to regenerate them",
            file=sys.stderr,
        )
        return 1
    print(f"all {len(files)} files match what {tables} gives")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tables", type=Path, default=DEFAULT_TABLES, help="paper_tables.json")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="directory to write into")
    parser.add_argument("--check", action="store_true", help="only compare with the files in --out")
    args = parser.parse_args(argv)
    files = render(json.loads(args.tables.read_text(encoding="utf-8")))
    if args.check:
        return check(files, args.out, args.tables)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (args.out / name).write_text(text, encoding="utf-8")
        print(f"wrote {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
