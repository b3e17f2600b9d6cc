"""Shared builders for the simulator tests: scenarios, mission items, and a small pymavlink ground station."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from links.geodesy import GeodeticPoint, LocalFrame, LocalPoint
from links.mavlink_dialect import get_mavutil
from sim import mission_items as mi
from sim.geodesy import local_to_latlon
from sim.navigator import ItemReached

# Away from lat/lon 0/0, so an item at local (0, 0) is an ordinary waypoint.
ORIGIN = GeodeticPoint(47.4, 8.5, 488.0)
ORIGIN_JSON = {"lat_deg": ORIGIN.lat_deg, "lon_deg": ORIGIN.lon_deg, "alt_m": ORIGIN.alt_m}
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190


def scenario_document(
    uavs=((1, 0.0, 0.0, 0.0),),
    uav_speed_m_s=20.0,
    turn_radius_m=100.0,
    mother_speed_m_s=30.0,
    service_time_s=10.0,
    route=None,
) -> dict:
    route = route or {
        "start": {"east_m": 0.0, "north_m": -3000.0, "heading_deg": 90.0},
        "segments": [
            {"kind": "line", "length_m": 3000.0},
            {"kind": "arc", "length_m": 0.5 * math.pi * 400.0, "radius_m": 400.0, "turn": "left"},
            {"kind": "line", "length_m": 2000.0},
        ],
    }
    return {
        "uav": {"speed_m_s": uav_speed_m_s, "turn_radius_m": turn_radius_m, "extra": "ignored"},
        "mother": {"speed_m_s": mother_speed_m_s, "route": route},
        "recovery": {"service_time_s": service_time_s, "sample_spacing_m": 100},
        "uavs": [{"id": uid, "east_m": e, "north_m": n, "heading_deg": h} for uid, e, n, h in uavs],
        "origin": ORIGIN_JSON,
        "solver": {"method": "ga"},
    }


def east_line(east_m: float, north_m: float, length_m: float = 20_000.0) -> dict:
    return {
        "start": {"east_m": east_m, "north_m": north_m, "heading_deg": 90.0},
        "segments": [{"kind": "line", "length_m": length_m}],
    }


def mothers_document(uavs, mothers, default_speed=True) -> dict:
    """scenario_document's UAVs and parameters, with `mothers` (at 30 m/s unless they say) instead of its `mother`."""
    document = scenario_document(uavs=uavs)
    del document["mother"]
    document["mothers"] = [{"speed_m_s": 30.0, **mother} if default_speed else mother for mother in mothers]
    return document


def local_position(lat_deg: float, lon_deg: float) -> LocalPoint:
    """Where a reported or stored lat/lon is in the local plane around ORIGIN (the simulator's own projection)."""
    east_m, north_m, _up_m = LocalFrame(ORIGIN).to_local(lat_deg, lon_deg)
    return LocalPoint(east_m, north_m)


def nav_item(
    seq: int,
    command: int,
    east_m: float,
    north_m: float,
    param1=0.0,
    param2=0.0,
    param3=0.0,
    param4=0.0,
    z=100.0,
    frame=mi.FRAME_GLOBAL_RELATIVE_ALT_INT,
) -> mi.MissionItem:
    latlon = local_to_latlon(east_m, north_m, ORIGIN)
    return mi.MissionItem(
        seq,
        frame,
        command,
        0,
        1,
        float(param1),
        float(param2),
        float(param3),
        float(param4),
        round(latlon.lat_deg * 1e7),
        round(latlon.lon_deg * 1e7),
        float(z),
    )


