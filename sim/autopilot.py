"""An ArduPlane-like autopilot for a six-degree-of-freedom airframe: path in, control surfaces out.

Two rates, as on ArduPlane: navigation (`navigate`, at the navigator's rate) turns the path of the current leg
into a bank angle; control (`control`, at the flight-dynamics rate) flies that bank, the altitude and the
airspeed with the control surfaces and the throttle.

- Lateral guidance: the nonlinear L1 law of Park, Deyst and How (AIAA 2004-4900) as ArduPilot's AP_L1_Control
  applies it: on a line, the lateral acceleration K V^2 / L1 sin(eta) towards a reference point L1 ahead on the
  track, with L1 = period * damping * V / pi, a capture angle bounded at 45 deg and a small cross-track
  integrator (off by default, see AutopilotGains); on a circle, a PD law on the radial error plus the
  centripetal acceleration of the circle, and, while outside it until the two agree, the L1 law along the
  tangent to it. The navigator (sim.navigator) still decides which leg is current; this only flies it.
- The bank limit comes from the vehicle's turn radius: the bank a coordinated turn at that radius needs at the
  commanded speed, plus a margin to correct errors with, never beyond the airframe's limit.
- Roll: PI on the bank error with roll-rate damping (aileron). Yaw: sideslip feedback (rudder), for coordinated
  turns. Pitch: altitude error to a climb rate, climb-rate error to a pitch angle (PI), pitch to elevator (PI with
  pitch-rate damping); the pitch needed in a bank (1/cos) is fed forward. Speed: PI on the airspeed error to the
  throttle, from the trimmed setting. A PID split of speed and height, not TECS: at constant altitude, where
  these missions fly, the two are equivalent.

Angles: bank positive right wing down, as JSBSim's phi; the local plane's course counter-clockwise from east.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.autopilot_path import CirclePath, FlightPath, LinePath

GRAVITY_M_S2 = 9.80665
# AP_L1_Control: the capture angle on a line is bounded at 45 deg (sin = 0.7071).
_MAX_SINE_CAPTURE = math.sqrt(0.5)
# Cross-track integration only close to the track (|Nu1| below 5 deg), bounded at 0.1 rad, as AP_L1_Control.
_XTRACK_I_BAND_RAD = math.radians(5.0)
_XTRACK_I_LIMIT_RAD = 0.1
# Within this fraction of L1 outside a circle, its own law flies (see Autopilot._circle).
_CIRCLE_BAND_L1 = 0.1


@dataclass(frozen=True, slots=True)
class AutopilotGains:
    """One airframe's tuning (sim.jsbsim_models holds each model's)."""

    l1_period_s: float = 20.0
    l1_damping: float = 0.75
    # ArduPlane's 0.02 integrates out an AHRS trim error; simulated sensors have none, and the integrator then only
    # slows each capture's convergence (a 1.5 m tail 30 s after a 50 m capture, against 0.04 m without).
    xtrack_i_gain: float = 0.0
    roll_p: float = 2.0  # aileron per rad of bank error
    roll_i: float = 0.3
    roll_d: float = 0.5  # aileron per rad/s of roll rate
    yaw_beta: float = -2.0  # rudder per rad of sideslip (this sign reduces the sideslip on both JSBSim models)
    climb_per_m: float = 0.2  # climb rate demanded per metre of altitude error (1/s)
    max_climb_m_s: float = 5.0
    pitch_per_climb: float = 0.01  # rad of pitch per m/s of climb-rate error
    pitch_climb_i: float = 0.005
    pitch_p: float = 3.0  # elevator per rad of pitch error (JSBSim: positive elevator pitches down)
    pitch_i: float = 1.0
    pitch_d: float = 1.0
    max_pitch_rad: float = math.radians(15.0)
    throttle_p: float = 0.1  # throttle per m/s of airspeed error
    throttle_i: float = 0.02


@dataclass(frozen=True, slots=True)
class SensedState:
    """What the autopilot reads from the airframe (its AHRS and GPS), in the local plane."""

    east_m: float
    north_m: float
    up_m: float
    ground_east_m_s: float
    ground_north_m_s: float
    climb_m_s: float
    airspeed_m_s: float
    roll_rad: float
    pitch_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    sideslip_rad: float


@dataclass(frozen=True, slots=True)
class ControlDemand:
    """Normalised control positions: aileron, elevator, rudder in [-1, 1], throttle in [0, 1]."""

    aileron: float
    elevator: float
    rudder: float
    throttle: float


@dataclass(frozen=True, slots=True)
class Trim:
    """The trimmed controls at the start (JSBSim's trim) and the pitch they fly level at."""

    throttle: float
    elevator: float
    pitch_rad: float


def _clamp(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


def bank_limit_rad(speed_m_s: float, turn_radius_m: float, margin_rad: float, airframe_limit_rad: float) -> float:
    """The bank the guidance may ask: that of a coordinated turn of this radius at this speed, plus a margin."""
    needed = math.atan(speed_m_s**2 / (GRAVITY_M_S2 * turn_radius_m))
    return min(needed + margin_rad, airframe_limit_rad)


class Autopilot:
    """Flies a path, an altitude and an airspeed on one airframe. Holds its integrators; no I/O."""

    def __init__(self, gains: AutopilotGains, trim: Trim, bank_limit: float, target_speed_m_s: float):
        self.gains = gains
        self.trim = trim
        self.bank_limit_rad = bank_limit
        self.target_speed_m_s = target_speed_m_s
        self.target_up_m: float | None = None
        self.bank_demand_rad = 0.0
        self.crosstrack_m = 0.0  # the last navigate()'s, for reporting: positive left of a line, outside a circle
        self._xtrack_i = 0.0
        self._hold_course_rad: float | None = None
        self._roll_i = 0.0
        self._climb_i = 0.0
        self._pitch_i = 0.0
        self._throttle_i = 0.0

    # -- navigation ----------------------------------------------------------------------------------------

    def navigate(self, sensed: SensedState, path: FlightPath | None, target_up_m: float, dt_s: float) -> None:
        """Set the bank demand for the path (None: hold the course flown when the path went away)."""
        self.target_up_m = target_up_m
        velocity = (sensed.ground_east_m_s, sensed.ground_north_m_s)
        ground_speed = max(math.hypot(*velocity), 1.0)
        l1_m = self.gains.l1_period_s * self.gains.l1_damping * ground_speed / math.pi
        if path is None:
            lateral = self._heading_hold(velocity, ground_speed)
        else:
            self._hold_course_rad = None
            if isinstance(path, LinePath):
                lateral = self._line(sensed, path, velocity, ground_speed, l1_m, dt_s)
            else:
                lateral = self._circle(sensed, path, velocity, ground_speed, l1_m)
        # A left (counter-clockwise) acceleration is a left bank: negative phi.
        bank = -math.atan(lateral / GRAVITY_M_S2)
        self.bank_demand_rad = _clamp(bank, -self.bank_limit_rad, self.bank_limit_rad)

    def _k_l1(self) -> float:
        return 4.0 * self.gains.l1_damping**2

    def _line(
        self,
        sensed: SensedState,
        path: LinePath,
        velocity: tuple[float, float],
        ground_speed: float,
        l1_m: float,
        dt_s: float,
    ) -> float:
        dx, dy = path.end_east_m - path.start_east_m, path.end_north_m - path.start_north_m
        length = math.hypot(dx, dy)
        if length < 1e-6:
            return 0.0
        ux, uy = dx / length, dy / length
        ax, ay = sensed.east_m - path.start_east_m, sensed.north_m - path.start_north_m
        left_m = ux * ay - uy * ax
        self.crosstrack_m = left_m
        # The velocity's angle to the track (positive: pointing left of it) and the angle to the L1 point.
        track_angle = math.atan2(ux * velocity[1] - uy * velocity[0], ux * velocity[0] + uy * velocity[1])
        to_l1 = -math.asin(_clamp(left_m / max(l1_m, 0.1), -_MAX_SINE_CAPTURE, _MAX_SINE_CAPTURE))
        if abs(to_l1) < _XTRACK_I_BAND_RAD:
            self._xtrack_i = _clamp(
                self._xtrack_i + to_l1 * self.gains.xtrack_i_gain * dt_s, -_XTRACK_I_LIMIT_RAD, _XTRACK_I_LIMIT_RAD
            )
        eta = _clamp(to_l1 + self._xtrack_i - track_angle, -0.5 * math.pi, 0.5 * math.pi)
        return self._k_l1() * ground_speed**2 / l1_m * math.sin(eta)

    def _circle(
        self, sensed: SensedState, path: CirclePath, velocity: tuple[float, float], ground_speed: float, l1_m: float
    ) -> float:
        direction = -1.0 if path.clockwise else 1.0  # +1: counter-clockwise, a left turn
        rx, ry = sensed.east_m - path.centre_east_m, sensed.north_m - path.centre_north_m
        distance = math.hypot(rx, ry)
        if distance > 0.1:
            ux, uy = rx / distance, ry / distance
        else:
            ux, uy = velocity[0] / ground_speed, velocity[1] / ground_speed
        outward_m_s = ux * velocity[0] + uy * velocity[1]
        tangential_m_s = direction * (ux * velocity[1] - uy * velocity[0])
        error_m = distance - path.radius_m
        self.crosstrack_m = error_m
        omega = 2.0 * math.pi / self.gains.l1_period_s
        # PD on the radial error (towards the centre) plus the circle's own centripetal acceleration.
        pd = error_m * omega**2 + outward_m_s * 2.0 * self.gains.l1_damping * omega
        if outward_m_s > 0.0 and tangential_m_s < 0.0:
            pd = max(pd, 0.0)  # flying the wrong way round: let the centripetal term turn it, not the PD
        centripetal = tangential_m_s**2 / max(0.5 * path.radius_m, distance)
        on_circle = direction * (pd + centripetal)
        # Capture from outside: the L1 law along the tangent from the vehicle to the circle (ArduPilot aims at the
        # centre, right for loiters smaller than L1; a 2 km circle entered radially is overshot by 500 m), until
        # the circle's own command asks for more turn.
        course = math.atan2(velocity[1], velocity[0])
        tangent = math.atan2(-uy, -ux) - direction * math.asin(min(path.radius_m / max(distance, 1e-6), 1.0))
        to_tangent = math.remainder(tangent - course, 2.0 * math.pi)
        capture = self._k_l1() * ground_speed**2 / l1_m * math.sin(_clamp(to_tangent, -0.5 * math.pi, 0.5 * math.pi))
        # Along a tangent both commands ask for nearly the same turn: the capture could hold a steady 11 m off the
        # circle, so the circle's law takes over within a tenth of L1 of it whatever they ask.
        if error_m > _CIRCLE_BAND_L1 * l1_m and direction * capture < direction * on_circle:
            return capture
        return on_circle

    def _heading_hold(self, velocity: tuple[float, float], ground_speed: float) -> float:
        course = math.atan2(velocity[1], velocity[0])
        if self._hold_course_rad is None:
            self._hold_course_rad = course
        error = math.remainder(self._hold_course_rad - course, 2.0 * math.pi)
        omega = math.sqrt(2.0) * math.pi / self.gains.l1_period_s
        return 2.0 * math.sin(_clamp(error, -0.5 * math.pi, 0.5 * math.pi)) * ground_speed * omega

    # -- control -------------------------------------------------------------------------------------------

    def control(self, sensed: SensedState, dt_s: float) -> ControlDemand:
        """The control positions for now, from the last navigate()'s demands."""
        gains = self.gains
        target_up_m = sensed.up_m if self.target_up_m is None else self.target_up_m
        # Roll.
        roll_error = self.bank_demand_rad - sensed.roll_rad
        self._roll_i = _clamp(self._roll_i + gains.roll_i * roll_error * dt_s, -0.2, 0.2)
        aileron = gains.roll_p * roll_error + self._roll_i - gains.roll_d * sensed.roll_rate_rad_s
        rudder = gains.yaw_beta * sensed.sideslip_rad
        # Height: altitude error -> climb rate -> pitch -> elevator.
        climb_limit = gains.max_climb_m_s
        climb_demand = _clamp(gains.climb_per_m * (target_up_m - sensed.up_m), -climb_limit, climb_limit)
        climb_error = climb_demand - sensed.climb_m_s
        self._climb_i = _clamp(self._climb_i + gains.pitch_climb_i * climb_error * dt_s, -0.1, 0.1)
        bank_lift = (1.0 / max(math.cos(sensed.roll_rad), 0.5) - 1.0) * max(self.trim.pitch_rad, 0.02)
        pitch_demand = _clamp(
            self.trim.pitch_rad + bank_lift + gains.pitch_per_climb * climb_error + self._climb_i,
            -gains.max_pitch_rad,
            gains.max_pitch_rad,
        )
        pitch_error = pitch_demand - sensed.pitch_rad
        self._pitch_i = _clamp(self._pitch_i + gains.pitch_i * pitch_error * dt_s, -0.3, 0.3)
        elevator = (
            self.trim.elevator
            - (gains.pitch_p * pitch_error + self._pitch_i)
            + gains.pitch_d * (sensed.pitch_rate_rad_s)
        )
        # Speed.
        speed_error = self.target_speed_m_s - sensed.airspeed_m_s
        throttle = self.trim.throttle + gains.throttle_p * speed_error + self._throttle_i
        # No integration while the throttle is saturated the same way (anti-windup): a 20 m/s speed change then
        # overshoots by 0.3 m/s, not 5.
        if 0.0 < throttle < 1.0 or (throttle >= 1.0) != (speed_error > 0.0):
            self._throttle_i = _clamp(self._throttle_i + gains.throttle_i * speed_error * dt_s, -1.0, 1.0)
        return ControlDemand(
            _clamp(aileron, -1.0, 1.0), _clamp(elevator, -1.0, 1.0), _clamp(rudder, -1.0, 1.0), _clamp(throttle, 0, 1)
        )
