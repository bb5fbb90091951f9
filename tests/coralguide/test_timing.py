"""Timing and synchronization (eqs. 2-4): trapezoid law, speed profiles, common knot times."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from path_samples import circle_path, line_path

from coralguide.timing import (
    LATERAL_SHARE,
    TANGENTIAL_SHARE,
    VehiclePath,
    independent_knots,
    segment_times,
    speed_profile,
    synchronize,
    trapezoid_time,
)

PROPERTY = settings(max_examples=200, deadline=None, derandomize=True, database=None)


def _straight(name: str, length_m: float, sync_s: list[float], v_max: float, a_max: float, step: float = 0.05) -> VehiclePath:
    return VehiclePath(name, line_path(length_m), np.array(sync_s, float), v_max, a_max, grid_step_m=step)


def _circle(radius_m: float, turn_rad: float, v_max: float, a_max: float, step: float = 0.02) -> VehiclePath:
    path = circle_path(radius_m, turn_rad)
    return VehiclePath("asv", path, np.array([0.0, path.length_m]), v_max, a_max, grid_step_m=step)


# ----------------------------------------------------------------------------------
# Eq. 2


def test_trapezoid_time_closed_forms() -> None:
    # a = 0.4, v = 0.8: v_max is reached after 2 s and 0.8 m.
    assert trapezoid_time(0.2, 0.4, 0.8) == pytest.approx(math.sqrt(2 * 0.2 / 0.4))
    assert trapezoid_time(0.8, 0.4, 0.8) == pytest.approx(2.0)
    assert trapezoid_time(10.0, 0.4, 0.8) == pytest.approx(2.0 + (10.0 - 0.8) / 0.8)
    assert trapezoid_time(0.0, 0.4, 0.8) == 0.0


@PROPERTY
@given(st.floats(0.0, 50.0), st.floats(0.05, 2.0), st.floats(0.05, 2.0))
def test_trapezoid_time_is_the_accelerate_then_cruise_law(d: float, a: float, v: float) -> None:
    t = trapezoid_time(d, a, v)
    d_accel = v * v / (2 * a)
    expected = math.sqrt(2 * d / a) if d <= d_accel else v / a + (d - d_accel) / v
    assert t == pytest.approx(expected, rel=1e-12, abs=1e-12)
    # Never faster than cruising at v_max all the way.
    assert t >= d / v - 1e-12
    # Distance covered in that time under the law equals d (inverting the law).
    covered = 0.5 * a * t * t if t <= v / a else d_accel + v * (t - v / a)
    assert covered == pytest.approx(d, rel=1e-9, abs=1e-12)


@PROPERTY
@given(st.floats(0.05, 2.0), st.floats(0.05, 2.0))
def test_trapezoid_time_is_continuous_and_increasing(a: float, v: float) -> None:
    d_accel = v * v / (2 * a)
    below, above = trapezoid_time(d_accel * (1 - 1e-9), a, v), trapezoid_time(d_accel * (1 + 1e-9), a, v)
    assert above == pytest.approx(below, rel=1e-6)
    ds = np.linspace(0.0, 4 * d_accel + 1.0, 200)
    times = [trapezoid_time(float(x), a, v) for x in ds]
    assert np.all(np.diff(times) > 0)


# ----------------------------------------------------------------------------------
# Speed profile


@PROPERTY
@given(st.floats(0.5, 30.0), st.floats(0.1, 1.5), st.floats(0.1, 1.0))
def test_speed_profile_on_a_straight_line(length: float, v_max: float, a_max: float) -> None:
    path = _straight("auv", length, [0.0, length], v_max, a_max)
    v = speed_profile(path)
    s = path.curve_s
    a_t = TANGENTIAL_SHARE * a_max
    assert v[0] == 0.0 and v[-1] == 0.0
    assert np.all(v <= v_max + 1e-12) and np.all(v >= 0)
    # Speeding up and slowing down at most at the tangential share of a_max.
    dv2 = np.diff(v**2)
    assert np.all(np.abs(dv2) <= 2 * a_t * np.diff(s) + 1e-9)
    # ...and as fast as that allows: the trapezoid (or triangle) from rest to rest.
    np.testing.assert_allclose(v, np.minimum(v_max, np.sqrt(2 * a_t * np.minimum(s, s[-1] - s))), atol=1e-9)


def test_speed_profile_stops_where_the_vehicle_waits() -> None:
    # Waypoints at 0, 4, 4 (a wait at 4 m), 10 m.
    path = _straight("auv", 10.0, [0.0, 4.0, 4.0, 10.0], 0.5, 0.3)
    v = speed_profile(path)
    s = path.curve_s
    i = int(np.argmin(np.abs(s - 4.0)))
    assert v[i] == 0.0
    a_t = TANGENTIAL_SHARE * 0.3
    np.testing.assert_allclose(v, np.minimum(0.5, np.sqrt(2 * a_t * np.minimum.reduce([s, np.abs(s - s[i]), s[-1] - s]))), atol=1e-9)


def test_speed_profile_slows_for_curvature() -> None:
    # A 2 m radius arc: lateral acceleration v^2 / r at most the lateral share of a_max.
    path = _circle(2.0, math.pi, 0.8, 0.4)
    v = speed_profile(path)
    kappa = path.curvature()
    np.testing.assert_allclose(kappa, 0.5, rtol=1e-3)
    limit = math.sqrt(LATERAL_SHARE * 0.4 * 2.0)
    assert np.max(v) == pytest.approx(limit, rel=1e-3)
    assert np.all(v <= limit * (1 + 1e-3))


def test_curvature_is_zero_on_a_line() -> None:
    path = _straight("auv", 3.0, [0.0, 3.0], 0.5, 0.3)
    np.testing.assert_allclose(path.curvature(), 0.0, atol=1e-12)
    assert path.length_m == pytest.approx(3.0)


# ----------------------------------------------------------------------------------
# Segment times and synchronization (eqs. 3-4)


def test_segment_time_on_a_line_is_accelerate_cruise_decelerate() -> None:
    length, v_max, a_max = 12.0, 0.5, 0.3
    path = _straight("auv", length, [0.0, length], v_max, a_max, step=0.01)
    a_t = TANGENTIAL_SHARE * a_max
    expected = 2 * v_max / a_t + (length - v_max**2 / a_t) / v_max
    (t,) = segment_times(path)
    assert t == pytest.approx(expected, rel=1e-3)


def test_segment_times_add_up_and_split_at_waypoints() -> None:
    path = _straight("auv", 12.0, [0.0, 3.0, 7.0, 12.0], 0.5, 0.3)
    whole = _straight("auv", 12.0, [0.0, 12.0], 0.5, 0.3)
    times = segment_times(path)
    assert len(times) == 3 and np.all(times > 0)
    assert times.sum() == pytest.approx(segment_times(whole)[0], rel=1e-9)
    # The cruise middle segment: 4 m at 0.5 m/s.
    assert times[1] == pytest.approx(8.0, rel=1e-3)


def test_synchronize_takes_the_slower_vehicle_per_segment() -> None:
    # The ASV is faster on the first segment, the AUV (shorter legs) on the second.
    asv = _straight("asv", 10.0, [0.0, 8.0, 10.0], 0.8, 0.4)
    auv = _straight("auv", 6.0, [0.0, 1.0, 6.0], 0.5, 0.3)
    sync = synchronize([asv, auv])
    t_asv, t_auv = segment_times(asv), segment_times(auv)
    np.testing.assert_allclose(np.diff(sync.knot_times_s), np.maximum(t_asv, t_auv))
    assert sync.knot_times_s[0] == 0.0
    # Eq. 4: each vehicle's segment speed is its segment length over the common duration.
    dt = np.diff(sync.knot_times_s)
    np.testing.assert_allclose(sync.segment_speeds_m_s["asv"], [8.0, 2.0] / dt)
    np.testing.assert_allclose(sync.segment_speeds_m_s["auv"], [1.0, 5.0] / dt)
    for name, path in (("asv", asv), ("auv", auv)):
        assert np.all(sync.segment_speeds_m_s[name] <= path.max_speed_m_s + 1e-9)


def test_synchronize_gives_waits_a_minimum_duration() -> None:
    # Both vehicles wait at the same waypoint: the zero-length segment still lasts.
    a = _straight("asv", 4.0, [0.0, 2.0, 2.0, 4.0], 0.8, 0.4)
    b = _straight("auv", 4.0, [0.0, 2.0, 2.0, 4.0], 0.5, 0.3)
    sync = synchronize([a, b], min_segment_s=0.25)
    assert np.diff(sync.knot_times_s)[1] == pytest.approx(0.25)
    assert sync.segment_speeds_m_s["auv"][1] == 0.0


def test_independent_knots_are_eq_2_per_segment() -> None:
    path = _straight("auv", 10.0, [0.0, 0.5, 0.5, 10.0], 0.5, 0.3)
    knots = independent_knots(path)
    expected = np.cumsum([0.0, trapezoid_time(0.5, 0.3, 0.5), 0.0, trapezoid_time(9.5, 0.3, 0.5)])
    np.testing.assert_allclose(knots, expected)
