"""A live plan uploaded after its epoch is refused (409, saying how late) unless allow_late is given: over real
MAVLink, with the simulator's clock running past the epoch of a plan made with a short lead time."""

from __future__ import annotations

import pytest

from gcs.services.uploads import PlanExpiredError, UploadService
from tests.gcs.sitl_service import START_UTC_S, service_on_simulator, wait_for

SPEEDUP = 20.0
LEAD_TIME_S = 5.0


@pytest.mark.sitl
@pytest.mark.timeout(120)
def test_a_live_plan_past_its_epoch_is_409_unless_allowed_late(tmp_path):
    with service_on_simulator(tmp_path, "swarm10_straight.json", SPEEDUP) as (simulator, client, _scenario, _ports):
        made = client.post("/plans", json={"source": "live", "lead_time_s": LEAD_TIME_S})
        assert made.status_code == 201, made.text
        record = made.json()
        epoch_sim_s = record["epoch_utc_s"] - START_UTC_S
        # 5 vehicle seconds are a quarter of a wall second at 20x; wait until the vehicles are 2 s past it.
        wait_for("the vehicles' clocks past the epoch", 30, lambda: simulator.sim_time_s > epoch_sim_s + 2.0)

        refused = client.post(f"/plans/{record['id']}/upload", json={"start": True})
        assert refused.status_code == 409, refused.text
        answer = refused.json()
        assert answer["detail"]["kind"] == "plan_expired"
        assert answer["detail"]["late_s"] >= 2.0
        assert "past its epoch" in answer["error"] and "allow_late" in answer["error"]
        # Nothing was sent: the vehicles' missions are untouched, so no upload is recorded.
        assert client.get(f"/plans/{record['id']}/upload").status_code == 404

        allowed = client.post(f"/plans/{record['id']}/upload", json={"start": False, "allow_late": True})
        assert allowed.status_code == 200, allowed.text
        vehicles = allowed.json()["vehicles"]
        assert vehicles and all(v["verified"] and v["late"] is True for v in vehicles)


class _Clocks:
    """The fleet link's recorder, as far as the stale-plan check reads it: each vehicle's clock, or None."""

    def __init__(self, clocks: dict[int, float | None]):
        self.recorder = self
        self._clocks = clocks

    def vehicle_now_utc_s(self, system_id: int) -> float | None:
        return self._clocks.get(system_id)


class _Record:
    def __init__(self, epoch_utc_s: float | None):
        self.id = "plan-1"
        self.epoch_utc_s = epoch_utc_s


def _check(clocks: dict[int, float | None], epoch_utc_s: float | None) -> None:
    service = UploadService(_Clocks(clocks), store=None, default_altitude_m=100.0)  # type: ignore[arg-type]
    service._refuse_if_expired(_Record(epoch_utc_s), sorted(clocks))  # type: ignore[arg-type]


def test_the_newest_vehicle_clock_past_the_epoch_refuses_and_says_how_late():
    with pytest.raises(PlanExpiredError) as caught:
        _check({1: 1000.0, 2: 1012.5, 3: None}, epoch_utc_s=1005.0)
    assert caught.value.late_s == pytest.approx(7.5)
    assert caught.value.http_status == 409 and "7.5 s past its epoch" in str(caught.value)


def test_no_refusal_before_the_epoch_without_an_epoch_or_without_a_clock():
    _check({1: 1000.0, 2: 1004.9}, epoch_utc_s=1005.0)
    _check({1: 1e12}, epoch_utc_s=None)  # a plan from a scenario has no epoch
    _check({1: None, 2: None}, epoch_utc_s=1005.0)  # no clock heard: the check cannot say
