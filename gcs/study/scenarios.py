"""The scenario instances of a study: a file's scenario, a generated swarm, a perturbed scenario.

An instance is a recipe (a frozen value) that a task builds where it runs, so that a worker on another machine
needs no access to the spec's files: a file's scenario travels in the instance, a generated swarm is rebuilt
from (N, seed) by gcs.synthetic, a perturbation from its base scenario, its sigmas and its seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.scenario_io import parse_scenario
from gcs.schemas import ScenarioModel
from gcs.synthetic import SyntheticSwarm, synthetic_scenario


def scenario_uav_count(scenario: ScenarioModel) -> int:
    return len(scenario.uavs)


@dataclass(frozen=True, slots=True, eq=False)
class FileInstance:
    """A scenario file of the spec, as gcs.scenario_io.load_scenario read it."""

    name: str
    family: str
    scenario: ScenarioModel

    @property
    def uav_count(self) -> int:
        return scenario_uav_count(self.scenario)

    def build(self) -> ScenarioModel:
        return self.scenario


@dataclass(frozen=True, slots=True, eq=False)
class GeneratedInstance:
    """A swarm of gcs.synthetic: the same (uav_count, seed), the same scenario on every machine."""

    name: str
    family: str
    uav_count: int
    seed: int

    def build(self) -> ScenarioModel:
        return synthetic_scenario(SyntheticSwarm(self.uav_count, self.seed))


@dataclass(frozen=True, slots=True, eq=False)
class PerturbedInstance:
    """A scenario file with its UAVs jittered by perturb_scenario."""

    name: str
    family: str
    base: ScenarioModel
    position_sigma_m: float
    heading_sigma_deg: float
    seed: int

    @property
    def uav_count(self) -> int:
        return scenario_uav_count(self.base)

    def build(self) -> ScenarioModel:
        return perturb_scenario(self.base, self.position_sigma_m, self.heading_sigma_deg, self.seed)


ScenarioInstance = FileInstance | GeneratedInstance | PerturbedInstance


def perturb_scenario(
    scenario: ScenarioModel, position_sigma_m: float, heading_sigma_deg: float, seed: int
) -> ScenarioModel:
    """The scenario with each UAV's position and heading jittered by independent normal draws.

    Parameters
    ----------
    scenario
        The base scenario; its mother (or mothers) and everything but the UAVs' east_m, north_m and
        heading_deg are kept.
    position_sigma_m
        Standard deviation of the east and north offsets, m.
    heading_sigma_deg
        Standard deviation of the heading offset, degrees; the heading is wrapped into [0, 360).
    seed
        numpy.random.default_rng(seed) draws an (N, 3) array of standard normals, row i for the i-th UAV of
        the file: east, north and heading offsets, scaled by the sigmas. Same seed, same scenario.

    Returns
    -------
    ScenarioModel
        Validated again (gcs.scenario_io.parse_scenario), named "<name> (perturbed, seed S)".

    Raises
    ------
    InvalidScenarioError
        A jitter that takes a UAV outside the local plane's range.

    Examples
    --------
    >>> from gcs.synthetic import SyntheticSwarm, synthetic_scenario
    >>> base = synthetic_scenario(SyntheticSwarm(3, seed=1))
    >>> moved = perturb_scenario(base, 500.0, 5.0, seed=7)
    >>> moved == perturb_scenario(base, 500.0, 5.0, seed=7), moved.uavs[0].east_m != base.uavs[0].east_m
    (True, True)
    >>> perturb_scenario(base, 0.0, 0.0, seed=7).uavs == base.uavs
    True
    """
    offsets = np.random.default_rng(seed).standard_normal((len(scenario.uavs), 3))
    document = scenario.model_dump(mode="json", exclude_unset=True)
    document["uavs"] = [
        {
            **uav,
            "east_m": scenario.uavs[index].east_m + position_sigma_m * float(offsets[index, 0]),
            "north_m": scenario.uavs[index].north_m + position_sigma_m * float(offsets[index, 1]),
            "heading_deg": (scenario.uavs[index].heading_deg + heading_sigma_deg * float(offsets[index, 2])) % 360.0,
        }
        for index, uav in enumerate(document["uavs"])
    ]
    document["name"] = f"{scenario.name} (perturbed, seed {seed})"
    return parse_scenario(document, document["name"])
