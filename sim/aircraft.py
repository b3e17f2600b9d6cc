"""One simulated aircraft: kinematic state, flight mode, navigator, and recovery status.

No I/O here. The MAVLink side reads snapshots and drains events; the stepping loop calls step().
Modes (ArduPlane numbering, so ground stations show familiar names): AUTO flies the mission (and
holds course when there is none or it is finished); CRUISE holds the current heading; LOITER circles
clockwise, at the default loiter radius, on a circle through the point where it was entered (how
MAVSDK pauses an ArduPilot mission). A captured UAV no longer flies: it is carried by the mother
aircraft, disarmed, and reports so.

Speed: an airspeed (DO_CHANGE_SPEED param1 = 0) is flown as it is; a ground speed (param1 = 1, outside the
ArduPilot storage mode) is held in every mode until the next speed change: before each step, and each leg of it,
the airspeed is set to what makes good that speed along the course in the wind sensed there (an ideal wind
estimate, sim.kinematics.airspeed_for_ground_speed_m_s). In calm air the two are the same, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.autopilot_path import CirclePath
from sim.dynamics import Dynamics, KinematicDynamics
from sim.guidance import circle_turn_rate
from sim.kinematics import KinematicState, VehicleLimits, airspeed_for_ground_speed_m_s, commandable_speed
from sim.navigator import (
    REACHED_TOLERANCE_M,
    NavCommand,
    Navigator,
    NavigatorEvent,
    NavigatorMessage,
    SpeedChanged,
)
from sim.wind import NO_WIND, WindField

MODE_CRUISE = 7  # ArduPlane custom_mode numbers
MODE_AUTO = 10
MODE_LOITER = 12
MODE_NAMES = {MODE_CRUISE: "CRUISE", MODE_AUTO: "AUTO", MODE_LOITER: "LOITER"}

ROLE_UAV = "uav"
ROLE_MOTHER = "mother"
# In AUTO a step is split where a leg of the mission ends (sim.navigator: NavCommand.leg_remaining_s), so the next
# leg starts at its junction. Several short legs may end within one step; beyond this many, the last flies the rest.
_MAX_LEGS_PER_STEP = 8


@dataclass(frozen=True, slots=True)
class AircraftSnapshot:
    system_id: int
    role: str
    time_s: float
    state: KinematicState
    mode: int
    armed: bool
    captured: bool
    current_seq: int
    mission_count: int
    mission_finished: bool


class Aircraft:
    def __init__(
        self,
        system_id: int,
        role: str,
        initial_state: KinematicState,
        limits: VehicleLimits,
        navigator: Navigator,
        mode: int = MODE_AUTO,
        dynamics: Dynamics | None = None,
        wind: WindField = NO_WIND,
    ):
        """`dynamics` flies it (sim.dynamics): by default the kinematic model from initial_state and limits; a
        given one starts from its own state (initial_state is then unused)."""
        self.system_id = system_id
        self.role = role
        self.dynamics: Dynamics = dynamics if dynamics is not None else KinematicDynamics(initial_state, limits)
        self.limits = limits
        self.navigator = navigator
        self.mode = mode
        self.wind = wind  # the air mass it flies in (sim.wind): the same field for every aircraft of a simulation
        self.captured = False
        self.capture_report: str | None = None  # the STATUSTEXT saying so, once captured
        self.time_s = 0.0
        self._events: list[NavigatorEvent] = []
        self._loiter_centre: tuple[float, float] | None = None
        self._held_ground_speed_m_s: float | None = None  # a ground speed to hold, not an airspeed

    @property
    def state(self) -> KinematicState:
        return self.dynamics.state

    @property
    def armed(self) -> bool:
        return not self.captured

    def step(self, dt_s: float, time_s: float) -> None:
        """Advance from time_s to time_s + dt_s."""
        if self.captured:
            self.time_s = time_s + dt_s
            return
        self._sense_wind(time_s)
        if self.mode == MODE_AUTO:
            self._step_auto(dt_s, time_s)
            return
        if self.mode == MODE_LOITER:
            assert self._loiter_centre is not None, "LOITER is entered through set_mode, which places the circle"
            centre_east, centre_north = self._loiter_centre
            command = NavCommand(
                circle_turn_rate(
                    self.state,
                    centre_east,
                    centre_north,
                    self._loiter_radius_m,
                    True,
                    self.limits,
                    self.navigator.tuning,
                ),
                self.state.up_m,
                path=CirclePath(centre_east, centre_north, self._loiter_radius_m, True),
            )
        else:
            command = NavCommand(0.0, self.state.up_m)
        self.dynamics.fly(command, dt_s)
        self.time_s = time_s + dt_s

    def _sense_wind(self, time_s: float) -> None:
        """Tell the dynamics the wind here and now, as an ideal wind estimator would (sim.dynamics: the kinematic
        model flies the step in it, taken constant over the step), and set the airspeed that holds a held ground
        speed in it. Calm air leaves the state as it is."""
        if not self.wind.is_calm:
            self.dynamics.sense_wind(self.wind.at(time_s, self.state.east_m, self.state.north_m))
            self._fly_held_ground_speed()

    def _fly_held_ground_speed(self) -> None:
        """Set the airspeed that makes good the held ground speed in the wind the state carries, if one is held
        (in calm air the airspeed already is it)."""
        if self._held_ground_speed_m_s is None or self.wind.is_calm:
            return
        airspeed_m_s = airspeed_for_ground_speed_m_s(self.state, self._held_ground_speed_m_s)
        if commandable_speed(airspeed_m_s):
            self.dynamics.set_speed(airspeed_m_s)

    def _step_auto(self, dt_s: float, time_s: float) -> None:
        period_s = self.dynamics.command_period_s
        if period_s is None:
            self._step_auto_to_junctions(dt_s, time_s)
        else:
            self._step_auto_sampled(dt_s, time_s, period_s)

    def _step_auto_sampled(self, dt_s: float, time_s: float, period_s: float) -> None:
        """Fly the mission for dt_s with a new command every period_s or so (an autopilot's navigation rate:
        its own lateral guidance turns into the next leg, as ArduPlane's does)."""
        parts = max(1, round(dt_s / period_s))
        part_s = dt_s / parts
        for index in range(parts):
            command = self.navigator.command(self.state, time_s + index * part_s)
            self._take_navigator_events()
            self.dynamics.fly(command, part_s)
        self.time_s = time_s + dt_s

    def _take_navigator_events(self) -> None:
        for event in self.navigator.drain_events():
            if isinstance(event, SpeedChanged):
                self.set_speed(event.speed_m_s, over_ground=event.over_ground)
            self._events.append(event)

    def _step_auto_to_junctions(self, dt_s: float, time_s: float) -> None:
        """Fly the mission for dt_s: each command until its leg ends, then the next leg's from there. A split
        shorter than the navigator's tolerance on reaching a leg's end is not made: the leg is done there."""
        left_s = dt_s
        for leg_index in range(_MAX_LEGS_PER_STEP):
            if leg_index > 0:
                self._sense_wind(time_s + dt_s - left_s)
            command = self.navigator.command(self.state, time_s + dt_s - left_s)
            self._take_navigator_events()
            remaining_s = command.leg_remaining_s
            split = (
                leg_index < _MAX_LEGS_PER_STEP - 1
                and remaining_s < left_s
                and remaining_s * self.state.speed_m_s > REACHED_TOLERANCE_M
            )
            part_s = remaining_s if split else left_s
            self.dynamics.fly(command, part_s)
            if not split:
                break
            left_s -= part_s
        self.time_s = time_s + dt_s

    def set_mode(self, mode: int) -> bool:
        if mode not in MODE_NAMES or self.captured:
            return False
        if mode != self.mode:
            if mode == MODE_LOITER:
                # Clockwise circle whose centre is abeam to the right: the vehicle is on it already.
                radius = self._loiter_radius_m
                heading = self.state.heading_rad
                self._loiter_centre = (
                    self.state.east_m + radius * math.sin(heading),
                    self.state.north_m - radius * math.cos(heading),
                )
            self.mode = mode
            self._events.append(NavigatorMessage(f"Mode {MODE_NAMES[mode]}"))
        return True

    def resume_auto(self) -> bool:
        """Back to AUTO, restarting the current item from where the vehicle is, as ArduPilot does when AUTO is
        re-entered (its next leg starts at its position); False (no change) for a captured UAV."""
        if not self.set_mode(MODE_AUTO):
            return False
        navigator = self.navigator
        if navigator.has_mission and not navigator.finished:
            navigator.set_current(navigator.current_seq)
        return True

    @property
    def _loiter_radius_m(self) -> float:
        return max(self.navigator.default_loiter_radius_m, self.limits.min_turn_radius_m)

    def set_speed(self, speed_m_s: float, over_ground: bool = False) -> bool:
        """Fly at this airspeed, or hold this ground speed (over_ground), from now on; False (and no change) for a
        speed no command may set."""
        if not commandable_speed(speed_m_s):
            return False
        self._held_ground_speed_m_s = float(speed_m_s) if over_ground else None
        self.dynamics.set_speed(float(speed_m_s))
        self._fly_held_ground_speed()
        return True

    def capture_by(self, mother_state: KinematicState, report: str) -> None:
        """Captured: it rides on the mother from now on, and says so (`report`, a STATUSTEXT the link repeats)."""
        self.captured = True
        self.capture_report = report
        self.carry_with(mother_state)
        self._events.append(NavigatorMessage(report, severity=5))

    def carry_with(self, mother_state: KinematicState) -> None:
        """A captured UAV rides on the mother aircraft."""
        self.dynamics.place(
            KinematicState(mother_state.east_m, mother_state.north_m, mother_state.heading_rad, 0.0, mother_state.up_m)
        )

    def drain_events(self) -> list[NavigatorEvent]:
        events = self._events + self.navigator.drain_events()
        self._events = []
        return events

    def snapshot(self) -> AircraftSnapshot:
        return AircraftSnapshot(
            self.system_id,
            self.role,
            self.time_s,
            self.state,
            self.mode,
            self.armed,
            self.captured,
            self.navigator.current_seq,
            len(self.navigator.mission),
            self.navigator.finished,
        )
