"""The stepping loop: fixed-step flight of every aircraft, captures, and MAVLink I/O, paced by --speedup.

One thread does everything, so the aircraft, the recovery monitor and the MAVLink state are never
shared. Simulated time advances in fixed steps of step_s; the loop keeps simulated time at
speedup x wall time (or runs flat out with speedup 0), processing I/O at least every 20 ms of wall
time even when it falls behind. If it cannot keep up it does not sprint later to catch up: the
achieved speedup is reported instead. Other threads read published, immutable snapshots.

Use `SimulatorProcess(config)` as a context manager from tests and the service, or
`run_simulator(config)` (blocking) from the CLI.
"""

from __future__ import annotations

import heapq
import itertools
import math
import select
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from links.mission_items import SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED, to_deg_e7
from planner.angles import compass_deg_to_math_rad
from planner.path import Path, Pose
from sim.aircraft import MODE_LOITER, MODE_NAMES, ROLE_MOTHER, ROLE_UAV, Aircraft, AircraftSnapshot
from sim.ardupilot_storage import ARDUPILOT_FIRST_FLOWN_SEQ, MISSION_STORAGE_ARDUPILOT, home_item
from sim.config import SimConfig
from sim.dynamics import DYNAMICS_JSBSIM, Dynamics
from sim.endpoint import InputCounters, LinkSpec, UdpLink, sum_counters
from sim.errors import ConfigError
from sim.faults import (
    MOTHER_REROUTE,
    UAV_JOIN,
    UAV_LINK_LOSS,
    UAV_LINK_LOSS_END,
    UAV_LOITER,
    UAV_LOITER_END,
    CaptureFailed,
    FaultEvent,
    MotherReroute,
    UavJoin,
    UavLinkLoss,
    UavLoiter,
    UavStart,
)
from sim.geodesy import local_to_latlon
from sim.guidance import GuidanceTuning
from sim.kinematics import KinematicState, VehicleLimits
from sim.mission_items import MissionItem, planned_mother_id
from sim.navigator import Navigator
from sim.recovery import CaptureRules, RecoveryEvent, RecoveryMonitor, capture_report
from sim.route_mission import route_to_mission
from sim.scenario import SimMother
from sim.vehicle_link import SimClock, VehicleLink

_IO_PERIOD_S = 0.02
# In a route's mission (sim.route_mission), item 0 sets the speed, item 1 is the start, item 2 ends the first leg.
# A mother flies hers from that leg: the start waypoint is where she is, and flying to it (a millimetre away after
# rounding to degE7, possibly behind her) could turn her about.
_ROUTE_FIRST_LEG_SEQ = 2
_SNAPSHOT_PERIOD_S = 0.05


