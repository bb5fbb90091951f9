"""Step 4: progress splines, limit ratios and sampling of the timed plan."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.smoothing import arc_lengths
from coralguide.timing import VehiclePath
from coralguide.trajectory import (
    Progress,
    Trajectory,
    heading_yaw,
    interpolated_yaw,
    limit_ratio,
    point_at,
    sample_times,
    sample_vehicle,
    tangent_at,
)

PROPERTY = settings(max_examples=100, deadline=None, derandomize=True, database=None)


def _line(length: float, v_max: float = 0.5, a_max: float = 0.3) -> VehiclePath:
    curve = np.column_stack([np.linspace(0.0, length, 201), np.zeros(201), np.full(201, 4.0)])
    return VehiclePath("auv", curve, arc_lengths(curve), np.array([0.0, length]), v_max, a_max)


def _arc(radius: float = 3.0, v_max: float = 0.8, a_max: float = 0.4, turn_rad: float = math.pi / 2) -> VehiclePath:
    ang = np.linspace(0.0, turn_rad, 400)
    curve = np.column_stack([radius * np.sin(ang), radius * (1 - np.cos(ang)), np.zeros(400)])
    s = arc_lengths(curve)
    return VehiclePath("asv", curve, s, np.array([0.0, s[-1]]), v_max, a_max)


# ----------------------------------------------------------------------------------
# Progress


def test_single_segment_progress_is_the_clamped_cubic() -> None:
    # Rest to rest over T: s = L (3 tau^2 - 2 tau^3).
    length, duration = 6.0, 20.0
    p = Progress(np.array([0.0, duration]), np.array([0.0, length]))
    assert p.kind == "cubic"
    t = np.linspace(0.0, duration, 41)
    tau = t / duration
    np.testing.assert_allclose(p(t), length * (3 * tau**2 - 2 * tau**3), atol=1e-12)
    np.testing.assert_allclose(p(t, 1), 6 * length / duration * tau * (1 - tau), atol=1e-12)
    np.testing.assert_allclose(p(t, 2), 6 * length / duration**2 * (1 - 2 * tau), atol=1e-12)


@PROPERTY
@given(
    st.lists(st.one_of(st.just(0.0), st.floats(0.01, 5.0)), min_size=1, max_size=10),
    st.lists(st.floats(0.5, 10.0), min_size=10, max_size=10),
)
def test_progress_passes_its_knots_and_never_runs_back(steps: list, durations: list) -> None:
    values = np.concatenate([[0.0], np.cumsum(steps)])
    knots = np.concatenate([[0.0], np.cumsum(durations[: len(steps)])])
    p = Progress(knots, values)
    np.testing.assert_allclose(p(knots), values, atol=1e-9)
    t = np.linspace(knots[0], knots[-1], 2000)
    assert np.all(np.diff(p(t)) >= -1e-9)
    assert np.all(p(t, 1) >= -1e-9)
    assert p.total_m == pytest.approx(values[-1])


def test_cubic_progress_is_at_rest_at_both_ends() -> None:
    p = Progress(np.array([0.0, 5.0, 12.0, 20.0]), np.array([0.0, 1.0, 4.0, 6.0]))
    assert p.kind == "cubic"
    np.testing.assert_allclose(p(np.array([0.0, 20.0]), 1), 0.0, atol=1e-12)


def test_waiting_vehicle_gets_the_monotone_interpolant() -> None:
    # Move 5 m, wait 10 s, move 5 m: the clamped cubic would run backwards in the wait.
    p = Progress(np.array([0.0, 10.0, 20.0, 30.0]), np.array([0.0, 5.0, 5.0, 10.0]))
    assert p.kind == "pchip"
    t = np.linspace(10.0, 20.0, 50)
    np.testing.assert_allclose(p(t), 5.0, atol=1e-12)
    np.testing.assert_allclose(p(t, 1), 0.0, atol=1e-12)


def test_monotone_progress_is_at_rest_at_both_ends_too() -> None:
    # The module promises rest at both ends; a real vehicle cannot jump to speed.
    p = Progress(np.array([0.0, 10.0, 20.0, 30.0]), np.array([0.0, 5.0, 5.0, 10.0]))
    np.testing.assert_allclose(p(np.array([0.0, 30.0]), 1), 0.0, atol=1e-9)


def test_progress_is_held_outside_its_time_span() -> None:
    p = Progress(np.array([0.0, 10.0]), np.array([0.0, 3.0]))
    np.testing.assert_allclose(p(np.array([-5.0, 15.0])), [0.0, 3.0])
    np.testing.assert_allclose(p(np.array([-5.0, 15.0]), 1), 0.0, atol=1e-12)


# ----------------------------------------------------------------------------------
# Limits


def test_limit_ratio_on_a_line_is_peak_speed_or_accel_over_the_limit() -> None:
    length, duration = 6.0, 20.0
    path = _line(length, v_max=0.5, a_max=0.3)
    p = Progress(np.array([0.0, duration]), np.array([0.0, length]))
    # Peak speed 1.5 L / T = 0.45 (ratio 0.9); peak accel 6 L / T^2 = 0.09 (ratio 0.3).
    assert limit_ratio(path, p) == pytest.approx(0.9, rel=1e-4)
    fast = Progress(np.array([0.0, 5.0]), np.array([0.0, length]))
    # 5 s: speed 1.8 (ratio 3.6), accel 1.44 (ratio 4.8).
    assert limit_ratio(path, fast) == pytest.approx(4.8, rel=1e-3)


def test_limit_ratio_counts_the_turning_acceleration() -> None:
    # Three quarters of a circle, fast (the speed limit out of reach), so that the
    # turning acceleration at full speed outweighs the speeding up at the start.
    path = _arc(3.0, v_max=5.0, a_max=0.4, turn_rad=1.5 * math.pi)
    length = path.length_m
    duration = 12.0
    p = Progress(np.array([0.0, duration]), np.array([0.0, length]))
    t = np.linspace(0.0, duration, 4001)
    v, a_t = p(t, 1), p(t, 2)
    expected = max(np.max(v) / 5.0, np.max(np.hypot(a_t, v**2 / 3.0)) / 0.4)
    assert limit_ratio(path, p) == pytest.approx(expected, rel=2e-3)
    # On the same progress a straight path of that length is less loaded: no turning.
    straight = limit_ratio(_line(length, 5.0, 0.4), p)
    assert straight == pytest.approx(np.max(np.abs(a_t)) / 0.4, rel=2e-3)
    assert straight < 0.7 * limit_ratio(path, p)


# ----------------------------------------------------------------------------------
# Sampling


@PROPERTY
@given(st.floats(0.05, 300.0), st.sampled_from([0.1, 0.05, 0.2]))
def test_sample_times_are_at_most_dt_apart_and_end_exactly(duration: float, dt: float) -> None:
    t = sample_times(duration, dt)
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(duration, abs=1e-9)
    assert np.all(np.diff(t) <= dt + 1e-9) and np.all(np.diff(t) > 0)


def test_sample_times_of_a_whole_number_of_steps() -> None:
    np.testing.assert_allclose(sample_times(1.0, 0.1), np.arange(11) * 0.1)
    np.testing.assert_allclose(sample_times(1.05, 0.1), np.append(np.arange(11) * 0.1, 1.05))


def test_point_and_tangent_along_a_corner() -> None:
    curve = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0]])
    path = VehiclePath("auv", curve, arc_lengths(curve), np.array([0.0, 4.0]), 0.5, 0.3)
    np.testing.assert_allclose(point_at(path, np.array([0.0, 1.0, 2.0, 3.0, 4.0])), [[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0], [2, 2, 0]])
    tan = tangent_at(path, np.array([0.0, 2.0, 4.0, 1.0]))
    np.testing.assert_allclose(tan[0], [1, 0, 0])
    np.testing.assert_allclose(tan[1], [math.sqrt(0.5), math.sqrt(0.5), 0.0])  # the bisector at the corner
    np.testing.assert_allclose(tan[2], [0, 1, 0])
    np.testing.assert_allclose(np.linalg.norm(tan, axis=1), 1.0)
    # Between the first point and the corner the direction turns continuously.
    assert 0.0 < tan[3, 1] < tan[1, 1]


def test_sampled_velocity_is_the_derivative_of_the_sampled_position() -> None:
    path = _arc(3.0)
    p = Progress(np.array([0.0, 15.0, 30.0]), np.array([0.0, 2.0, path.length_m]))
    t = np.linspace(0.0, 30.0, 3001)
    pos, vel = sample_vehicle(path, p, t)
    np.testing.assert_allclose(pos[0], path.curve[0], atol=1e-12)
    np.testing.assert_allclose(pos[-1], path.curve[-1], atol=1e-9)
    fd = np.gradient(pos, t, axis=0)
    np.testing.assert_allclose(vel[1:-1], fd[1:-1], atol=2e-3)
    np.testing.assert_allclose(np.linalg.norm(vel, axis=1), p(t, 1), atol=1e-9)


def test_heading_yaw_follows_travel_and_holds_while_stopped() -> None:
    vel = np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.3], [-0.5, 0.0, 0.0], [0.0, -0.5, 0.0]])
    yaw = heading_yaw(vel, initial_yaw_rad=0.3)
    # Still at first (initial yaw), east (pi/2), diving straight down (held), south, west:
    # unwrapped, so the turn from south to west continues past pi.
    np.testing.assert_allclose(yaw, [0.3, math.pi / 2, math.pi / 2, math.pi, 3 * math.pi / 2])


def test_interpolated_yaw_turns_the_short_way() -> None:
    frac = np.linspace(0.0, 1.0, 5)
    yaw = interpolated_yaw(frac, math.radians(170.0), math.radians(-170.0))
    np.testing.assert_allclose(np.degrees(yaw), [170.0, 175.0, 180.0, 185.0, 190.0])
    np.testing.assert_allclose(interpolated_yaw(frac, 0.5, None), 0.5)
    np.testing.assert_allclose(interpolated_yaw(np.array([-1.0, 2.0]), 0.0, 1.0), [0.0, 1.0])


def test_trajectory_duration() -> None:
    t = sample_times(12.34, 0.1)
    traj = Trajectory(t, {}, {}, {}, np.array([0.0, 12.34]), {})
    assert traj.duration_s == pytest.approx(12.34)
