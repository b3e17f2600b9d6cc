"""Simulator settings, with their documented defaults."""

from __future__ import annotations

from dataclasses import dataclass, field

from sim.ardupilot_storage import MISSION_STORAGE_VERBATIM, MISSION_STORAGES
from sim.dynamics import DYNAMICS_JSBSIM, DYNAMICS_KINEMATIC, DYNAMICS_MODELS
from sim.errors import ConfigError
from sim.faults import MotherReroute
from sim.lossy_link import LossSettings
from sim.mission_protocol import MissionTiming
from sim.recovery import DEFAULT_CAPTURE_RADIUS_M, DEFAULT_HEADING_TOLERANCE_DEG, DEFAULT_NEAR_MISS_RADIUS_M
from sim.route_mission import DEGENERATE_SEGMENT_M
from sim.scenario import SimScenario
from sim.vehicle_link import TelemetryRates

DEFAULT_LINK_URL = "udpin:127.0.0.1:14560"
DEFAULT_MOTHER_SYSTEM_ID = 250
# The simulated autopilots answer any ground station; the service uses system id 255 by convention.
DEFAULT_GCS_SYSTEM_ID = 255
# The vehicles' own minimum turn radius, as a fraction of the planner's R: a little tighter, so a
# planned path at exactly R leaves the guidance law some turn rate to correct errors with.
DEFAULT_TURN_RADIUS_FRACTION = 0.95
# Largest heading change per step (rad) allowed by step_s; keeps the guidance loop well inside stability.
MAX_TURN_PER_STEP_RAD = 0.1


