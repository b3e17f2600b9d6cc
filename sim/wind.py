"""Wind in the simulator: a steady wind plus Dryden turbulence, as a field of time and position.

The steady wind is given as meteorology and METAR give it: a speed and the compass direction it blows FROM
(a wind from 270 blows towards the east). In the local plane its velocity is (east, north) m/s.

Gusts follow the Dryden forms of MIL-F-8785C (5 November 1980), section 3.7 (atmospheric disturbances), which
MIL-HDBK-1797 (1997) repeats: turbulence is a field frozen in the air mass (Taylor's hypothesis), carried by the
mean wind, whose horizontal components have the longitudinal and lateral spatial spectra

    Phi_u(Omega) = sigma^2 (2 L / pi) / (1 + (L Omega)^2)
    Phi_v(Omega) = sigma^2 (L / pi) (1 + 3 (L Omega)^2) / (1 + (L Omega)^2)^2

(autocorrelations exp(-r/L) and (1 - r/(2L)) exp(-r/L) along the flight path). An aircraft at airspeed V meets
them at circular frequency omega = V Omega: its longitudinal gust has correlation time L / V.

Scale length and intensity at the altitude h above ground (in feet, as the standard states them):
- below 1000 ft: L_u = L_v = h / (0.177 + 0.000823 h)^1.2 and sigma_u = sigma_v = 0.1 W20 / (0.177 +
  0.000823 h)^0.4, with W20 (the wind at 20 ft) 15, 30 and 45 knots for light, moderate and severe turbulence;
- above 2000 ft: L = 1750 ft, sigma from the standard's chart of intensity by probability of exceedance
  (light 10^-2, moderate 10^-3, severe 10^-5), tabulated as in JSBSim's FGWinds.cpp;
- in between, both linearly interpolated (as MATLAB's Dryden block does).
Below 1000 ft these horizontal forms (L_u = L_v, sigma_u = sigma_v) are those of isotropic turbulence of scale L,
which is how the field is synthesised. The vertical gust is not modelled: the simulated aircraft hold their
commanded altitude, and the rendezvous' timing is horizontal.

Why a field and not shaping filters: the shaping filters (white noise through H_u(s) = sigma sqrt(2L/(pi V)) /
(1 + (L/V) s) and its lateral companion) realise these spectra for ONE aircraft at ONE speed, with a state of its
own. Here the wind must be a value of (time, position) (`WindField.at`): the same for every aircraft and for either
dynamics model at its own rate, seeded, and, at a capture, nearly the same for a UAV and its mother 100 m apart
(inside L), as it is in the air. So the frozen field is synthesised directly, as a sum of random Fourier modes
with the isotropic energy spectrum whose longitudinal form is Dryden's, E(k) = (8/pi) sigma^2 L (kL)^4 /
(1 + (kL)^2)^3 (Kraichnan 1970, "Diffusion by a random velocity field", Phys. Fluids 13, 22); an aircraft flying
through it meets exactly the shaping filters' spectra. tests/sim/test_wind_gusts.py checks sigma and L/V.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from planner.angles import compass_deg_to_math_rad

_FT_M = 0.3048
_KNOT_M_S = 0.514444
# MIL-F-8785C's low-altitude forms hold from 10 ft (JSBSim and MATLAB clip there) up to 1000 ft; its isotropic
# medium/high-altitude ones from 2000 ft.
_MIN_ALTITUDE_FT = 10.0
_LOW_ALTITUDE_TOP_FT = 1000.0
_HIGH_ALTITUDE_BOTTOM_FT = 2000.0
_HIGH_ALTITUDE_SCALE_FT = 1750.0
GUST_INTENSITIES = ("light", "moderate", "severe")
# Wind at 20 ft that defines each intensity at low altitude (MIL-F-8785C), knots.
_W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
# Above 2000 ft: sigma (ft/s) by altitude (ft), for the probabilities of exceedance 10^-2, 10^-3, 10^-5.
_HIGH_ALTITUDES_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0)
_HIGH_SIGMA_FT_S = {
    "light": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0),
    "moderate": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0),
    "severe": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2),
}
# The simulated aircraft cruise 100 m above the origin (sim.config's cruise_up_m): where gusts are evaluated unless
# the scenario says otherwise.
DEFAULT_GUST_ALTITUDE_M = 100.0
# Fourier modes of the synthesised field: enough that one realisation's sigma and correlation along a path are
# within a few per cent of the model's; few enough that a sample costs some microseconds.
GUST_MODES = 256
# The cumulative distribution of the modes' wavenumbers is tabulated on this many points of theta = atan(k L).
_THETA_TABLE_POINTS = 4097


@dataclass(frozen=True, slots=True)
class WindVelocity:
    """The air mass's velocity over the ground, m/s in the local plane. Unpacks as (east_m_s, north_m_s)."""

    east_m_s: float
    north_m_s: float

    def __iter__(self) -> Iterator[float]:
        return iter((self.east_m_s, self.north_m_s))


