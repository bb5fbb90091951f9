"""Following a plan: interpolation between samples, clamping, progress."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mission.executor.plan_track import PlanTrack, lag_s
from tests.support.mission_samples import planned

TRACK = PlanTrack(planned("bop"))


def test_samples_are_reproduced_exactly():
    plan = TRACK.plan
    for i in (0, 7, len(plan.t_s) // 2, len(plan.t_s) - 1):
        for v in ("asv", "auv"):
            point = TRACK.at(v, float(plan.t_s[i]))
            assert np.allclose(point.position_ned, plan.position[v][i], atol=1e-9)


@given(st.floats(0.05, 40.0))
@settings(max_examples=60, deadline=None)
def test_velocity_is_the_derivative_of_the_interpolated_position(t):
    h = 1e-4
    for v in ("asv", "auv"):
        numeric = (TRACK.at(v, t + h).position_ned - TRACK.at(v, t - h).position_ned) / (2 * h)
        assert np.allclose(TRACK.at(v, t).velocity_ned, numeric, atol=2e-3)


def test_before_and_after_the_plan_the_vehicle_rests_at_its_ends():
    for v in ("asv", "auv"):
        assert np.allclose(TRACK.at(v, -5.0).position_ned, TRACK.start(v)) and not TRACK.at(v, -5.0).velocity_ned.any()
        assert np.allclose(TRACK.at(v, 1e6).position_ned, TRACK.goal(v)) and not TRACK.at(v, 1e6).velocity_ned.any()


def test_waypoint_index_counts_the_ones_reached():
    times = TRACK.waypoint_t_s
    assert TRACK.waypoint_index(-1.0) == 0
    assert TRACK.waypoint_index(float(times[2]) + 0.01) == 3
    assert TRACK.waypoint_index(TRACK.duration_s + 1) == TRACK.waypoint_count


@given(st.floats(2.0, 40.0), st.floats(-1.5, 1.5))
@settings(max_examples=60, deadline=None)
def test_progress_finds_the_plan_time_of_a_position_on_the_path(t, offset):
    for v in ("asv", "auv"):
        on_path = TRACK.at(v, t + offset).position_ned
        found = TRACK.progress_s(v, t, on_path, time_weight_m_s=0.1)
        # the true time costs 0.1 m/s * |offset|; the answer is no worse, up to the 0.1 s sample grid
        assert np.linalg.norm(TRACK.at(v, found).position_ned - on_path) <= 0.1 * abs(offset) + 0.05
        exact = TRACK.progress_s(v, t, on_path, time_weight_m_s=0.0)
        assert np.linalg.norm(TRACK.at(v, exact).position_ned - on_path) <= 0.05


def test_lag_is_along_track_distance_over_speed():
    point = TRACK.at("auv", 20.0)
    speed = np.linalg.norm(point.velocity_ned)
    behind = point.position_ned - point.velocity_ned / speed * 0.1
    assert lag_s(point, behind) == pytest.approx(0.1 / speed)
    assert lag_s(point, point.position_ned + np.array([0, 0, 1.0]) * 0) == 0.0
