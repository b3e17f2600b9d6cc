"""JSBSim six-degree-of-freedom dynamics behind the sim.dynamics seam, flown by sim.autopilot.

Each aircraft is its own FGFDMExec at JSBSim's usual 120 Hz, trimmed at start (JSBSim's trim) on the
scenario's heading, speed and altitude, gear up. The navigator's command (its leg's path and altitude) is taken
at NAVIGATION_RATE_HZ, as ArduPlane's navigation runs slower than its attitude loops; the control loops run at
every JSBSim step.

The local plane: JSBSim flies at latitude and longitude 0 (where its north-east-down axes and the plane's agree
best), and the position in the plane is its ground velocity integrated (trapezoidal) from the start, so a
straight path in the plane is one the aircraft flies straight, as in the kinematic model. Altitude: JSBSim's
above AIR_BASE_ALTITUDE_M (sim.jsbsim_models). The state reported is air-relative, as sim.kinematics defines
it: the horizontal air velocity's direction and magnitude in `heading_rad` and `speed_m_s`, the wind in
`wind_east_m_s` and `wind_north_m_s`, so that its ground velocity (air velocity + wind) is JSBSim's; in calm air,
the ground track and ground speed.

Wind: the scenario's sim.wind.WindField, sampled at the aircraft's position and time at each navigation step
and set on JSBSim's atmosphere/wind-east-fps and wind-north-fps (constant until the next); the airspeed held is
the commanded speed, so the ground speed is what the wind makes of it. The autopilot's L1 guidance works on the
ground velocity, as ArduPlane's does, so it needs no wind estimate: it crabs by itself.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import jsbsim

from sim.autopilot import Autopilot, SensedState, Trim, bank_limit_rad
from sim.jsbsim_models import AIR_BASE_ALTITUDE_M, BANK_MARGIN_DEG, DynamicsEnvelopeError, JsbsimModel
from sim.kinematics import KinematicState, VehicleLimits
from sim.navigator import NavCommand
from sim.wind import CALM, WindField, WindVelocity

JSBSIM_RATE_HZ = 120.0
NAVIGATION_RATE_HZ = 30.0
_FT = 0.3048


def _load(model: JsbsimModel) -> jsbsim.FGFDMExec:
    root = Path(jsbsim.get_default_root_dir())
    # JSBSim prints a banner and its trim's progress on stdout, where `recovery sim` writes its JSON lines. Its
    # debug level is a static of the library (FGJSBBase::debug_lvl): quiet for every model of the process.
    jsbsim.FGJSBBase().debug_lvl = 0
    fdm = jsbsim.FGFDMExec(str(root))
    fdm.set_debug_level(0)
    if model.direct_thrust_replaces is None:
        loaded = fdm.load_model(model.name)
    else:
        # The corrected file exists only while JSBSim reads it (it reads every file at load time).
        text = (root / "aircraft" / model.name / f"{model.name}.xml").read_text()
        text = text.replace(f'thruster file="{model.direct_thrust_replaces}"', 'thruster file="direct"')
        with tempfile.TemporaryDirectory(prefix="jsbsim-aircraft-") as directory:
            (Path(directory) / model.name).mkdir()
            (Path(directory) / model.name / f"{model.name}.xml").write_text(text)
            loaded = fdm.load_model_with_paths(
                model.name, directory, os.fspath(root / "engine"), os.fspath(root / "systems")
            )
    if not loaded:
        raise DynamicsEnvelopeError(f"JSBSim could not load its {model.name} model from {root}")
    return fdm


class JsbsimDynamics:
    """One aircraft on a JSBSim model, flown by its own autopilot."""

    command_period_s: float | None = 1.0 / NAVIGATION_RATE_HZ

    def __init__(
        self,
        model: JsbsimModel,
        initial_state: KinematicState,
        limits: VehicleLimits,
        wind: WindField | None = None,
        role: str = "aircraft",
        time_s: float = 0.0,
    ):
        """Load and trim the model at the initial state (its heading, speed and altitude), at time_s of the
        simulation (when the wind field is sampled: an aircraft may join a running simulation).

        Raises
        ------
        DynamicsEnvelopeError
            The speed is outside the model's envelope, or JSBSim's trim fails there.
        """
        model.check(role, initial_state.speed_m_s, None)
        self.model = model
        self.wind = wind
        self._time_s = time_s
        fdm = _load(model)
        self._fdm = fdm
        fdm.set_dt(1.0 / JSBSIM_RATE_HZ)
        self._engines = fdm.get_propulsion().get_num_engines()
        self._wind = self._wind_at(initial_state.east_m, initial_state.north_m)
        fdm["atmosphere/wind-east-fps"] = self._wind.east_m_s / _FT
        fdm["atmosphere/wind-north-fps"] = self._wind.north_m_s / _FT
        fdm["ic/lat-geod-deg"] = 0.0
        fdm["ic/long-gc-deg"] = 0.0
        fdm["ic/h-sl-ft"] = (AIR_BASE_ALTITUDE_M + initial_state.up_m) / _FT
        fdm["ic/vt-fps"] = initial_state.speed_m_s / _FT
        fdm["ic/psi-true-deg"] = math.degrees(0.5 * math.pi - initial_state.heading_rad) % 360.0
        fdm["ic/gamma-deg"] = 0.0
        fdm["gear/gear-cmd-norm"] = 0.0
        fdm["gear/gear-pos-norm"] = 0.0
        if not fdm.run_ic():
            raise DynamicsEnvelopeError(f"JSBSim {model.name}: its initial conditions were refused")
        fdm["propulsion/set-running"] = -1
        try:
            fdm["simulation/do_simple_trim"] = 1
        except jsbsim.TrimFailureError as error:
            raise DynamicsEnvelopeError(
                f"JSBSim {model.name} cannot be trimmed level at {initial_state.speed_m_s} m/s "
                f"({AIR_BASE_ALTITUDE_M + initial_state.up_m:.0f} m): {error}"
            ) from error
        trim = Trim(fdm["fcs/throttle-cmd-norm"], fdm["fcs/elevator-cmd-norm"], fdm["attitude/theta-rad"])
        # JSBSim's trim sets the pitch trim; the autopilot flies the elevator on top of it.
        fdm["fcs/elevator-cmd-norm"] = 0.0
        trim = Trim(trim.throttle, 0.0, trim.pitch_rad)
        bank = bank_limit_rad(
            initial_state.speed_m_s,
            limits.min_turn_radius_m,
            math.radians(BANK_MARGIN_DEG),
            math.radians(model.max_bank_deg),
        )
        self._limits = limits
        self.autopilot = Autopilot(model.gains, trim, bank, initial_state.speed_m_s)
        self.autopilot.target_up_m = initial_state.up_m
        self._east_m, self._north_m = initial_state.east_m, initial_state.north_m
        self._carried = False
        self._state = self._read_state(None, 0.0)

    @property
    def state(self) -> KinematicState:
        return self._state

    def _wind_at(self, east_m: float, north_m: float) -> WindVelocity:
        if self.wind is None:
            return CALM
        return self.wind.at(self._time_s, east_m, north_m)

    def _sensed(self) -> SensedState:
        fdm = self._fdm
        return SensedState(
            self._east_m,
            self._north_m,
            fdm["position/h-sl-meters"] - AIR_BASE_ALTITUDE_M,
            fdm["velocities/v-east-fps"] * _FT,
            fdm["velocities/v-north-fps"] * _FT,
            -fdm["velocities/v-down-fps"] * _FT,
            fdm["velocities/vt-fps"] * _FT,
            fdm["attitude/phi-rad"],
            fdm["attitude/theta-rad"],
            fdm["velocities/p-rad_sec"],
            fdm["velocities/q-rad_sec"],
            fdm["aero/beta-rad"],
        )

    def _read_state(self, previous_heading_rad: float | None, dt_s: float) -> KinematicState:
        """The state now, in the wind of this navigation step; its turn rate is the (air-relative) heading's change
        since previous_heading_rad, dt_s ago."""
        fdm = self._fdm
        wind = self._wind
        # The horizontal air velocity: JSBSim's over the ground less the wind it flies in (exactly it in calm air).
        air_east_m_s = fdm["velocities/v-east-fps"] * _FT - wind.east_m_s
        air_north_m_s = fdm["velocities/v-north-fps"] * _FT - wind.north_m_s
        heading = math.atan2(air_north_m_s, air_east_m_s)
        turn_rate = 0.0
        if previous_heading_rad is not None and dt_s > 0:
            turn_rate = math.remainder(heading - previous_heading_rad, 2.0 * math.pi) / dt_s
        return KinematicState(
            self._east_m,
            self._north_m,
            heading,
            math.hypot(air_east_m_s, air_north_m_s),
            fdm["position/h-sl-meters"] - AIR_BASE_ALTITUDE_M,
            turn_rate,
            -fdm["velocities/v-down-fps"] * _FT,
            wind.east_m_s,
            wind.north_m_s,
        )

    def fly(self, command: NavCommand, dt_s: float) -> KinematicState:
        if self._carried:
            return self._state
        fdm = self._fdm
        steps = max(1, round(dt_s * JSBSIM_RATE_HZ))
        step_s = dt_s / steps
        if abs(fdm.get_delta_t() - step_s) > 1e-12:
            fdm.set_dt(step_s)
        self._wind = self._wind_at(self._east_m, self._north_m)
        fdm["atmosphere/wind-east-fps"] = self._wind.east_m_s / _FT
        fdm["atmosphere/wind-north-fps"] = self._wind.north_m_s / _FT
        autopilot = self.autopilot
        autopilot.navigate(self._sensed(), command.path, command.target_up_m, dt_s)
        engines = range(self._engines)
        for _ in range(steps):
            demand = autopilot.control(self._sensed(), step_s)
            fdm["fcs/aileron-cmd-norm"] = demand.aileron
            fdm["fcs/elevator-cmd-norm"] = demand.elevator
            fdm["fcs/rudder-cmd-norm"] = demand.rudder
            for engine in engines:
                fdm[f"fcs/throttle-cmd-norm[{engine}]"] = demand.throttle
            east_before = fdm["velocities/v-east-fps"] * _FT
            north_before = fdm["velocities/v-north-fps"] * _FT
            fdm.run()
            self._east_m += 0.5 * (east_before + fdm["velocities/v-east-fps"] * _FT) * step_s
            self._north_m += 0.5 * (north_before + fdm["velocities/v-north-fps"] * _FT) * step_s
        self._time_s += dt_s
        self._state = self._read_state(self._state.heading_rad, dt_s)
        return self._state

    def autopilot_airspeed_m_s(self) -> float:
        """The true airspeed the autopilot reads (the state's speed is the ground speed)."""
        return float(self._fdm["velocities/vt-fps"]) * _FT

    def set_speed(self, speed_m_s: float) -> None:
        """The airspeed to hold, kept inside the model's envelope (as ArduPlane keeps it in ARSPD_FBW_MIN..MAX)."""
        self.autopilot.target_speed_m_s = min(max(speed_m_s, self.model.min_speed_m_s), self.model.max_speed_m_s)

    def place(self, state: KinematicState) -> None:
        self._carried = True
        self._state = state

    def sense_wind(self, wind: WindVelocity) -> None:
        """Nothing to do: JSBSim samples its wind field itself, at each navigation step (see the module)."""
