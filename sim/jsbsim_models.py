"""The JSBSim airframes the simulator flies, what each can fly, and the check that refuses what it cannot.

Pure data and arithmetic (no jsbsim import), so a configuration is checked before any model is loaded.

- UAVs: JSBSim's T-37 (Cessna T-37 "Tweet", a 2.2 t twin-jet trainer; aerodynamics from Roskam, Airplane Flight
  Dynamics, Part I). The wheel's only small jet: the others are fighters or airliners that fly 100 m/s near
  their stall (the T-38 needs 11 deg of angle of attack there) or turboprops whose engines the trim cannot
  start. At 100 m/s it trims at 1.5 deg of angle of attack and 72% throttle, in the middle of its envelope
  (trimmed level from 50 to 140 m/s at the simulator's air altitude), and a 2 km turn's 27 deg of bank is well
  inside an autopilot's usual 45 deg. Limits: it is four times a Gremlins X-61A's mass and slower to roll; its
  speed range here is 65-130 m/s (margins kept to the trimmed range), bank 45 deg.
- Mothers: JSBSim's C-130 (Lockheed C-130 Hercules, the aircraft that recovers Gremlins), with one correction:
  its file drives its four propellers with T56 turbojet thrust tables (a `turbine_engine`), which the propeller
  reads as a power of a few horsepower, so as shipped it cannot hold level flight at any speed. The simulator
  loads it with `direct` thrusters instead (the T56 tables' thrust applied as is; aerodynamics, mass and
  geometry untouched). Limits: it then trims level from 70 to 155 m/s at the air altitude, 150 m/s at 94%
  throttle; range 80-152 m/s here, bank 35 deg (a transport's usual autopilot limit).

All fly in air AIR_BASE_ALTITUDE_M above the scenario's altitudes (the C-130 cannot reach 150 m/s near sea level:
its tables top out at 148 m/s there); positions, altitudes and MAVLink are unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sim.autopilot import GRAVITY_M_S2, AutopilotGains
from sim.errors import ConfigError

# The air the JSBSim models fly in is that of this many metres above the scenario's own altitudes (MSL).
AIR_BASE_ALTITUDE_M = 3000.0
# The bank the guidance keeps in hand beyond what the tightest turn needs (sim.autopilot.bank_limit_rad); a
# scenario whose turns need more than the airframe's limit less this margin is refused.
BANK_MARGIN_DEG = 10.0


class DynamicsEnvelopeError(ConfigError):
    """The scenario asks a JSBSim model for a speed or a turn it cannot fly (or its trim fails)."""


@dataclass(frozen=True, slots=True)
class JsbsimModel:
    """One JSBSim airframe as the simulator flies it."""

    name: str  # its directory in the jsbsim wheel's aircraft/
    description: str
    min_speed_m_s: float
    max_speed_m_s: float
    max_bank_deg: float
    gains: AutopilotGains = field(default_factory=AutopilotGains)
    # Fly it with `direct` thrusters in place of this thruster file (the C-130's, see the module docstring).
    direct_thrust_replaces: str | None = None

    def check(self, role: str, speed_m_s: float, turn_radius_m: float | None) -> None:
        """Refuse (DynamicsEnvelopeError) a speed outside the envelope, or a turn of this radius at this speed
        that needs more bank than the airframe's limit less BANK_MARGIN_DEG; None: no turns to fly."""
        if not self.min_speed_m_s <= speed_m_s <= self.max_speed_m_s:
            raise DynamicsEnvelopeError(
                f"{role} speed {speed_m_s} m/s is outside the JSBSim {self.name}'s envelope "
                f"({self.min_speed_m_s:g}-{self.max_speed_m_s:g} m/s): change the scenario's speed or use "
                "--dynamics kinematic"
            )
        if turn_radius_m is None:
            return
        self._check_bank(role, speed_m_s, turn_radius_m)

    def check_ground_speed_hold(self, role: str, ground_speed_m_s: float, wind_m_s: float) -> None:
        """Refuse (DynamicsEnvelopeError) holding this ground speed in a steady wind of this speed when the airspeed
        it takes, from ground speed less wind (downwind) to ground speed plus wind (upwind), leaves the envelope."""
        slowest_m_s, fastest_m_s = ground_speed_m_s - wind_m_s, ground_speed_m_s + wind_m_s
        if slowest_m_s < self.min_speed_m_s or fastest_m_s > self.max_speed_m_s:
            raise DynamicsEnvelopeError(
                f"{role} holding {ground_speed_m_s:g} m/s over the ground in a {wind_m_s:g} m/s wind needs "
                f"{slowest_m_s:g} to {fastest_m_s:g} m/s of airspeed, outside the JSBSim {self.name}'s envelope "
                f"({self.min_speed_m_s:g}-{self.max_speed_m_s:g} m/s): hold the airspeed (wind.mother_speed_type "
                "airspeed), slow down, or use --dynamics kinematic"
            )

    def _check_bank(self, role: str, speed_m_s: float, turn_radius_m: float) -> None:
        bank_deg = math.degrees(math.atan(speed_m_s**2 / (GRAVITY_M_S2 * turn_radius_m)))
        allowed_deg = self.max_bank_deg - BANK_MARGIN_DEG
        if bank_deg > allowed_deg:
            tightest_radius_m = speed_m_s**2 / (GRAVITY_M_S2 * math.tan(math.radians(allowed_deg)))
            raise DynamicsEnvelopeError(
                f"{role} turn radius {turn_radius_m:.0f} m at {speed_m_s} m/s needs {bank_deg:.1f} deg of bank; the "
                f"JSBSim {self.name} flies at most {allowed_deg:g} deg ({self.max_bank_deg:g} deg less a "
                f"{BANK_MARGIN_DEG:g} deg margin): use a turn radius of at least {tightest_radius_m:.0f} m at this "
                "speed"
            )


UAV_MODEL = JsbsimModel(
    name="T37",
    description="Cessna T-37 twin-jet trainer",
    min_speed_m_s=65.0,
    max_speed_m_s=130.0,
    max_bank_deg=45.0,
    gains=AutopilotGains(),
)
MOTHER_MODEL = JsbsimModel(
    name="C130",
    description="Lockheed C-130 Hercules, direct thrust",
    min_speed_m_s=80.0,
    max_speed_m_s=152.0,
    max_bank_deg=35.0,
    # A heavy transport rolls slowly: twice the roll gain and damping (the defaults oscillate +-7 deg, +-8 m).
    gains=AutopilotGains(roll_p=4.0, roll_d=1.0),
    direct_thrust_replaces="t56_prop",
)
