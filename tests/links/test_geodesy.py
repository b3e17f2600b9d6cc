"""The local frame against independent geodesy: round trips, exact radial distances, stated distortion."""

import math

import numpy as np
import pytest
from pymap3d import vincenty

from links.geodesy import GeodesyError, GeodeticPoint, LocalFrame, LocalPoint

ORIGINS = [
    GeodeticPoint(0.0, 0.0, 0.0),
    GeodeticPoint(47.3977, 8.5456, 488.0),
    GeodeticPoint(-35.36, 149.16, 584.0),
    GeodeticPoint(64.1, -21.9, 10.0),
]


@pytest.mark.parametrize("origin", ORIGINS)
def test_round_trip_is_sub_millimetre_over_200_km(origin):
    frame = LocalFrame(origin)
    rng = np.random.default_rng(4)
    east = rng.uniform(-100_000, 100_000, 500)
    north = rng.uniform(-100_000, 100_000, 500)
    lat, lon, alt = frame.to_geodetic(east, north, 123.0)
    back_east, back_north, back_up = frame.to_local(lat, lon, alt)
    assert np.max(np.hypot(back_east - east, back_north - north)) < 1e-3
    assert np.allclose(back_up, 123.0)
    assert np.allclose(alt, origin.alt_m + 123.0)


def test_north_and_east_axes_match_geodesic_azimuths():
    frame = LocalFrame(ORIGINS[1])
    lat, lon, _ = frame.to_geodetic(0.0, 10_000.0)
    assert lat > ORIGINS[1].lat_deg and lon == pytest.approx(ORIGINS[1].lon_deg, abs=1e-9)
    lat, lon, _ = frame.to_geodetic(10_000.0, 0.0)
    assert lon > ORIGINS[1].lon_deg
    range_m, azimuth_deg = vincenty.vdist(ORIGINS[1].lat_deg, ORIGINS[1].lon_deg, lat, lon)
    assert float(range_m) == pytest.approx(10_000.0, abs=1e-3)
    assert float(azimuth_deg) == pytest.approx(90.0, abs=1e-9)


@pytest.mark.parametrize("origin", ORIGINS)
@pytest.mark.parametrize(("half_width_m", "stated_scale_error"), [(100_000.0, 4.2e-5), (70_711.0, 2.1e-5)])
def test_stated_distortion_holds_for_pairs_in_200_km_area(origin, half_width_m, stated_scale_error):
    # Distances between pairs of points, plane vs ellipsoid geodesic (Vincenty, independent of the frame's
    # projection formulas except that both use the same ellipsoid).
    frame = LocalFrame(origin)
    rng = np.random.default_rng(7)
    angle = rng.uniform(0, 2 * math.pi, (2, 400))
    radius = half_width_m * np.sqrt(rng.uniform(0, 1, (2, 400)))
    east, north = radius * np.cos(angle), radius * np.sin(angle)
    lat, lon, _ = frame.to_geodetic(east, north)
    geodesic_m, _ = vincenty.vdist(lat[0], lon[0], lat[1], lon[1])
    plane_m = np.hypot(east[1] - east[0], north[1] - north[0])
    keep = geodesic_m > 1000.0
    relative_error = np.abs(plane_m[keep] - geodesic_m[keep]) / geodesic_m[keep]
    assert np.max(relative_error) < stated_scale_error
    # And the distortion is real (the test can fail the other way: not an identity).
    assert np.max(relative_error) > stated_scale_error / 20


@pytest.mark.parametrize("origin", ORIGINS)
def test_square_200_km_corners_stay_within_stated_bound(origin):
    frame = LocalFrame(origin)
    rng = np.random.default_rng(8)
    east = rng.uniform(-100_000, 100_000, (2, 400))
    north = rng.uniform(-100_000, 100_000, (2, 400))
    lat, lon, _ = frame.to_geodetic(east, north)
    geodesic_m, _ = vincenty.vdist(lat[0], lon[0], lat[1], lon[1])
    plane_m = np.hypot(east[1] - east[0], north[1] - north[0])
    keep = geodesic_m > 1000.0
    assert np.max(np.abs(plane_m[keep] - geodesic_m[keep]) / geodesic_m[keep]) < 8.4e-5


def test_radial_distances_are_exact():
    frame = LocalFrame(ORIGINS[2])
    lat, lon, _ = frame.to_geodetic(-60_000.0, 80_000.0)
    range_m, _ = vincenty.vdist(ORIGINS[2].lat_deg, ORIGINS[2].lon_deg, lat, lon)
    assert float(range_m) == pytest.approx(100_000.0, abs=1e-3)


def test_point_helpers_and_errors():
    frame = LocalFrame(ORIGINS[1])
    point = frame.point_to_geodetic(LocalPoint(1000.0, -2000.0, 50.0))
    back = frame.point_to_local(point)
    assert back.east_m == pytest.approx(1000.0, abs=1e-5) and back.north_m == pytest.approx(-2000.0, abs=1e-5)
    with pytest.raises(GeodesyError, match="origin"):
        frame.to_local(60.0, 8.5)
    with pytest.raises(GeodesyError, match="latitude"):
        frame.to_local(91.0, 8.5)
    with pytest.raises(GeodesyError):
        LocalFrame(GeodeticPoint(90.0, 0.0))


@pytest.mark.parametrize("origin", ORIGINS)
def test_an_array_holding_the_origin_or_points_on_its_parallel_converts_as_each_point_alone(origin):
    # pymap3d's vectorised Vincenty got every point of such an array wrong (0.2-0.3 %) or raised: each point of
    # an array must come out as it does alone, checked against the scalar Vincenty geodesic, independently.
    frame = LocalFrame(origin)
    lat = np.array([origin.lat_deg, origin.lat_deg, origin.lat_deg, origin.lat_deg + 0.5])
    lon = np.array([origin.lon_deg, origin.lon_deg + 0.05, origin.lon_deg + 0.1347, origin.lon_deg - 0.3])
    east, north, _ = frame.to_local(lat, lon)
    assert (east[0], north[0]) == (pytest.approx(0.0, abs=1e-9), pytest.approx(0.0, abs=1e-9))
    for index in range(len(lat)):
        alone = frame.to_local(float(lat[index]), float(lon[index]))
        assert (east[index], north[index]) == (pytest.approx(alone[0], abs=1e-6), pytest.approx(alone[1], abs=1e-6))
        if index:
            range_m, azimuth_deg = vincenty.vdist(origin.lat_deg, origin.lon_deg, float(lat[index]), float(lon[index]))
            assert math.hypot(east[index], north[index]) == pytest.approx(float(range_m), abs=1e-3)
            azimuth_here = math.degrees(math.atan2(east[index], north[index])) % 360.0
            assert abs((azimuth_here - float(azimuth_deg) + 180.0) % 360.0 - 180.0) < 1e-7
    back_lat, back_lon, _ = frame.to_geodetic(east, north)
    assert np.allclose(back_lat, lat, atol=1e-10) and np.allclose(back_lon, lon, atol=1e-10)
