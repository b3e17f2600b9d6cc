"""Eq. 7 per mother, the forced rule across mothers, and the fleet's J (which is the paper's Eq. 10 at M = 1)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.feasibility import FeasibilityTable
from planner.fleet_schedule import FleetRules, fleet_objective_value, weighted_service_s
from planner.schedule import ScheduleRules, SequenceError, objective_value

TIMES = np.arange(10) * 10.0


def rules_of(*masks, taus=(20.0, 20.0), alpha=0.5, beta=0.5) -> FleetRules:
    return FleetRules(
        tuple(
            ScheduleRules(FeasibilityTable.from_mask(TIMES, mask), tau) for mask, tau in zip(masks, taus, strict=True)
        ),
        alpha,
        beta,
    )


@pytest.mark.parametrize("seed", range(20))
def test_with_one_mother_j_is_the_papers_eq_10(seed):
    rng = np.random.default_rng(seed)
    n, tau = int(rng.integers(1, 500)), float(rng.uniform(1.0, 120.0))
    alpha, beta = rng.uniform(0.0, 1.0, 2)
    f1 = int(rng.integers(1, n + 1))
    t_n = float(rng.uniform(f1 * tau, 10 * f1 * tau))
    fleet = fleet_objective_value(f1, weighted_service_s([f1], [tau]), t_n, n, 1, alpha, beta)
    assert fleet == pytest.approx(objective_value(f1, t_n, n, tau, alpha, beta), rel=1e-14)
    assert fleet_objective_value(0, 0.0, 0.0, n, 1, alpha, beta) == objective_value(0, 0.0, n, tau, alpha, beta) == 0.0


def test_j_of_two_mothers_by_hand():
    # Mother 0 (tau 20 s) recovers UAVs 0 and 1 at 0 and 20 s: done at 40 s. Mother 1 (tau 30 s) recovers UAV 2 at
    # 10 s: done at 40 s. J = 0.5 * 3/3 + 0.5 * (2*20 + 1*30) / (2 * 40).
    everywhere = np.ones((3, 10), dtype=bool)
    late = np.zeros((3, 10), dtype=bool)
    late[2, 1:] = True
    rules = rules_of(everywhere, late, taus=(20.0, 30.0))
    outcome = rules.evaluate(((0, 1), (2,)))
    assert [m.recovery_time_s for m in outcome.mothers] == [(0.0, 20.0), (10.0,)]
    assert [m.completion_time_s for m in outcome.mothers] == [40.0, 40.0]
    assert outcome.recovered_count == 3 and outcome.completion_time_s == 40.0
    assert outcome.objective == pytest.approx(0.5 + 0.5 * 70 / 80)
    assert outcome.admissible
    assert outcome.recovered_by(3).tolist() == [0, 0, 1] and outcome.assigned_to(3).tolist() == [0, 0, 1]


def test_a_uav_another_mother_could_still_recover_cannot_be_left_out():
    # UAV 1 has no window on mother 0's route, but mother 1 could recover it: offering it to mother 0 (who skips
    # it) leaves a recoverable UAV behind, which the forced rule forbids.
    first = np.zeros((2, 10), dtype=bool)
    first[0, :] = True
    second = np.ones((2, 10), dtype=bool)
    rules = rules_of(first, second)
    parked = rules.evaluate(((0, 1), ()))
    assert parked.left_open == (1,) and not parked.admissible and parked.objective == -np.inf
    fair = rules.evaluate(((0,), (1,)))
    assert fair.admissible and fair.recovered_count == 2


def test_a_uav_whose_windows_have_all_closed_may_be_left_out():
    # UAV 1's windows close at 0 s on both routes; mother 0 recovers UAV 0 at 0 s, so UAV 1 is skipped, fairly.
    first = np.zeros((2, 10), dtype=bool)
    first[:, 0] = True
    second = np.zeros((2, 10), dtype=bool)
    rules = rules_of(first, second)
    outcome = rules.evaluate(((0, 1), ()))
    assert outcome.admissible and outcome.recovered_count == 1
    assert outcome.mothers[1].completion_time_s == 0.0 and outcome.completion_time_s == 20.0


@pytest.mark.parametrize(
    "sequences",
    [((0,), (0, 1)), ((0,),), ((0,), (1,), ()), ((0, 2), (1,))],
)
def test_sequences_must_offer_every_uav_once_to_one_mother(sequences):
    rules = rules_of(np.ones((2, 10), dtype=bool), np.ones((2, 10), dtype=bool))
    with pytest.raises(SequenceError):
        rules.evaluate(sequences)


def test_mothers_must_hold_the_same_uavs():
    with pytest.raises(SequenceError, match="same UAV rows"):
        rules_of(np.ones((2, 10), dtype=bool), np.ones((3, 10), dtype=bool))
