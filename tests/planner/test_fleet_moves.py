"""One mother's share of the swarm: the incremental walks of edited and moved sub-sequences (planner.moves,
as planner.fleet_search uses them) against walking each neighbour from the start."""

from __future__ import annotations

import numpy as np
import pytest

from planner.local_search import default_neighbourhoods
from planner.moves import OrderWalk
from planner.schedule import ScheduleRules
from tests.planner.tables import random_table


def walked(evaluator, sequence) -> tuple[int, int]:
    walk = OrderWalk.stepped(evaluator, np.asarray(sequence, dtype=np.int64))
    return walk.recovered_count, int(walk.states[-1])


@pytest.mark.parametrize("seed", range(12))
def test_edits_of_a_sub_sequence_match_walking_them(seed):
    rng = np.random.default_rng(seed)
    n = 14
    evaluator = ScheduleRules(random_table(rng, n, 200, 0.7), 9.0).batch
    rows = rng.permutation(n)
    mine, others = rows[:8], rows[8:]
    walk = OrderWalk.stepped(evaluator, mine)
    first, inserted, resume, expected = [], [], [], []
    for p in range(mine.size + 1):
        for u in others.tolist():  # insert u before position p
            first.append(p), inserted.append(u), resume.append(p)
            expected.append(walked(evaluator, np.insert(mine, p, u)))
        if p < mine.size:
            first.append(p), inserted.append(-1), resume.append(p + 1)  # delete position p
            expected.append(walked(evaluator, np.delete(mine, p)))
            u = int(others[p % others.size])
            first.append(p), inserted.append(u), resume.append(p + 1)  # replace position p by u
            replaced = mine.copy()
            replaced[p] = u
            expected.append(walked(evaluator, replaced))
    count, state = walk.final_after_edits(np.array(first), np.array(inserted), np.array(resume))
    assert list(zip(count.tolist(), state.tolist(), strict=True)) == expected


@pytest.mark.parametrize("seed", range(6))
def test_moves_of_a_sub_sequence_match_walking_them(seed):
    rng = np.random.default_rng(100 + seed)
    n = 16
    evaluator = ScheduleRules(random_table(rng, n, 200, 0.7), 9.0).batch
    mine = rng.permutation(n)[:9]
    walk = OrderWalk.stepped(evaluator, mine)
    assert walk.recovered_count == walked(evaluator, mine)[0]
    for hood in default_neighbourhoods(mine.size):
        count, state = walk.final_after_moves(hood)
        for index in range(len(hood)):
            assert (int(count[index]), int(state[index])) == walked(evaluator, hood.apply(mine, index))
