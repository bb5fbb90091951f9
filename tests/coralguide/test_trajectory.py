"""Step 4c: sampling the timed plan: times, yaw, and velocities that are the positions' derivative."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from path_samples import circle_path, line_path

from coralguide.coordination import CoordinationPath
from coralguide.timing import VehiclePath
from coralguide.trajectory import Trajectory, heading_yaw, interpolated_yaw, path_yaw, sample_motion, sample_times
from coralguide.warp import shared_warp

PROPERTY = settings(max_examples=100, deadline=None, derandomize=True, database=None)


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


def _timed_pair():
    boat = VehiclePath("asv", circle_path(3.0, math.pi / 2), np.array([0.0, 2.0, 3 * math.pi / 2]), 0.8, 0.4)
    auv = VehiclePath("auv", line_path(4.0), np.array([0.0, 2.0, 4.0]), 0.5, 0.3)
    coord = CoordinationPath(np.stack([boat.sync_s, auv.sync_s]))
    return [boat, auv], coord, shared_warp([boat, auv], coord)


def test_sampled_velocity_is_the_derivative_of_the_sampled_position() -> None:
    vehicles, coord, warp = _timed_pair()
    t = np.linspace(0.0, warp.duration_s, 4001)
    for i, vp in enumerate(vehicles):
        m = sample_motion(vp, coord, i, warp, t)
        np.testing.assert_allclose(m.position[0], vp.path.position([0.0])[0], atol=1e-12)
        np.testing.assert_allclose(m.position[-1], vp.path.position([vp.length_m])[0], atol=1e-9)
        # Central differences of the positions agree with the velocity to second order,
        # and those of the velocity with the acceleration.
        np.testing.assert_allclose(m.velocity[1:-1], np.gradient(m.position, t, axis=0)[1:-1], atol=2e-4)
        np.testing.assert_allclose(m.acceleration[1:-1], np.gradient(m.velocity, t, axis=0)[1:-1], atol=5e-3)


def test_the_boat_faces_along_its_path_and_holds_its_heading_at_rest() -> None:
    vehicles, coord, warp = _timed_pair()
    boat = vehicles[0]
    t = np.linspace(0.0, warp.duration_s, 500)
    m = sample_motion(boat, coord, 0, warp, t)
    yaw = path_yaw(boat, m.s_m, start_yaw_rad=2 * math.pi)
    # The arc starts north and turns right by 90 degrees; unwrapped from the start yaw.
    assert yaw[0] == pytest.approx(2 * math.pi) and yaw[-1] == pytest.approx(2 * math.pi + math.pi / 2)
    moving = np.linalg.norm(m.velocity, axis=1) > 1e-3
    np.testing.assert_allclose(np.cos(yaw[moving]), m.velocity[moving, 0] / np.linalg.norm(m.velocity[moving], axis=1), atol=1e-6)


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
