"""Plan frame <-> geodetic <-> vehicle frames."""

import numpy as np
import pymap3d
from hypothesis import given, strategies as st

from hardware.frames import FrameMap, GeoPoint, geodetic_to_plan, plan_to_geodetic

ORIGIN = GeoPoint(56.55, 2.25, 0.0)
coord = st.floats(-2000, 2000)


@given(coord, coord, st.floats(0, 100))
def test_plan_to_geodetic_round_trip(n, e, d):
    back = geodetic_to_plan(plan_to_geodetic([n, e, d], ORIGIN), ORIGIN)
    assert np.allclose(back, [n, e, d], atol=1e-6)


def test_north_east_agree_with_pymap3d():
    point = GeoPoint(56.551, 2.252, -3.0)
    n, e, _ = pymap3d.geodetic2ned(point.lat_deg, point.lon_deg, 0.0, ORIGIN.lat_deg, ORIGIN.lon_deg, 0.0)
    assert np.allclose(geodetic_to_plan(point, ORIGIN), [n, e, 3.0], atol=1e-6)


@given(coord, coord, st.floats(-50, 50))
def test_frame_map_is_a_translation_and_its_inverse(n, e, d):
    vehicle_origin = plan_to_geodetic([120.0, -40.0, -1.5], ORIGIN)
    fmap = FrameMap.from_origins(vehicle_origin, ORIGIN)
    local = np.array([n, e, d])
    assert np.allclose(fmap.to_vehicle(fmap.to_plan(local)), local, atol=1e-9)
    assert np.allclose(fmap.to_plan(np.zeros(3)), [120.0, -40.0, -1.5], atol=1e-6)


def test_registration_corrects_only_the_axes_named():
    fmap = FrameMap.from_origins(ORIGIN, ORIGIN)
    registered = fmap.registered([1.0, 2.0, 7.0], [-3.0, -4.0, 7.5], axes="ne")
    assert np.allclose(registered.to_plan([1.0, 2.0, 7.0]), [-3.0, -4.0, 7.0])
    assert registered.how == "registration"
    assert registered.shift_m(fmap) == np.hypot(4.0, 6.0)


def test_mavlink_integers():
    point = GeoPoint.from_e7(565500000, 22500000, -7500)
    assert (point.lat_deg, point.lon_deg, point.alt_m) == (56.55, 2.25, -7.5)


@given(coord, coord, st.floats(-10, 100), st.floats(-60, 60), st.floats(-170, 170), st.floats(-20, 20))
def test_hardwares_geodesy_is_the_projects(n, e, d, lat0, lon0, alt0):
    """hardware imports nothing of ours, so it keeps its own point and conversion: the same numbers
    as coralguide.geodesy's, and it takes that GeoPoint (the plan's origin) as it is."""
    from coralguide import geodesy

    origin = geodesy.GeoPoint(lat0, lon0, alt0)
    ours = plan_to_geodetic([n, e, d], origin)
    theirs = geodesy.plan_to_geodetic([n, e, d], origin)
    assert (ours.lat_deg, ours.lon_deg, ours.alt_m) == (theirs.lat_deg, theirs.lon_deg, theirs.alt_m)
    assert np.array_equal(geodetic_to_plan(ours, origin), geodesy.geodetic_to_plan(theirs, origin))
    assert GeoPoint.from_e7(565500001, -22500000, -1500) == GeoPoint(*geodesy.GeoPoint.from_e7(565500001, -22500000, -1500).as_dict().values())
