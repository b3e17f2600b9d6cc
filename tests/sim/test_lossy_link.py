"""The seeded lossy-link shim: fractions as asked, same seed same fate."""

from __future__ import annotations

import pytest

from sim.lossy_link import LossSettings, LossyLink


def fates(settings: LossSettings, count: int = 20_000):
    link = LossyLink(settings)
    return [tuple(d.release_time_s for d in link.deliveries(bytes([i % 256]), now_s=0.0)) for i in range(count)], link


def test_fractions_are_close_to_the_settings():
    settings = LossSettings(drop_fraction=0.2, duplicate_fraction=0.1, delay_fraction=0.3, delay_s=0.5, seed=1)
    outcomes, link = fates(settings)
    n = len(outcomes)
    assert link.dropped / n == pytest.approx(0.2, abs=0.015)
    delivered = n - link.dropped
    assert link.duplicated / delivered == pytest.approx(0.1, abs=0.015)
    assert link.delayed / delivered == pytest.approx(0.3, abs=0.015)
    assert all(time in (0.0, 0.5) for outcome in outcomes for time in outcome)


def test_same_seed_same_fate_and_other_seed_differs():
    settings = LossSettings(drop_fraction=0.2, duplicate_fraction=0.05, delay_fraction=0.05, seed=42)
    assert fates(settings, 2000)[0] == fates(settings, 2000)[0]
    other = LossSettings(drop_fraction=0.2, duplicate_fraction=0.05, delay_fraction=0.05, seed=43)
    assert fates(settings, 2000)[0] != fates(other, 2000)[0]


def test_lossless_passes_everything_once():
    outcomes, link = fates(LossSettings(), 100)
    assert outcomes == [(0.0,)] * 100 and link.dropped == link.duplicated == link.delayed == 0


def test_invalid_fraction_is_refused():
    with pytest.raises(ValueError, match="drop_fraction"):
        LossSettings(drop_fraction=1.5)