@dataclass(frozen=True, slots=True)
class LinkAddress:
    host: str
    port: int
    mode: str
    system_ids: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class RunStatistics:
    sim_time_s: float
    wall_time_s: float
    steps: int
    frames_sent: int

    @property
    def achieved_speedup(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else 0.0


@dataclass(frozen=True, slots=True)
class _LoiterEnd:
    """The end of a uav_loiter fault: back to AUTO."""

    uav_id: int
    field: str


@dataclass(frozen=True, slots=True)
class _LinkLossEnd:
    """The end of a uav_link_loss fault: heard again."""

    uav_id: int
    field: str


class Simulator:
    """Every aircraft of a scenario, flown in fixed steps, each a simulated autopilot speaking MAVLink over UDP.

    The UAVs (system id = UAV id) start where the scenario puts them and hold course until given a mission; each
    mother aircraft flies her route, stored as her mission (`mother` is the first, `mothers` all of them). A mother
    captures only the UAVs whose mission names her (a DO_FOLLOW item), or names no mother. Construction binds the
    sockets, so their ports are known at once (`addresses`); `run` flies, in the calling thread; `close` releases
    the sockets. One thread only: for a background thread use `SimulatorProcess`; `run_simulator` builds, runs and
    closes in one call.

    Parameters
    ----------
    config : SimConfig
        The scenario and the settings: MAVLink URLs or one port per vehicle, speedup, step, duration, signing
        key, loss, telemetry rates, mission storage.

    Raises
    ------
    ConfigError
        A MAVLink URL is malformed or its address cannot be bound (the message names it); the sockets bound
        before it are closed again.

    Examples
    --------
    >>> import threading
    >>> from sim.config import SimConfig
    >>> from sim.scenario import parse_scenario
    >>> scenario = parse_scenario({"uavs": [{"id": 1, "east_m": 0, "north_m": 0, "heading_deg": 0}],
    ...     "mother": {"route": {"start": {"east_m": 0, "north_m": -3000, "heading_deg": 0},
    ...                          "segments": [{"kind": "line", "length_m": 6000}]}}})
    >>> simulator = Simulator(SimConfig(scenario, link_urls=("udpin:127.0.0.1:0",), speedup=0.0, duration_s=10.0))
    >>> sorted(simulator.snapshots())  # UAV 1 and the mother, at the default system id 250
    [1, 250]
    >>> simulator.run(threading.Event()).steps  # 10 s of simulated time in steps of 0.1 s, flat out
    100
    >>> simulator.close()
    """

    def __init__(self, config: SimConfig):
        self.config = config
        scenario = config.scenario
        self.origin = scenario.origin
        self.time_s = 0.0
        self.steps = 0
        self.frames_sent = 0
        self.start_utc_s = config.start_utc_s if config.start_utc_s is not None else time.time()
        self._now_s = time.monotonic()
        self.aircraft: dict[int, Aircraft] = {}
        self._tuning = GuidanceTuning()
        loiter_radius = config.default_loiter_radius_m or scenario.uav_turn_radius_m
        self._loiter_radius_m = loiter_radius
        for start in scenario.uavs:
            self.aircraft[start.uav_id] = self._new_uav(start)
        # Every mother on her route, in the scenario's order; `mother` is the first (the only one, with one).
        self.mothers = tuple(
            self._new_mother(mother, system_id, radius_m)
            for mother, system_id, radius_m in zip(
                scenario.mothers, config.mother_system_ids, config.mother_turn_radii_m, strict=True
            )
        )
        self.mother = self.mothers[0]
        for mother_aircraft in self.mothers:
            self.aircraft[mother_aircraft.system_id] = mother_aircraft
        self.recovery = RecoveryMonitor(
            CaptureRules(
                config.capture_radius_m,
                config.heading_tolerance_deg,
                config.near_miss_radius_m,
                scenario.service_time_s,
            ),
            config.event_log_path,
            {
                aircraft.system_id: mother.service_time_s
                for aircraft, mother in zip(self.mothers, scenario.mothers, strict=True)
            },
        )
        # Which mother carries each captured UAV.
        self._carrier: dict[int, Aircraft] = {}
        # Per UAV: the mission last read and the mother it names (read again only when the mission changes).
        self._planned_mothers: dict[int, tuple[tuple[MissionItem, ...], int | None]] = {}
        self.links: list[UdpLink] = []
        # The system ids each link serves, UAVs that join later included (they are silent until then).
        self._link_system_ids: list[tuple[int, ...]] = []
        self.vehicle_links: dict[int, VehicleLink] = {}
        joining = [start.uav_id for start in scenario.joined_uavs]
        self._links_of: dict[int, list[UdpLink]] = {sysid: [] for sysid in [*self.aircraft, *joining]}
        # Injected faults still to come: (sim time, tie-break keeping the listed order, event).
        self._pending_faults: list[tuple[float, int, FaultEvent | _LoiterEnd | _LinkLossEnd]] = []
        self._fault_order = itertools.count()
        for event in scenario.events:
            self._schedule(event.at_s, event)
        self._build_links()

    # -- construction -------------------------------------------------------------------------------------

    def _new_uav(self, start: UavStart) -> Aircraft:
        config = self.config
        ardupilot = config.mission_storage == MISSION_STORAGE_ARDUPILOT
        uav_limits = VehicleLimits(config.uav_turn_radius_m, reference_speed_m_s=config.scenario.uav_speed_m_s)
        state = KinematicState(
            start.east_m,
            start.north_m,
            compass_deg_to_math_rad(start.heading_deg),
            config.scenario.uav_speed_m_s,
            config.cruise_up_m,
        )
        # ArduPilot storage: the UAVs also fly as ArduPlane does (item 0 is home; ground speed is a minimum).
        navigator = Navigator(
            self.origin,
            uav_limits,
            self._tuning,
            self._loiter_radius_m,
            first_flown_seq=ARDUPILOT_FIRST_FLOWN_SEQ if ardupilot else 0,
            ground_speed_is_minimum=ardupilot,
        )
        dynamics = self._dynamics(ROLE_UAV, state, uav_limits)
        return Aircraft(
            start.uav_id, ROLE_UAV, state, uav_limits, navigator, dynamics=dynamics, wind=config.scenario.wind
        )

    def _new_mother(self, mother: SimMother, system_id: int, turn_radius_m: float) -> Aircraft:
        config = self.config
        route = mother.route
        limits = VehicleLimits(turn_radius_m, reference_speed_m_s=mother.speed_m_s)
        navigator = Navigator(self.origin, limits, self._tuning, self._loiter_radius_m)
        state = KinematicState(
            route.start.east_m, route.start.north_m, route.start.heading_rad, mother.speed_m_s, config.cruise_up_m
        )
        dynamics = self._dynamics(ROLE_MOTHER, state, limits)
        aircraft = Aircraft(
            system_id, ROLE_MOTHER, state, limits, navigator, dynamics=dynamics, wind=config.scenario.wind
        )
        over_ground = config.scenario.mother_speed_type == "ground_speed"
        speed_type = SPEED_TYPE_GROUNDSPEED if over_ground else SPEED_TYPE_AIRSPEED
        mission = route_to_mission(route, mother.speed_m_s, config.cruise_up_m, self.origin, speed_type)
        navigator.replace_mission(mission)
        if len(mission) > _ROUTE_FIRST_LEG_SEQ:
            navigator.set_current(_ROUTE_FIRST_LEG_SEQ)  # she is at its start, at its speed
            if over_ground:
                aircraft.set_speed(mother.speed_m_s, over_ground=True)  # what her item 0, passed over, asks
        return aircraft

    def _dynamics(self, role: str, state: KinematicState, limits: VehicleLimits) -> Dynamics | None:
        """What flies a new aircraft: None for the Aircraft's own kinematic model, else a JSBSim model."""
        if self.config.dynamics != DYNAMICS_JSBSIM:
            return None
        try:
            from sim.jsbsim_dynamics import JsbsimDynamics  # the `jsbsim` extra, needed only here
        except ImportError as error:
            raise ConfigError(
                f"dynamics jsbsim needs the jsbsim package ({error}): pip install 'swarm-recovery[jsbsim]'"
            ) from error
        from sim.jsbsim_models import MOTHER_MODEL, UAV_MODEL

        model = UAV_MODEL if role == ROLE_UAV else MOTHER_MODEL
        # JSBSim samples the scenario's wind field itself, at its own position, at each navigation step.
        wind = self.config.scenario.wind
        return JsbsimDynamics(model, state, limits, wind=None if wind.is_calm else wind, role=role, time_s=self.time_s)

    def _new_vehicle_link(self, sysid: int, index: int) -> VehicleLink:
        config = self.config
        aircraft = self.aircraft[sysid]
        return VehicleLink(
            aircraft,
            self.origin,
            self._transmitter(sysid),
            self._clock,
            config.telemetry,
            config.mission_timing,
            config.signing_key,
            self._malformed_count,
            stagger_s=index * 0.013,
            ardupilot_home=self._ardupilot_home(aircraft),
        )

    def _ardupilot_home(self, aircraft: Aircraft) -> MissionItem | None:
        """A UAV's home in the ArduPilot storage mode: where it was at start (it is armed from the start)."""
        if self.config.mission_storage != MISSION_STORAGE_ARDUPILOT or aircraft.role != ROLE_UAV:
            return None
        state = aircraft.state
        latlon = local_to_latlon(state.east_m, state.north_m, self.origin)
        return home_item(to_deg_e7(latlon.lat_deg), to_deg_e7(latlon.lon_deg), self.origin.alt_m + state.up_m)

    def _build_links(self) -> None:
        config = self.config
        for index, sysid in enumerate(self.aircraft):
            self.vehicle_links[sysid] = self._new_vehicle_link(sysid, index)
        # Every system id, the joining UAVs' last (their ports come after the mother's: the others keep theirs).
        all_sysids = list(self._links_of)
        specs: list[tuple[LinkSpec, list[int]]] = []
        if config.port_per_vehicle_base is not None:
            for index, sysid in enumerate(all_sysids):
                port = 0 if config.port_per_vehicle_base == 0 else config.port_per_vehicle_base + index
                specs.append((LinkSpec("udpin", config.port_per_vehicle_host, port), [sysid]))
        else:
            for url in config.link_urls:
                specs.append((LinkSpec.parse(url), all_sysids))
        try:
            for stream, (spec, sysids) in enumerate(specs):
                flying = [self.vehicle_links[s] for s in sysids if s in self.vehicle_links]
                link = UdpLink(spec, flying, config.loss, stream, config.signing_key)
                self.links.append(link)
                self._link_system_ids.append(tuple(sysids))
                for sysid in sysids:
                    self._links_of[sysid].append(link)
        except Exception:
            self.close()
            raise

    def _transmitter(self, sysid: int) -> Callable[[bytes], None]:
        def transmit(frame: bytes) -> None:
            self.frames_sent += 1
            for link in self._links_of[sysid]:
                link.transmit(frame, self._now_s)

        return transmit

    def _clock(self) -> SimClock:
        return SimClock(self.time_s, self.start_utc_s)

    def _malformed_count(self) -> int:
        return self.counters().malformed

    # -- state --------------------------------------------------------------------------------------------

    def addresses(self) -> list[LinkAddress]:
        """Each link's address and the system ids it serves, UAVs that join in flight included."""
        return [
            LinkAddress(link.address[0], link.port, link.spec.mode, sysids)
            for link, sysids in zip(self.links, self._link_system_ids, strict=True)
        ]

    def counters(self) -> InputCounters:
        return sum_counters(link.snapshot_counters() for link in self.links)

    def snapshots(self) -> dict[int, AircraftSnapshot]:
        return {sysid: aircraft.snapshot() for sysid, aircraft in self.aircraft.items()}

    def close(self) -> None:
        """Close every socket; the simulator sends and receives nothing after this. Closing twice is harmless.

        Examples
        --------
        >>> from sim.config import SimConfig
        >>> from sim.scenario import parse_scenario
        >>> scenario = parse_scenario({"uavs": [{"id": 1, "east_m": 0, "north_m": 0, "heading_deg": 0}],
        ...     "mother": {"route": {"start": {"east_m": 0, "north_m": -3000, "heading_deg": 0},
        ...                          "segments": [{"kind": "line", "length_m": 6000}]}}})
        >>> simulator = Simulator(SimConfig(scenario, link_urls=("udpin:127.0.0.1:0",)))
        >>> simulator.close()
        >>> simulator.links[0].sock.fileno()  # a closed socket
        -1
        """
        for link in self.links:
            link.close()

    # -- stepping -----------------------------------------------------------------------------------------

    def step(self) -> None:
        """Inject the faults due now, then advance every aircraft by one step and decide captures."""
        dt = self.config.step_s
        t = self.time_s
        self._inject_due_faults()
        mothers_before = [mother.state for mother in self.mothers]
        for mother in self.mothers:
            mother.step(dt, t)
        for aircraft in self.aircraft.values():
            if aircraft.role == ROLE_MOTHER:
                continue
            if aircraft.captured:
                aircraft.carry_with(self._carrier[aircraft.system_id].state)
                aircraft.step(dt, t)
                continue
            before = aircraft.state
            aircraft.step(dt, t)
            planned = self._planned_mother_id(aircraft)
            for mother, mother_before in zip(self.mothers, mothers_before, strict=True):
                captured = self.recovery.check(
                    aircraft.system_id,
                    before,
                    aircraft.state,
                    mother_before,
                    mother.state,
                    t,
                    dt,
                    mother_id=mother.system_id,
                    planned_mother_id=planned,
                )
                if captured:
                    captured_at_utc_s = self.start_utc_s + self.recovery.events[-1].time_s
                    aircraft.capture_by(mother.state, capture_report(mother.system_id, captured_at_utc_s))
                    self._carrier[aircraft.system_id] = mother
                    break
        self.steps += 1
        self.time_s = self.steps * dt

    def _planned_mother_id(self, uav: Aircraft) -> int | None:
        """The mother the UAV's stored mission names (its last DO_FOLLOW), None for any."""
        mission = uav.navigator.mission
        cached = self._planned_mothers.get(uav.system_id)
        if cached is None or cached[0] is not mission:
            cached = (mission, planned_mother_id(mission))
            self._planned_mothers[uav.system_id] = cached
        return cached[1]

    # -- injected faults (sim.faults) ----------------------------------------------------------------------

    def _schedule(self, time_s: float, event: FaultEvent | _LoiterEnd | _LinkLossEnd) -> None:
        heapq.heappush(self._pending_faults, (time_s, next(self._fault_order), event))

    def _inject_due_faults(self) -> None:
        # A fault is due at the first step that starts at or after its time (within rounding of the steps).
        while self._pending_faults and self._pending_faults[0][0] <= self.time_s + 1e-9:
            _time_s, _order, event = heapq.heappop(self._pending_faults)
            if isinstance(event, UavLoiter):
                self._start_loiter(event)
            elif isinstance(event, _LoiterEnd):
                self._end_loiter(event)
            elif isinstance(event, MotherReroute):
                self._reroute_mother(event)
            elif isinstance(event, CaptureFailed):
                self.recovery.arm_capture_failure(event.uav_id)
            elif isinstance(event, UavLinkLoss):
                self._start_link_loss(event)
            elif isinstance(event, _LinkLossEnd):
                self._end_link_loss(event)
            else:
                self._join(event)

    def _start_loiter(self, event: UavLoiter) -> None:
        aircraft = self.aircraft[event.uav_id]  # the scenario checked that it is flying by then
        if not aircraft.set_mode(MODE_LOITER):
            reason = f"injected fault ({event.field}) not applied: UAV {event.uav_id} is captured"
            self.recovery.log_fault(UAV_LOITER, event.uav_id, self.time_s, reason)
            return
        reason = f"injected fault ({event.field}): LOITER for {event.duration_s:g} s, then AUTO"
        self.recovery.log_fault(UAV_LOITER, event.uav_id, self.time_s, reason)
        self._schedule(self.time_s + event.duration_s, _LoiterEnd(event.uav_id, event.field))

    def _end_loiter(self, end: _LoiterEnd) -> None:
        aircraft = self.aircraft[end.uav_id]
        # A ground station that changed the mode meanwhile has the last word.
        if aircraft.mode != MODE_LOITER or not aircraft.resume_auto():
            reason = f"end of injected fault ({end.field}): mode left as it is ({MODE_NAMES[aircraft.mode]})"
        else:
            reason = f"end of injected fault ({end.field}): back to AUTO, current item {aircraft.navigator.current_seq}"
        self.recovery.log_fault(UAV_LOITER_END, end.uav_id, self.time_s, reason)

    def _start_link_loss(self, event: UavLinkLoss) -> None:
        self.vehicle_links[event.uav_id].radio_silent = True
        reason = f"injected fault ({event.field}): no radio contact for {event.duration_s:g} s, both ways"
        self.recovery.log_fault(UAV_LINK_LOSS, event.uav_id, self.time_s, reason)
        self._schedule(self.time_s + event.duration_s, _LinkLossEnd(event.uav_id, event.field))

    def _end_link_loss(self, end: _LinkLossEnd) -> None:
        self.vehicle_links[end.uav_id].radio_silent = False
        reason = f"end of injected fault ({end.field}): radio contact again"
        self.recovery.log_fault(UAV_LINK_LOSS_END, end.uav_id, self.time_s, reason)

    def _reroute_mother(self, event: MotherReroute) -> None:
        mother = self.mothers[event.mother_index(self.config.mother_system_ids)]
        state = mother.state
        route = Path(Pose(state.east_m, state.north_m, state.heading_rad), event.segments)
        mission = route_to_mission(route, state.speed_m_s, self.config.cruise_up_m, self.origin)
        # Installed as an accepted upload would be (MISSION_CURRENT reports the new total, a download returns the
        # new route), then started at its first leg, as a ground station would (see _ROUTE_FIRST_LEG_SEQ).
        mother.navigator.replace_mission(mission)
        if len(mission) > _ROUTE_FIRST_LEG_SEQ:
            mother.navigator.set_current(_ROUTE_FIRST_LEG_SEQ)
        reason = (
            f"injected fault ({event.field}): route replaced from ({state.east_m:.0f}, {state.north_m:.0f}) m by "
            f"{len(event.segments)} segments, {route.length_m:.0f} m; mission now {len(mission)} items"
        )
        self.recovery.log_fault(MOTHER_REROUTE, mother.system_id, self.time_s, reason)

    def _join(self, event: UavJoin) -> None:
        for start in event.uavs:
            aircraft = self._new_uav(start)
            aircraft.time_s = self.time_s
            sysid = start.uav_id
            self.aircraft[sysid] = aircraft
            vehicle_link = self._new_vehicle_link(sysid, len(self.aircraft) - 1)
            self.vehicle_links[sysid] = vehicle_link
            for link in self._links_of[sysid]:
                link.add_vehicle(vehicle_link)
            reason = f"injected fault ({event.field}): UAV {sysid} joins at ({start.east_m:.0f}, {start.north_m:.0f}) m"
            self.recovery.log_fault(UAV_JOIN, sysid, self.time_s, reason)

    # -- I/O ------------------------------------------------------------------------------------------------

    def service_io(self, now_s: float) -> None:
        self._now_s = now_s
        for link in self.links:
            link.poll(now_s)
        for vehicle_link in self.vehicle_links.values():
            vehicle_link.service(now_s)

    def run(self, stop: threading.Event, on_progress: Callable[[Simulator], None] | None = None) -> RunStatistics:
        """Fly until `stop` is set or duration_s of simulated time has passed, in this thread.

        Simulated time is kept at speedup x wall time (flat out with speedup 0); MAVLink I/O is served at
        least every 20 ms of wall time. A loop that falls behind does not sprint later to catch up: the
        achieved speedup is reported instead. The sockets stay open: call `close` afterwards.

        Parameters
        ----------
        stop : threading.Event
            Set it (from another thread) to end the run after the current pass.
        on_progress : callable, optional
            Called with this simulator about every 50 ms of wall time, and once at the end: where other
            threads get their snapshots from.

        Returns
        -------
        RunStatistics
            Simulated and wall time, steps taken, frames sent, and the achieved speedup.

        Raises
        ------
        Exception
            Whatever `on_progress` raises ends the run and propagates. Malformed or hostile MAVLink input
            never does: it is dropped and counted (`counters`).

        Examples
        --------
        >>> import threading
        >>> from sim.config import SimConfig
        >>> from sim.scenario import parse_scenario
        >>> scenario = parse_scenario({"uavs": [{"id": 1, "east_m": 0, "north_m": 0, "heading_deg": 0}],
        ...     "mother": {"route": {"start": {"east_m": 0, "north_m": -3000, "heading_deg": 0},
        ...                          "segments": [{"kind": "line", "length_m": 6000}]}}})
        >>> simulator = Simulator(SimConfig(scenario, link_urls=("udpin:127.0.0.1:0",), speedup=0.0, duration_s=5.0))
        >>> statistics = simulator.run(threading.Event())
        >>> simulator.close()
        >>> statistics.sim_time_s, statistics.steps
        (5.0, 50)
        """
        config = self.config
        speedup = config.speedup
        dt = config.step_s
        wall_start = time.monotonic()
        pace_origin_wall, pace_origin_sim = wall_start, self.time_s
        sockets = [link.sock for link in self.links]
        last_publish = -math.inf
        while not stop.is_set():
            if config.duration_s is not None and self.time_s >= config.duration_s - 1e-9:
                break
            now = time.monotonic()
            io_deadline = now + _IO_PERIOD_S
            target_sim = math.inf if speedup == 0 else pace_origin_sim + (now - pace_origin_wall) * speedup
            if config.duration_s is not None:
                target_sim = min(target_sim, config.duration_s)
            stepped = 0
            while self.time_s + dt <= target_sim + 1e-9:
                self.step()
                stepped += 1
                if stepped % 16 == 0 and time.monotonic() >= io_deadline:
                    break
            now = time.monotonic()
            if speedup > 0 and target_sim - self.time_s > speedup * 1.0:
                # More than a wall second behind: re-anchor the pace rather than sprint later.
                pace_origin_wall, pace_origin_sim = now, self.time_s
            self.service_io(now)
            if on_progress is not None and now - last_publish >= _SNAPSHOT_PERIOD_S:
                on_progress(self)
                last_publish = now
            if speedup == 0:
                wait = 0.0
            else:
                next_step_wall = pace_origin_wall + (self.time_s + dt - pace_origin_sim) / speedup
                next_telemetry = min(vl.next_due_s() for vl in self.vehicle_links.values())
                wait = min(next_step_wall, next_telemetry, now + _IO_PERIOD_S) - time.monotonic()
            if wait > 0:
                select.select(sockets, [], [], wait)
            elif speedup == 0:
                select.select(sockets, [], [], 0)
        if on_progress is not None:
            on_progress(self)
        return RunStatistics(self.time_s, time.monotonic() - wall_start, self.steps, self.frames_sent)


class SimulatorProcess:
    """The simulator on a background thread, with a clean stop: how tests and the service fly it.

    Construction binds the sockets (so ports are known at once); `start` starts flying; `stop` ends the run and
    closes the sockets. As a context manager it starts on entry and stops on exit. Other threads read what the
    flying thread publishes about every 50 ms: `snapshot`, `events`, `counters`, `sim_time_s`.

    Parameters
    ----------
    config : SimConfig
        The scenario and the simulator's settings (see `Simulator`).

    Raises
    ------
    ConfigError
        A MAVLink URL is malformed or its address cannot be bound (the message names it).

    Examples
    --------
    >>> from sim.config import SimConfig
    >>> from sim.scenario import parse_scenario
    >>> scenario = parse_scenario({"uavs": [{"id": 1, "east_m": 0, "north_m": 0, "heading_deg": 0}],
    ...     "mother": {"route": {"start": {"east_m": 0, "north_m": -3000, "heading_deg": 0},
    ...                          "segments": [{"kind": "line", "length_m": 6000}]}}})
    >>> with SimulatorProcess(SimConfig(scenario, link_urls=("udpin:127.0.0.1:0",), speedup=0.0)) as process:
    ...     process.port_of(1) > 0 and process.mother_system_id
    250
    """

    def __init__(self, config: SimConfig):
        self._simulator = Simulator(config)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._snapshots = self._simulator.snapshots()
        self._events: tuple[RecoveryEvent, ...] = ()
        self._counters = self._simulator.counters()
        self._time_s = 0.0
        self.statistics: RunStatistics | None = None
        self.error: BaseException | None = None

    def addresses(self) -> list[LinkAddress]:
        return self._simulator.addresses()

    def port_of(self, system_id: int) -> int:
        for address in self.addresses():
            if system_id in address.system_ids:
                return address.port
        raise KeyError(f"no link serves system id {system_id}")

    @property
    def mother_system_id(self) -> int:
        """The first mother's system id (the only mother's, with one)."""
        return self._simulator.mother.system_id

    @property
    def mother_system_ids(self) -> tuple[int, ...]:
        """Every mother's system id, in the scenario's order."""
        return tuple(mother.system_id for mother in self._simulator.mothers)

    def start(self) -> SimulatorProcess:
        """Start flying on a daemon thread; call once. Returns immediately.

        Returns
        -------
        SimulatorProcess
            This process, so that `SimulatorProcess(config).start()` can be kept in one name.

        Raises
        ------
        RuntimeError
            The thread cannot be started (threading's own error, e.g. no resources for a new thread).

        Examples
        --------
        >>> from sim.config import SimConfig
        >>> from sim.scenario import parse_scenario
        >>> scenario = parse_scenario({"uavs": [{"id": 1, "east_m": 0, "north_m": 0, "heading_deg": 0}],
        ...     "mother": {"route": {"start": {"east_m": 0, "north_m": -3000, "heading_deg": 0},
        ...                          "segments": [{"kind": "line", "length_m": 6000}]}}})
        >>> process = SimulatorProcess(SimConfig(scenario, link_urls=("udpin:127.0.0.1:0",))).start()
        >>> process.is_running()
        True
        >>> process.stop()
        """
        self._thread = threading.Thread(target=self._run, name="sitl-simulator", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            self.statistics = self._simulator.run(self._stop, on_progress=self._publish)
        except BaseException as error:  # surfaced to the owner by stop()/error, never lost
            self.error = error
        finally:
            self._simulator.close()

    def _publish(self, simulator: Simulator) -> None:
        snapshots = simulator.snapshots()
        events = tuple(simulator.recovery.events)
        counters = simulator.counters()
        with self._lock:
            self._snapshots, self._events, self._counters = snapshots, events, counters
            self._time_s = simulator.time_s

    def snapshot(self, system_id: int) -> AircraftSnapshot:
        with self._lock:
            return self._snapshots[system_id]

    def events(self) -> tuple[RecoveryEvent, ...]:
        with self._lock:
            return self._events

    def counters(self) -> InputCounters:
        with self._lock:
            return self._counters

    @property
    def sim_time_s(self) -> float:
        with self._lock:
            return self._time_s

    def is_running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self, timeout_s: float = 5.0) -> None:
        """End the run and close the sockets; report a failure of the flying thread. Safe to call twice.

        Parameters
        ----------
        timeout_s : float
            How long to wait, in wall seconds, for the thread to finish its pass (it closes the sockets
            itself); a thread still busy after that is left to end on its own (it is a daemon).

        Returns
        -------
        None

        Raises
        ------
        RuntimeError
            The flying thread failed; the original error is its cause (``__cause__``).

        Examples
        --------
        >>> from sim.config import SimConfig
        >>> from sim.scenario import parse_scenario
        >>> scenario = parse_scenario({"uavs": [{"id": 1, "east_m": 0, "north_m": 0, "heading_deg": 0}],
        ...     "mother": {"route": {"start": {"east_m": 0, "north_m": -3000, "heading_deg": 0},
        ...                          "segments": [{"kind": "line", "length_m": 6000}]}}})
        >>> process = SimulatorProcess(SimConfig(scenario, link_urls=("udpin:127.0.0.1:0",), speedup=0.0)).start()
        >>> process.stop()
        >>> process.is_running(), process.statistics is not None
        (False, True)
        """
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        else:
            self._simulator.close()
        if self.error is not None:
            raise RuntimeError(f"simulator thread failed: {self.error!r}") from self.error

    def __enter__(self) -> SimulatorProcess:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


def run_simulator(
    config: SimConfig, stop: threading.Event | None = None, on_progress: Callable[[Simulator], None] | None = None
) -> RunStatistics:
    """Fly a simulator in this thread until `stop` is set or duration_s has passed, then close its sockets.

    `Simulator`, `run` and `close` in one call, for a caller that only waits for the end.

    Parameters
    ----------
    config : SimConfig
        The scenario and the simulator's settings (see `Simulator`).
    stop : threading.Event, optional
        Set it (from another thread or a signal handler) to end the run; without one it ends at duration_s,
        or never.
    on_progress : callable, optional
        Called with the simulator about every 50 ms of wall time, and once at the end.

    Returns
    -------
    RunStatistics
        Simulated and wall time, steps taken, frames sent, and the achieved speedup.

    Raises
    ------
    ConfigError
        A MAVLink URL is malformed or its address cannot be bound (the message names it).

    Examples
    --------
    >>> from sim.config import SimConfig
    >>> from sim.scenario import parse_scenario
    >>> scenario = parse_scenario({"uavs": [{"id": 1, "east_m": 0, "north_m": 0, "heading_deg": 0}],
    ...     "mother": {"route": {"start": {"east_m": 0, "north_m": -3000, "heading_deg": 0},
    ...                          "segments": [{"kind": "line", "length_m": 6000}]}}})
    >>> run_simulator(SimConfig(scenario, link_urls=("udpin:127.0.0.1:0",), speedup=0.0, duration_s=2.0)).steps
    20
    """
    simulator = Simulator(config)
    try:
        return simulator.run(stop or threading.Event(), on_progress)
    finally:
        simulator.close()
