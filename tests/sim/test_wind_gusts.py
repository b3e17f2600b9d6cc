"""Dryden gusts (sim.wind) against the model: MIL-F-8785C's scales, seeds, the frozen field, sigma and L / V.

An aircraft flying straight at airspeed V through the frozen field meets a longitudinal gust of autocorrelation
exp(-V tau / L) and a lateral one of (1 - V tau / (2 L)) exp(-V tau / L) (the Dryden forms). Statistical bounds,
stated: series of 3000 s at 10 Hz (over 1100 correlation times, so the sampling error of sigma is about 3 %);
one realisation of the 256-mode field has its sigma within 12 % of the model's and its 1/e correlation time within
40 % of L / V (the spread of a finite sum of modes, measured over seeds); over 12 seeds the mean autocorrelations at
tau = L / V are within 0.04 of exp(-1) and exp(-1) / 2, and the mean sigma within 4 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.wind import DrydenGusts, WindField, dryden_length_scale_m, dryden_scales, dryden_sigma_m_s

SIGMA_M_S = 2.0
LENGTH_M = 263.0
SPEED_M_S = 100.0
DT_S = 0.1
SAMPLES = 30_000


def _series(gusts: DrydenGusts, heading_rad: float, speed_m_s: float = SPEED_M_S) -> tuple[np.ndarray, np.ndarray]:
    """(longitudinal, lateral) gusts met flying straight through the air mass at this heading and speed."""
    distance_m = speed_m_s * DT_S * np.arange(SAMPLES)
    east_m, north_m = distance_m * math.cos(heading_rad), distance_m * math.sin(heading_rad)
    samples = np.array([tuple(gusts.at(e, n)) for e, n in zip(east_m, north_m, strict=True)])
    along = samples[:, 0] * math.cos(heading_rad) + samples[:, 1] * math.sin(heading_rad)
    across = -samples[:, 0] * math.sin(heading_rad) + samples[:, 1] * math.cos(heading_rad)
    return along, across


def _autocorrelation(series: np.ndarray, lag: int) -> float:
    centred = series - series.mean()
    return float(np.mean(centred[:-lag] * centred[lag:]) / np.var(centred))


def _correlation_time_s(series: np.ndarray) -> float:
    """The first lag at which the autocorrelation falls below 1/e."""
    for lag in range(1, 1000):
        if _autocorrelation(series, lag) < math.exp(-1.0):
            return lag * DT_S
    raise AssertionError("no decorrelation within 100 s")


def test_mil_f_8785c_scales_at_low_and_high_altitude():
    # Below 1000 ft: L = h / (0.177 + 0.000823 h)^1.2, sigma = 0.1 W20 / (0.177 + 0.000823 h)^0.4 (h in ft).
    h_ft = 100.0 / 0.3048
    assert dryden_length_scale_m(100.0) == pytest.approx(h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * 0.3048)
    w20_m_s = 30 * 0.514444  # moderate: 30 kt at 20 ft
    assert dryden_sigma_m_s("moderate", 100.0) == pytest.approx(0.1 * w20_m_s / (0.177 + 0.000823 * h_ft) ** 0.4)
    assert dryden_sigma_m_s("severe", 100.0) == pytest.approx(1.5 * dryden_sigma_m_s("moderate", 100.0))
    # Above 2000 ft: L = 1750 ft; sigma from the chart by probability of exceedance (10^-3 at 7500 ft: 10.1 ft/s).
    assert dryden_scales("moderate", 7500 * 0.3048).length_scale_m == pytest.approx(1750 * 0.3048)
    assert dryden_sigma_m_s("moderate", 7500 * 0.3048) == pytest.approx(10.1 * 0.3048)
    # Continuous between (linear from 1000 to 2000 ft), and clipped at 10 ft.
    at_1000_ft, at_2000_ft = dryden_length_scale_m(1000 * 0.3048), dryden_length_scale_m(2000 * 0.3048)
    assert dryden_length_scale_m(1500 * 0.3048) == pytest.approx(0.5 * (at_1000_ft + at_2000_ft))
    assert dryden_length_scale_m(0.0) == dryden_length_scale_m(10 * 0.3048)
    with pytest.raises(ValueError, match="light, moderate, severe"):
        dryden_sigma_m_s("gale", 100.0)


def test_same_seed_same_gusts_other_seed_other_gusts():
    one, same, other = DrydenGusts(2.0, 263.0, 7), DrydenGusts(2.0, 263.0, 7), DrydenGusts(2.0, 263.0, 8)
    points = [(123.0 * i, -77.0 * i) for i in range(50)]
    assert [one.at(*p) for p in points] == [same.at(*p) for p in points] and one == same
    assert [one.at(*p) for p in points] != [other.at(*p) for p in points] and one != other


def test_the_turbulence_is_frozen_in_the_air_mass_that_the_steady_wind_carries():
    wind = WindField(10.0, 270.0, DrydenGusts(2.0, 263.0, 1))  # blowing east at 10 m/s
    for time_s in (0.0, 13.7, 600.0):
        drifted = wind.at(time_s, 500.0 + 10.0 * time_s, 40.0)
        assert tuple(drifted) == pytest.approx(tuple(wind.at(0.0, 500.0, 40.0)), abs=1e-9)
    assert wind.at(0.0, 0.0, 0.0) != wind.at(0.0, 300.0, 0.0)  # and it varies in space


@pytest.mark.timeout(60)
def test_sigma_and_correlation_time_match_the_dryden_model():
    lag = round(LENGTH_M / SPEED_M_S / DT_S)
    sigmas, longitudinal, lateral = [], [], []
    for seed in range(12):
        along, across = _series(DrydenGusts(SIGMA_M_S, LENGTH_M, seed), heading_rad=0.5 * seed)
        for series in (along, across):
            assert series.std() == pytest.approx(SIGMA_M_S, rel=0.12)
            sigmas.append(series.std())
        assert _correlation_time_s(along) == pytest.approx(LENGTH_M / SPEED_M_S, rel=0.4)
        longitudinal.append(_autocorrelation(along, lag))
        lateral.append(_autocorrelation(across, lag))
    assert np.mean(sigmas) == pytest.approx(SIGMA_M_S, rel=0.04)
    assert np.mean(longitudinal) == pytest.approx(math.exp(-1.0), abs=0.04)
    assert np.mean(lateral) == pytest.approx(0.5 * math.exp(-1.0), abs=0.04)


@pytest.mark.timeout(60)
def test_the_correlation_time_is_the_scale_length_over_the_airspeed():
    # Taylor's hypothesis: the same field flown 1.5 times faster decorrelates 1.5 times sooner.
    gusts = DrydenGusts(SIGMA_M_S, LENGTH_M, 3)
    slow, _ = _series(gusts, heading_rad=1.0, speed_m_s=100.0)
    fast, _ = _series(gusts, heading_rad=1.0, speed_m_s=150.0)
    assert _correlation_time_s(slow) / _correlation_time_s(fast) == pytest.approx(1.5, abs=0.1)