def wait_until(condition: Callable[[], bool], timeout_s: float = 3.0, period_s: float = 0.02) -> bool:
    """Poll condition() until it holds (True) or timeout_s of wall time has passed (False)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(period_s)
    return False


def speed_item(seq: int, speed_m_s: float, current: int = 0) -> mi.MissionItem:
    return mi.MissionItem(seq, mi.FRAME_MISSION, mi.DO_CHANGE_SPEED, current, 1, 1.0, speed_m_s, -1.0, 0.0, 0, 0, 0.0)


def lines_arcs_loiter_mission() -> tuple[mi.MissionItem, ...]:
    """A mission with every item kind the simulator flies: speed, lines, an arc, loiter turns."""
    return (
        speed_item(0, 22.0, current=1),  # ground stations flag the first item current (MAVSDK insists)
        nav_item(1, mi.NAV_WAYPOINT, 0.0, 500.0),
        nav_item(2, mi.NAV_ARC_WAYPOINT, 300.0, 800.0, param1=90.0),
        nav_item(3, mi.NAV_WAYPOINT, 1000.0, 800.0),
        nav_item(4, mi.NAV_LOITER_TURNS, 1000.0, 500.0, param1=2.0, param3=300.0),
        nav_item(5, mi.NAV_WAYPOINT, 2500.0, 800.0, param2=15.0),
    )


class Gcs:
    """A pymavlink ground station on udpout to the simulator, with bounded waits."""

    def __init__(self, port: int, signing_key: bytes | None = None, sign: bool = True):
        mavutil = get_mavutil()
        self.connection = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=GCS_SYSTEM_ID, source_component=GCS_COMPONENT_ID
        )
        if signing_key is not None and sign:
            self.connection.setup_signing(signing_key, sign_outgoing=True)
        self.mav = self.connection.mav
        self.heartbeat()

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(6, 8, 0, 0, 4)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID

    def wait(self, message_type, timeout_s=3.0, condition=None, src=None):
        deadline = time.monotonic() + timeout_s
        types = [message_type] if isinstance(message_type, str) else list(message_type)
        last_beat = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() - last_beat > 0.5:
                self.heartbeat()
                last_beat = time.monotonic()
            msg = self.connection.recv_match(type=types, blocking=True, timeout=0.1)
            if msg is None:
                continue
            if src is not None and msg.get_srcSystem() != src:
                continue
            if condition is None or condition(msg):
                return msg
        return None

    def upload(self, target: int, items, timeout_s=10.0, mission_type=0) -> int | None:
        """Upload and return the MISSION_ACK type (None on timeout).

        Retries like a real ground station: after a silent second it re-sends the item last requested
        (the vehicle's ACK may have been lost), and after two it starts over with MISSION_COUNT.
        """

        def send_item(seq: int) -> None:
            item = items[seq]
            self.mav.mission_item_int_send(
                target,
                1,
                item.seq,
                item.frame,
                item.command,
                item.current,
                item.autocontinue,
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                item.x,
                item.y,
                item.z,
                item.mission_type,
            )

        self.mav.mission_count_send(target, 1, len(items), mission_type)
        deadline = time.monotonic() + timeout_s
        last_requested = None
        silent_periods = 0
        while time.monotonic() < deadline:
            msg = self.wait(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout_s=1.0, src=target)
            if msg is None:
                silent_periods += 1
                if last_requested is None or silent_periods >= 2:
                    self.mav.mission_count_send(target, 1, len(items), mission_type)
                    last_requested, silent_periods = None, 0
                else:
                    send_item(last_requested)
                continue
            silent_periods = 0
            if msg.get_type() == "MISSION_ACK":
                # On a lossy link a late or duplicated ACCEPTED of an earlier upload can still arrive.
                if msg.type != 0 or last_requested == len(items) - 1 or not items:
                    return msg.type
                continue
            if 0 <= msg.seq < len(items):
                last_requested = msg.seq
                send_item(msg.seq)
        return None

    def download(self, target: int, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        count = None
        while count is None and time.monotonic() < deadline:
            self.mav.mission_request_list_send(target, 1, 0)
            msg = self.wait("MISSION_COUNT", timeout_s=1.0, src=target)
            count = None if msg is None else msg.count
        if count is None:
            return None
        items = []
        while len(items) < count and time.monotonic() < deadline:
            expected_seq = len(items)
            self.mav.mission_request_int_send(target, 1, expected_seq, 0)
            msg = self.wait("MISSION_ITEM_INT", timeout_s=0.5, src=target, condition=lambda m: m.seq == expected_seq)  # noqa: B023 (used before the loop moves on)
            if msg is not None:
                items.append(
                    mi.MissionItem(
                        msg.seq,
                        msg.frame,
                        msg.command,
                        msg.current,
                        msg.autocontinue,
                        msg.param1,
                        msg.param2,
                        msg.param3,
                        msg.param4,
                        msg.x,
                        msg.y,
                        msg.z,
                        msg.mission_type,
                    )
                )
        self.mav.mission_ack_send(target, 1, 0, 0)
        return items if len(items) == count else None

    def command_long(self, target: int, command: int, *params: float, timeout_s=3.0):
        values = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(target, 1, command, 0, *values)
        return self.wait("COMMAND_ACK", timeout_s=timeout_s, src=target, condition=lambda m: m.command == command)

    def close(self) -> None:
        self.connection.close()


def fly_mission(aircraft, items, max_time_s: float, dt_s: float = 0.1):
    """Fly an aircraft (sim.aircraft.Aircraft, no sockets) through these items until its mission is finished or
    max_time_s: ([(time, state) each step], {seq: time it was reached})."""
    aircraft.navigator.replace_mission(tuple(items))
    rows, reached = [], {}
    t = 0.0
    while t < max_time_s and not aircraft.navigator.finished:
        aircraft.step(dt_s, t)
        t = round(t + dt_s, 9)
        rows.append((t, aircraft.state))
        for event in aircraft.drain_events():
            if isinstance(event, ItemReached):
                reached[event.seq] = t
    return rows, reached