@dataclass(frozen=True)
class SimConfig:
    scenario: SimScenario
    link_urls: tuple[str, ...] = (DEFAULT_LINK_URL,)
    # One udpin port per vehicle, BASE + index (UAVs in scenario order, then the mothers, then the UAVs that
    # join in flight, bound from the start); 0 = free ports.
    port_per_vehicle_base: int | None = None
    port_per_vehicle_host: str = "127.0.0.1"
    speedup: float = 1.0  # simulated seconds per wall second; 0 = as fast as possible
    step_s: float = 0.1
    duration_s: float | None = None  # simulated seconds; None = until stopped
    # The single `mother` block's system id. A scenario with `mothers` gives each hers: leave this at its default.
    mother_system_id: int = DEFAULT_MOTHER_SYSTEM_ID
    turn_radius_fraction: float = DEFAULT_TURN_RADIUS_FRACTION
    cruise_up_m: float = 100.0  # initial altitude above the origin
    default_loiter_radius_m: float | None = None  # None: the planner's turn radius
    capture_radius_m: float = DEFAULT_CAPTURE_RADIUS_M
    heading_tolerance_deg: float = DEFAULT_HEADING_TOLERANCE_DEG
    near_miss_radius_m: float = DEFAULT_NEAR_MISS_RADIUS_M
    event_log_path: str | None = None
    signing_key: bytes | None = None
    loss: LossSettings = field(default_factory=LossSettings)
    telemetry: TelemetryRates = field(default_factory=TelemetryRates)
    mission_timing: MissionTiming = field(default_factory=MissionTiming)
    start_utc_s: float | None = None  # SYSTEM_TIME at sim time 0; None = the wall clock at start
    # "verbatim": missions are stored as sent and flown from item 0. "ardupilot": the UAVs store them as
    # ArduPilot's AP_Mission does (home in item 0, packed loiter radii, ground speed as a minimum).
    mission_storage: str = MISSION_STORAGE_VERBATIM
    # What flies the aircraft (sim.dynamics): "kinematic" (the curvature-bounded model) or "jsbsim" (JSBSim's
    # T-37 for the UAVs and C-130 for the mothers, flown by sim.autopilot; needs the `jsbsim` extra).
    dynamics: str = DYNAMICS_KINEMATIC

    def __post_init__(self) -> None:
        if self.mission_storage not in MISSION_STORAGES:
            raise ConfigError(
                f"mission_storage must be one of {', '.join(MISSION_STORAGES)}, got {self.mission_storage!r}"
            )
        if self.dynamics not in DYNAMICS_MODELS:
            raise ConfigError(f"dynamics must be one of {', '.join(DYNAMICS_MODELS)}, got {self.dynamics!r}")
        if self.speedup < 0:
            raise ConfigError(f"speedup must be >= 0 (0 = as fast as possible), got {self.speedup}")
        if self.step_s <= 0:
            raise ConfigError(f"step_s must be positive, got {self.step_s}")
        if not 0 < self.turn_radius_fraction <= 1:
            raise ConfigError(f"turn_radius_fraction must be in (0, 1], got {self.turn_radius_fraction}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ConfigError(f"a MAVLink signing key is 32 bytes, got {len(self.signing_key)}")
        scenario = self.scenario
        if scenario.mothers_listed and self.mother_system_id != DEFAULT_MOTHER_SYSTEM_ID:
            raise ConfigError(
                f"mother system id {self.mother_system_id} set, but the scenario lists `mothers`, each with her "
                "own system_id: leave the setting at its default"
            )
        if not 1 <= self.mother_system_id <= 254:
            raise ConfigError(f"mother system id must be in 1..254, got {self.mother_system_id}")
        if not scenario.mothers_listed:
            # With `mothers`, sim.scenario has checked the ids the scenario gives.
            uav_ids = {start.uav_id for start in scenario.uavs}
            if self.mother_system_id in uav_ids:
                raise ConfigError(f"mother system id {self.mother_system_id} is also a UAV id; pick another")
            if self.mother_system_id in {start.uav_id for start in scenario.joined_uavs}:
                raise ConfigError(
                    f"mother system id {self.mother_system_id} is also the id of a UAV that joins in flight "
                    "(events uav_join); pick another"
                )
        mother_ids = self.mother_system_ids
        for event in scenario.events:
            if isinstance(event, MotherReroute) and event.system_id is not None and event.system_id not in mother_ids:
                raise ConfigError(
                    f"scenario {event.field}.system_id: no mother has system id {event.system_id} (the mothers': "
                    f"{', '.join(map(str, mother_ids))})"
                )
        checks = [("UAV", scenario.uav_speed_m_s, self.uav_turn_radius_m)]
        for mother, system_id, radius in zip(scenario.mothers, mother_ids, self.mother_turn_radii_m, strict=True):
            checks.append((f"mother {system_id}" if scenario.mothers_listed else "mother", mother.speed_m_s, radius))
        for name, speed, radius in checks:
            turn_per_step = speed / radius * self.step_s
            if turn_per_step > MAX_TURN_PER_STEP_RAD:
                raise ConfigError(
                    f"step_s={self.step_s} is too coarse for the {name} (speed {speed} m/s, turn "
                    f"radius {radius:.1f} m): use step_s <= {MAX_TURN_PER_STEP_RAD * radius / speed:.3f}"
                )
        if self.dynamics == DYNAMICS_JSBSIM:
            self._check_jsbsim_envelope()

    def _check_jsbsim_envelope(self) -> None:
        """Refuse speeds and turns the JSBSim models cannot fly (sim.jsbsim_models.DynamicsEnvelopeError)."""
        from sim.jsbsim_models import MOTHER_MODEL, UAV_MODEL

        UAV_MODEL.check("UAV", self.scenario.uav_speed_m_s, self.uav_turn_radius_m)
        for mother, system_id, radius in zip(
            self.scenario.mothers, self.mother_system_ids, self.mother_turn_radii_m, strict=True
        ):
            # A straight route has no turn to fly: its radius above is only the UAVs' fallback.
            turns = any(not segment.is_line for segment in mother.route.segments)
            MOTHER_MODEL.check(f"mother {system_id}", mother.speed_m_s, radius if turns else None)
            if self.scenario.mother_speed_type == "ground_speed":
                MOTHER_MODEL.check_ground_speed_hold(
                    f"mother {system_id}", mother.speed_m_s, self.scenario.wind.speed_m_s
                )

    @property
    def uav_turn_radius_m(self) -> float:
        return self.turn_radius_fraction * self.scenario.uav_turn_radius_m

    @property
    def mother_system_ids(self) -> tuple[int, ...]:
        """Every mother's system id, in the scenario's order: `mothers`' own, or (mother_system_id,)."""
        if self.scenario.mothers_listed:
            return tuple(mother.system_id or 0 for mother in self.scenario.mothers)  # sim.scenario requires them
        return (self.mother_system_id,)

    @property
    def mother_turn_radius_m(self) -> float:
        """The first mother's own minimum turn radius (the only mother's, with one)."""
        return self.mother_turn_radii_m[0]

    @property
    def mother_turn_radii_m(self) -> tuple[float, ...]:
        """Each mother's: tighter than her route's tightest arc, her reroutes included (or than the UAVs' R for
        straight routes)."""
        mother_ids = self.mother_system_ids
        reroutes = [event for event in self.scenario.events if isinstance(event, MotherReroute)]
        radii = []
        for index, mother in enumerate(self.scenario.mothers):
            segments = list(mother.route.segments)
            for event in reroutes:
                if event.system_id in (None, *mother_ids) and event.mother_index(mother_ids) == index:
                    segments.extend(event.segments)
            # Corners (segments shorter than DEGENERATE_SEGMENT_M) are flown as fly-by turns, not at their radius.
            arcs = [
                segment.radius_m
                for segment in segments
                if not segment.is_line and segment.length_m >= DEGENERATE_SEGMENT_M
            ]
            radii.append(self.turn_radius_fraction * min(arcs, default=self.scenario.uav_turn_radius_m))
        return tuple(radii)
