"""The boat's EKF: consistency, geodesy into the plan frame, gating of GPS outliers."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ekf_montecarlo import ORIGIN, boat_runs
from hardware.ekf_boat import BoatEkf, BoatEkfConfig
from hardware.frames import GeoPoint


def fix(n: float, e: float, origin=ORIGIN) -> tuple[float, float]:
    lat, lon, _ = pymap3d.ned2geodetic(n, e, 0.0, *origin)
    return float(lat), float(lon)


def test_nees_is_consistent_over_monte_carlo_runs() -> None:
    result = boat_runs(runs=30, duration_s=40.0, seed=11)
    assert result.fraction_inside(result.nees, result.dim) >= 0.8
    assert result.fraction_inside(result.nees_position, result.dim_position) >= 0.8
    assert 0.85 * result.dim <= result.nees.mean() <= 1.15 * result.dim


def test_before_a_fix_the_position_is_unknown_then_the_first_fix_places_the_boat() -> None:
    ekf = BoatEkf(BoatEkfConfig(), origin=GeoPoint(*ORIGIN))
    assert not ekf.has_fix and ekf.time_s is None and ekf.position_std_m[0] > 100.0
    assert ekf.kf.x.shape == (6, 1) and ekf.covariance.shape == (6, 6)
    assert ekf.update_gps(5.0, *fix(120.0, -40.0), eph_m=0.5)
    assert ekf.has_fix and ekf.time_s == 5.0
    assert ekf.position_ned == pytest.approx([120.0, -40.0, 0.0], abs=0.01)
    assert ekf.position_std_m[:2] == pytest.approx([0.5, 0.5], rel=0.01) and ekf.position_std_m[2] == 0.0


@settings(max_examples=50, deadline=None)
@given(north=st.floats(-2000, 2000), east=st.floats(-2000, 2000), lat0=st.floats(-70, 70), lon0=st.floats(-179, 179))
def test_gps_maps_into_the_plans_frame_about_the_plans_origin(north: float, east: float, lat0: float, lon0: float) -> None:
    origin = (lat0, lon0, 12.0)
    ekf = BoatEkf(BoatEkfConfig(), origin=GeoPoint(*origin))
    n, e = ekf.to_plan_ned(*fix(north, east, origin))
    assert (n, e) == pytest.approx((north, east), abs=1e-3)


def _cruising(seconds: float = 20.0, speed: float = 1.0, rng_seed: int = 0) -> tuple[BoatEkf, float, np.ndarray]:
    """A boat going north-east at ``speed`` with GPS at 5 Hz and heading at 10 Hz."""
    rng = np.random.default_rng(rng_seed)
    ekf = BoatEkf(BoatEkfConfig(), origin=GeoPoint(*ORIGIN))
    v = speed * np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)])
    p = np.zeros(2)
    t = 0.0
    for k in range(int(seconds * 10)):
        t += 0.1
        p = p + v * 0.1
        ekf.update_heading(t, math.pi / 4 + rng.normal(0, 0.02))
        if k % 2 == 0:
            ekf.update_gps(t, *fix(*(p + rng.normal(0, 0.3, 2))), eph_m=0.3, velocity_ned=(v[0], v[1], 0.0))
            ekf.update_course_speed(t, math.pi / 4 + rng.normal(0, 0.05), speed + rng.normal(0, 0.05))
    return ekf, t, p


def test_a_gps_outlier_is_rejected_without_disturbing_the_track() -> None:
    ekf, t, p = _cruising()
    assert ekf.rejected == {}
    before = ekf.position_ned.copy()
    assert not ekf.update_gps(t + 0.2, *fix(p[0] + 30.0, p[1]), eph_m=0.3)
    assert ekf.rejected == {"gps": 1}
    assert np.linalg.norm(ekf.position_ned[:2] - before[:2]) < 0.5
    # the track goes on
    p2 = p + 0.2 * ekf.velocity_ned[:2]
    assert ekf.update_gps(t + 0.4, *fix(*p2), eph_m=0.3)
    assert np.linalg.norm(ekf.position_ned[:2] - p2) < 0.5


def test_the_boat_track_follows_gps_heading_and_speed() -> None:
    ekf, _, p = _cruising(speed=1.2)
    assert np.linalg.norm(ekf.position_ned[:2] - p) < 0.5
    assert ekf.velocity_ned[:2] == pytest.approx(1.2 * np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)]), abs=0.1)
    assert ekf.yaw_rad == pytest.approx(math.pi / 4, abs=0.03)
    assert ekf.accepted["course_speed"] > 90 and ekf.accepted["gps_velocity"] > 90


def test_course_at_rest_does_not_pin_the_velocity_sideways() -> None:
    ekf = BoatEkf(BoatEkfConfig(), origin=GeoPoint(*ORIGIN), time_s=0.0)
    ekf.update_gps(0.0, *fix(0.0, 0.0), eph_m=0.5)
    assert ekf.update_course_speed(0.1, course_rad=1.0, speed_m_s=0.0)
    # at zero speed the course says nothing: the velocity std stays isotropic
    std = ekf.velocity_std_m_s[:2]
    assert std[0] == pytest.approx(std[1], rel=0.05)
    assert not ekf.update_course_speed(0.2, course_rad=1.0, speed_m_s=-1.0)
    assert ekf.ignored == {"course_speed_invalid": 1}


def test_heading_wraps_across_north() -> None:
    ekf = BoatEkf(BoatEkfConfig(), origin=GeoPoint(*ORIGIN), time_s=0.0)
    for k in range(40):
        yaw = -math.pi + 0.2 - 0.01 * k  # turning through south (+-pi)
        assert ekf.update_heading(0.1 * k, math.atan2(math.sin(yaw), math.cos(yaw)))
    assert abs(math.remainder(ekf.yaw_rad - (-math.pi + 0.2 - 0.39), 2 * math.pi)) < 0.05
    assert ekf.rejected == {}


def test_a_bad_origin_is_refused() -> None:
    with pytest.raises(ValueError, match="origin must be"):
        BoatEkf(BoatEkfConfig(), origin=GeoPoint(95.0, 0.0, 0.0))
