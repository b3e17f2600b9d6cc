"""A plan file as `recovery mission` and `recovery upload` read it (links.plan_paths): every malformed document,
hand-made or generated, is a PlanFileError naming its field, never another exception."""

from __future__ import annotations

import copy
import random

import pytest

from links.plan_paths import PlanFileError, read_plan_paths

VALID = {
    "origin": {"lat_deg": 47.4, "lon_deg": 8.5, "alt_m": 488.0},
    "uav": {"speed_m_s": 100.0},
    "uavs": [
        {
            "id": 1,
            "recovered": True,
            "path": {
                "start": {"east_m": 0.0, "north_m": 0.0, "heading_deg": 90.0},
                "segments": [
                    {"kind": "line", "length_m": 1000.0},
                    {"kind": "arc", "length_m": 3141.6, "radius_m": 2000.0, "turn": "left"},
                ],
            },
        }
    ],
}
HOSTILE_VALUES = [None, True, -1, 0, 1e400, float("nan"), "x", "", [], {}, [1, 2], {"a": 1}, 2**80]


@pytest.mark.parametrize(
    ("document", "field"),
    [
        ({**VALID, "origin": "x"}, "origin"),
        ({**VALID, "uav": [1]}, "uav"),
        ({**VALID, "uav": {"speed_m_s": True}}, "uav.speed_m_s"),
        ({**VALID, "uav": {"speed_m_s": float("inf")}}, "uav.speed_m_s"),
        ({"uavs": "all"}, "uavs"),
    ],
)
def test_malformed_top_level_fields_are_named(document, field):
    with pytest.raises(PlanFileError, match=f"^{field}"):
        read_plan_paths(document)


def _leaves(node, path=()):
    """Every (container, key) in the document, to replace one value at a time."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield path, key
            yield from _leaves(value, (*path, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield path, index
            yield from _leaves(value, (*path, index))


def test_every_value_replaced_by_a_hostile_one_is_read_or_refused_as_a_plan_file_error():
    rng = random.Random(20261216)
    places = list(_leaves(VALID))
    refused = 0
    for _ in range(2000):
        document = copy.deepcopy(VALID)
        for _ in range(rng.randint(1, 3)):
            path, key = rng.choice(places)
            node = document
            try:
                for step in path:
                    node = node[step]
                node[key] = copy.deepcopy(rng.choice(HOSTILE_VALUES))
            except (KeyError, IndexError, TypeError):
                continue  # an earlier replacement removed this place
        try:
            read_plan_paths(document)
        except PlanFileError:
            refused += 1
    assert refused > 1000  # most hostile values are refused; the rest are values the format allows
