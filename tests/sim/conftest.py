from __future__ import annotations

import contextlib

import pytest

from sim.config import SimConfig
from sim.scenario import parse_scenario
from sim.simulator import Simulator, SimulatorProcess
from tests.sim.helpers import Gcs, scenario_document


@pytest.fixture
def build():
    """Build simulators stepped in process (speedup 0: step() is called directly, so time is exact; sockets bound
    on free loopback ports, never talked to); all are closed at teardown."""
    built: list[Simulator] = []

    def make(document, **overrides):
        overrides.setdefault("link_urls", ("udpin:127.0.0.1:0",))
        simulator = Simulator(SimConfig(parse_scenario(document), speedup=0.0, **overrides))
        built.append(simulator)
        return simulator

    yield make
    for simulator in built:
        simulator.close()


@pytest.fixture
def start_sim():
    """Start simulators (udpin on a free loopback port by default); all are stopped at teardown."""
    started: list[SimulatorProcess] = []
    gcs_list: list[Gcs] = []

    def start(document=None, **overrides):
        overrides.setdefault("link_urls", ("udpin:127.0.0.1:0",))
        overrides.setdefault("start_utc_s", 1_700_000_000.0)
        config = SimConfig(parse_scenario(document or scenario_document()), **overrides)
        process = SimulatorProcess(config).start()
        started.append(process)
        return process

    def gcs(port, **kwargs):
        station = Gcs(port, **kwargs)
        gcs_list.append(station)
        return station

    start.gcs = gcs
    yield start
    for station in gcs_list:
        with contextlib.suppress(Exception):
            station.close()
    for process in started:
        process.stop()
