"""The seam between an aircraft's mode logic (sim.aircraft) and its flight dynamics.

An Aircraft asks its Navigator (or its LOITER circle) for a NavCommand and hands it to its Dynamics, which
flies it and reports a KinematicState in the local plane: east, north, up, course, speed. Two kinds:

- `kinematic` (KinematicDynamics, the default): the curvature-bounded unicycle of sim.kinematics, flying the
  command's turn rate in the air mass (sim.wind); the simulator's behaviour before dynamics existed, bit for bit.
- `jsbsim` (sim.jsbsim_dynamics.JsbsimDynamics): a JSBSim six-degree-of-freedom model flown by an
  ArduPlane-like autopilot (sim.autopilot) that tracks the command's path.
"""

from __future__ import annotations

from typing import Protocol

from sim.kinematics import KinematicState, VehicleLimits, step, with_speed, with_wind
from sim.navigator import NavCommand
from sim.wind import WindVelocity

DYNAMICS_KINEMATIC = "kinematic"
DYNAMICS_JSBSIM = "jsbsim"
DYNAMICS_MODELS = (DYNAMICS_KINEMATIC, DYNAMICS_JSBSIM)


class Dynamics(Protocol):
    """What flies an aircraft: the commands in, its state in the local plane out."""

    @property
    def state(self) -> KinematicState:
        """Where the aircraft is now (course and ground speed in `heading_rad` and `speed_m_s`)."""
        ...

    @property
    def command_period_s(self) -> float | None:
        """How often it wants a new command: None for 'exactly where each leg ends' (the kinematic model, which
        integrates a leg's arc exactly), else a period (an autopilot's navigation rate)."""
        ...

    def fly(self, command: NavCommand, dt_s: float) -> KinematicState:
        """Fly the command for dt_s; the new state."""
        ...

    def set_speed(self, speed_m_s: float) -> None:
        """Fly at this (already validated) speed from now on."""
        ...

    def place(self, state: KinematicState) -> None:
        """Put the aircraft at this state (a captured UAV riding on its mother: it is not flown any more)."""
        ...

    def sense_wind(self, wind: WindVelocity) -> None:
        """The wind where the aircraft is now (an ideal estimator's), for the steps that follow."""
        ...


class KinematicDynamics:
    """The curvature-bounded unicycle: turns at the commanded rate (clamped to the limits), climbs at a bounded
    rate, changes speed at once."""

    command_period_s: float | None = None

    def __init__(self, initial_state: KinematicState, limits: VehicleLimits):
        self._state = initial_state
        self.limits = limits

    @property
    def state(self) -> KinematicState:
        return self._state

    def fly(self, command: NavCommand, dt_s: float) -> KinematicState:
        """Fly the command for dt_s in the wind the state carries (the last sense_wind's)."""
        state = self._state
        wind = WindVelocity(state.wind_east_m_s, state.wind_north_m_s)
        self._state = step(state, command.turn_rate_rad_s, command.target_up_m, self.limits, dt_s, wind)
        return self._state

    def set_speed(self, speed_m_s: float) -> None:
        self._state = with_speed(self._state, speed_m_s)

    def place(self, state: KinematicState) -> None:
        self._state = state

    def sense_wind(self, wind: WindVelocity) -> None:
        """The state carries it: the guidance crabs for it and the next steps fly in it (sim.kinematics)."""
        self._state = with_wind(self._state, wind)