CALM = WindVelocity(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class TurbulenceScales:
    """Dryden's horizontal intensity and scale length at one altitude."""

    sigma_m_s: float
    length_scale_m: float


def dryden_length_scale_m(altitude_m: float) -> float:
    """MIL-F-8785C's horizontal scale length L_u = L_v at this height above ground."""
    h_ft = max(altitude_m / _FT_M, _MIN_ALTITUDE_FT)
    if h_ft <= _LOW_ALTITUDE_TOP_FT:
        return h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * _FT_M
    if h_ft >= _HIGH_ALTITUDE_BOTTOM_FT:
        return _HIGH_ALTITUDE_SCALE_FT * _FT_M
    low_ft = _LOW_ALTITUDE_TOP_FT / (0.177 + 0.000823 * _LOW_ALTITUDE_TOP_FT) ** 1.2
    return _between_low_and_high(h_ft, low_ft, _HIGH_ALTITUDE_SCALE_FT) * _FT_M


def dryden_sigma_m_s(intensity: str, altitude_m: float) -> float:
    """MIL-F-8785C's horizontal turbulence intensity sigma_u = sigma_v for light, moderate or severe turbulence."""
    if intensity not in _W20_KNOTS:
        raise ValueError(f"gust intensity must be one of {', '.join(GUST_INTENSITIES)}, got {intensity!r}")
    h_ft = max(altitude_m / _FT_M, _MIN_ALTITUDE_FT)
    sigma_w20_ft_s = 0.1 * _W20_KNOTS[intensity] * _KNOT_M_S / _FT_M
    if h_ft <= _LOW_ALTITUDE_TOP_FT:
        return sigma_w20_ft_s / (0.177 + 0.000823 * h_ft) ** 0.4 * _FT_M
    high_ft_s = float(np.interp(h_ft, _HIGH_ALTITUDES_FT, _HIGH_SIGMA_FT_S[intensity]))
    if h_ft >= _HIGH_ALTITUDE_BOTTOM_FT:
        return high_ft_s * _FT_M
    low_ft_s = sigma_w20_ft_s / (0.177 + 0.000823 * _LOW_ALTITUDE_TOP_FT) ** 0.4
    top_ft_s = float(np.interp(_HIGH_ALTITUDE_BOTTOM_FT, _HIGH_ALTITUDES_FT, _HIGH_SIGMA_FT_S[intensity]))
    return _between_low_and_high(h_ft, low_ft_s, top_ft_s) * _FT_M


def _between_low_and_high(h_ft: float, at_low_top: float, at_high_bottom: float) -> float:
    fraction = (h_ft - _LOW_ALTITUDE_TOP_FT) / (_HIGH_ALTITUDE_BOTTOM_FT - _LOW_ALTITUDE_TOP_FT)
    return at_low_top + fraction * (at_high_bottom - at_low_top)


def dryden_scales(intensity: str, altitude_m: float) -> TurbulenceScales:
    """Intensity and scale length of light, moderate or severe turbulence at this height above ground."""
    return TurbulenceScales(dryden_sigma_m_s(intensity, altitude_m), dryden_length_scale_m(altitude_m))


@dataclass(frozen=True)
class DrydenGusts:
    """A frozen field of Dryden turbulence (horizontal components), in the frame of the air mass.

    Parameters
    ----------
    sigma_m_s : float
        Intensity: the standard deviation of each horizontal component, m/s (> 0).
    length_scale_m : float
        Dryden's scale length L, m (> 0).
    seed : int
        The same seed gives the same field.
    """

    sigma_m_s: float
    length_scale_m: float
    seed: int = 0
    # The modes: wavevectors (rad/m, horizontal components: the field is sampled in one horizontal plane), phases
    # and amplitude vectors (m/s). Derived from the three fields above, so left out of equality.
    _wave_east: np.ndarray = field(init=False, repr=False, compare=False)
    _wave_north: np.ndarray = field(init=False, repr=False, compare=False)
    _phase: np.ndarray = field(init=False, repr=False, compare=False)
    _amplitude_east: np.ndarray = field(init=False, repr=False, compare=False)
    _amplitude_north: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, value in (("sigma_m_s", self.sigma_m_s), ("length_scale_m", self.length_scale_m)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"gusts' {name} must be a positive finite number, got {value!r}")
        rng = np.random.default_rng(self.seed)
        # Wavenumbers k = tan(theta) / L, theta with density proportional to sin^4 (E(k) in theta = atan(k L)),
        # drawn stratified (one per quantile band) so that one realisation's spectrum is close to the model's.
        theta = np.linspace(0.0, 0.5 * math.pi, _THETA_TABLE_POINTS)
        cumulative = 3.0 * theta / 8.0 - np.sin(2.0 * theta) / 4.0 + np.sin(4.0 * theta) / 32.0
        quantiles = (np.arange(GUST_MODES) + rng.random(GUST_MODES)) / GUST_MODES
        wavenumber = np.tan(np.interp(quantiles * cumulative[-1], cumulative, theta)) / self.length_scale_m
        # Isotropic directions, and each mode's velocity perpendicular to its wavevector (incompressible).
        direction = rng.normal(size=(GUST_MODES, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        reference = np.where(np.abs(direction[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        first = np.cross(direction, reference)
        first /= np.linalg.norm(first, axis=1, keepdims=True)
        second = np.cross(direction, first)
        angle = rng.uniform(0.0, 2.0 * math.pi, GUST_MODES)
        polarisation = np.cos(angle)[:, None] * first + np.sin(angle)[:, None] * second
        # Each component's variance is sum(a^2 s_i^2) / 2 with E[s_i^2] = 1/3: a = sigma sqrt(6 / N).
        amplitude = self.sigma_m_s * math.sqrt(6.0 / GUST_MODES)
        object.__setattr__(self, "_wave_east", wavenumber * direction[:, 0])
        object.__setattr__(self, "_wave_north", wavenumber * direction[:, 1])
        object.__setattr__(self, "_phase", rng.uniform(0.0, 2.0 * math.pi, GUST_MODES))
        object.__setattr__(self, "_amplitude_east", amplitude * polarisation[:, 0])
        object.__setattr__(self, "_amplitude_north", amplitude * polarisation[:, 1])

    @classmethod
    def of_intensity(cls, intensity: str, altitude_m: float = DEFAULT_GUST_ALTITUDE_M, seed: int = 0) -> DrydenGusts:
        """Light, moderate or severe turbulence at this height above ground (MIL-F-8785C's sigma and L)."""
        scales = dryden_scales(intensity, altitude_m)
        return cls(scales.sigma_m_s, scales.length_scale_m, seed)

    @classmethod
    def of_sigma(cls, sigma_m_s: float, altitude_m: float = DEFAULT_GUST_ALTITUDE_M, seed: int = 0) -> DrydenGusts:
        """Turbulence of this intensity, with the standard's scale length at this height above ground."""
        return cls(sigma_m_s, dryden_length_scale_m(altitude_m), seed)

    def at(self, air_east_m: float, air_north_m: float) -> WindVelocity:
        """The gust at this point of the air mass (its position less the mean wind's drift)."""
        cosines = np.cos(self._wave_east * air_east_m + self._wave_north * air_north_m + self._phase)
        return WindVelocity(float(self._amplitude_east @ cosines), float(self._amplitude_north @ cosines))


@dataclass(frozen=True)
class WindField:
    """The wind everywhere and at every instant: steady wind plus optional Dryden gusts. The default is calm.

    Parameters
    ----------
    speed_m_s : float
        The steady wind's speed (>= 0).
    from_deg : float
        The compass direction it blows FROM (0 = a north wind, blowing south).
    gusts : DrydenGusts, optional
        Turbulence carried by the steady wind; None: none.

    Examples
    --------
    >>> wind = WindField(10.0, 270.0)  # from the west
    >>> east, north = wind.at(0.0, 0.0, 0.0)
    >>> round(east, 9), round(north, 9)
    (10.0, 0.0)
    """

    speed_m_s: float = 0.0
    from_deg: float = 0.0
    gusts: DrydenGusts | None = None
    # The steady wind's velocity (it blows towards from_deg + 180), derived once: it is asked for every step.
    steady: WindVelocity = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s >= 0):
            raise ValueError(f"wind speed must be a finite number >= 0, got {self.speed_m_s!r}")
        if not math.isfinite(self.from_deg):
            raise ValueError(f"wind direction must be a finite number of degrees, got {self.from_deg!r}")
        towards_rad = compass_deg_to_math_rad(self.from_deg + 180.0)
        steady = (
            CALM
            if self.speed_m_s == 0
            else WindVelocity(self.speed_m_s * math.cos(towards_rad), self.speed_m_s * math.sin(towards_rad))
        )
        object.__setattr__(self, "steady", steady)

    @property
    def is_calm(self) -> bool:
        return self.speed_m_s == 0 and self.gusts is None

    def at(self, time_s: float, east_m: float, north_m: float) -> WindVelocity:
        """The wind at this instant (simulated seconds) and place (local plane, m): m/s east and north."""
        steady = self.steady
        if self.gusts is None:
            return steady
        # The turbulence is frozen in the air mass, which the steady wind carries.
        gust = self.gusts.at(east_m - steady.east_m_s * time_s, north_m - steady.north_m_s * time_s)
        return WindVelocity(steady.east_m_s + gust.east_m_s, steady.north_m_s + gust.north_m_s)

    def describe(self) -> str:
        """One line for logs: 'calm', or the steady wind and the gusts."""
        if self.is_calm:
            return "calm"
        text = f"{self.speed_m_s:g} m/s from {self.from_deg % 360:g} deg"
        if self.gusts is not None:
            text += f", gusts sigma {self.gusts.sigma_m_s:.2f} m/s, L {self.gusts.length_scale_m:.0f} m"
        return text


NO_WIND = WindField()
