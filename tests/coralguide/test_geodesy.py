"""The project's geodetic point and plan-frame conversions (coralguide.geodesy)."""

import json

import numpy as np
import pymap3d
import pytest
from hypothesis import given, strategies as st

from coralguide.geodesy import GeoPoint, geodetic_to_plan, geodetic_to_plan_exact, plan_to_geodetic, plan_to_geodetic_exact
from coralguide.planfile import load_plan, save_plan
from coralguide.planner import plan as make_plan
from coralguide.scenario import load_scenario

ORIGIN = GeoPoint(56.55, 2.25, 4.0)
coord = st.floats(-2000, 2000)


@given(coord, coord, st.floats(-10, 100))
def test_vehicle_convention_round_trip_and_down_is_the_altitude_difference(n, e, d):
    where = plan_to_geodetic([n, e, d], ORIGIN)
    assert where.alt_m == pytest.approx(ORIGIN.alt_m - d)
    assert np.allclose(geodetic_to_plan(where, ORIGIN), [n, e, d], atol=1e-6)


@given(coord, coord, st.floats(-10, 100))
def test_exact_tangent_plane_is_pymap3d_ned_and_differs_from_a_vehicles_by_the_earths_curvature(n, e, d):
    lat, lon, alt = plan_to_geodetic_exact(np.array([[n, e, d]]), ORIGIN)
    want = pymap3d.ned2geodetic(n, e, d, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
    assert (lat[0], lon[0], alt[0]) == pytest.approx(want, abs=1e-9)
    assert np.allclose(geodetic_to_plan_exact(lat, lon, alt, ORIGIN), [[n, e, d]], atol=1e-6)
    vehicle = geodetic_to_plan(GeoPoint(float(lat[0]), float(lon[0]), float(alt[0])), ORIGIN)
    curvature_m = (n * n + e * e) / (2 * 6.36e6)  # the tangent plane rises above the ellipsoid
    converging_m = (abs(d) + curvature_m) * np.hypot(n, e) / 6.3e6  # and the verticals lean toward each other below it
    assert vehicle[:2] == pytest.approx([n, e], abs=1.5 * converging_m + 1e-6)
    assert vehicle[2] - d == pytest.approx(-curvature_m, abs=0.2 * curvature_m + 1e-6)


def test_no_points_give_no_rows():
    assert geodetic_to_plan_exact(np.zeros(0), np.zeros(0), np.zeros(0), ORIGIN).shape == (0, 3)


def test_from_e7_reads_mavlinks_integers():
    assert GeoPoint.from_e7(565500000, 22500000, 4000) == GeoPoint(56.55, 2.25, 4.0)


def test_the_plan_files_origin_reads_as_a_geopoint_and_writes_back_byte_for_byte(tmp_path):
    scenario = load_scenario("tank")
    written = tmp_path / "tank.json"
    save_plan(make_plan(scenario).plan, written)
    data = load_plan(written)
    assert data.origin == scenario.origin
    assert json.loads(written.read_text())["origin"] == data.origin.as_dict() == {"lat_deg": scenario.origin.lat_deg,
                                                                                 "lon_deg": scenario.origin.lon_deg,
                                                                                 "alt_m": scenario.origin.alt_m}
    again = tmp_path / "again.json"
    save_plan(data.raw, again)
    assert again.read_bytes() == written.read_bytes()
