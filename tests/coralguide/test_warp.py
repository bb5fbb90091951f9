"""The shared time law (step 4b): both vehicles within speed and total acceleration, C2 clock."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from path_samples import circle_path, line_path

from coralguide.coordination import CoordinationPath
from coralguide.smoothing import blend_corners
from coralguide.timing import VehiclePath, trapezoid_time
from coralguide.warp import WarpSettings, motion, shared_warp

PROPERTY = settings(max_examples=40, deadline=None, derandomize=True, database=None)


def _pair(paths: dict, limits: dict, steps: dict) -> tuple[list[VehiclePath], CoordinationPath]:
    """Vehicles on ``paths`` with synchronized steps (fractions of each path per step)."""
    vps = []
    for v, path in paths.items():
        frac = np.concatenate([[0.0], np.cumsum(steps[v])])
        vps.append(VehiclePath(v, path, frac / frac[-1] * path.length_m, *limits[v]))
    return vps, CoordinationPath(np.stack([vp.sync_s for vp in vps]))


def _dense_motion(pair, warp, step_s: float = 0.01):
    vps, coord = pair
    t = np.linspace(0.0, warp.duration_s, max(3, int(warp.duration_s / step_s)))
    sigma, rate, rate_dot = warp(t), warp(t, 1), warp(t, 2)
    return t, sigma, rate, [motion(vp, coord, i, sigma, rate, rate_dot) for i, vp in enumerate(vps)]


_polyline = st.lists(st.tuples(st.floats(-6, 6), st.floats(-6, 6), st.floats(1, 5)), min_size=2, max_size=5).map(np.array).filter(
    lambda p: np.all(np.linalg.norm(np.diff(p, axis=0), axis=1) > 0.5)
    and all(float((b - a) @ (c - b)) / (np.linalg.norm(b - a) * np.linalg.norm(c - b)) > -0.9 for a, b, c in zip(p[:-2], p[1:-1], p[2:]))
)
_steps = st.lists(st.tuples(st.one_of(st.just(0.0), st.floats(0.2, 1.0)), st.one_of(st.just(0.0), st.floats(0.2, 1.0))), min_size=1, max_size=10).filter(
    lambda s: all(a + b > 0 for a, b in s) and sum(a for a, _ in s) > 0 and sum(b for _, b in s) > 0
)


@PROPERTY
@given(_polyline, _polyline, _steps)
def test_both_vehicles_keep_their_limits_everywhere(first: np.ndarray, second: np.ndarray, steps: list) -> None:
    paths = {"asv": blend_corners(first, lambda p: True), "auv": blend_corners(second, lambda p: True)}
    limits = {"asv": (0.8, 0.4), "auv": (0.5, 0.3)}
    pair = _pair(paths, limits, {"asv": [a for a, _ in steps], "auv": [b for _, b in steps]})
    warp = shared_warp(*pair)
    t, sigma, rate, motions = _dense_motion(pair, warp)
    assert sigma[0] == pytest.approx(0.0, abs=1e-9) and sigma[-1] == pytest.approx(warp.span_m, rel=1e-9)
    assert np.all(rate[1:-1] > 0) and np.all(np.diff(sigma) > 0)
    for vp, m in zip(pair[0], motions):
        # Speed, and total acceleration (along and across the path), within the limits.
        assert np.linalg.norm(m.velocity, axis=1).max() <= vp.max_speed_m_s * (1 + 1e-6)
        assert np.linalg.norm(m.acceleration, axis=1).max() <= vp.max_accel_m_s2 * (1 + 1e-6)
        # At rest at both ends, with no acceleration, at the path's ends.
        np.testing.assert_allclose(m.velocity[[0, -1]], 0.0, atol=1e-9)
        np.testing.assert_allclose(m.acceleration[[0, -1]], 0.0, atol=1e-9)
        np.testing.assert_allclose(m.position[[0, -1]], vp.path.position([0.0, vp.length_m]), atol=1e-9)
        # Never faster than the path at top speed allows.
        assert warp.duration_s >= vp.length_m / vp.max_speed_m_s
    # The clock is C2: its rate and its rate's rate continuous at the Hermite nodes.
    nodes, eps = warp.t_nodes[1:-1], 1e-9
    for nu in (1, 2):
        assert np.allclose(warp(nodes - eps, nu), warp(nodes + eps, nu), atol=1e-5)


@PROPERTY
@given(st.floats(3.0, 30.0), st.floats(0.2, 1.5), st.floats(0.1, 0.6))
def test_a_straight_run_is_nearly_as_fast_as_the_trapezoid(length: float, v_max: float, a_max: float) -> None:
    # Both vehicles on the same line: the clock reaches eq. (2)'s accelerate-cruise-brake
    # time within what the jerk-limited start and stop and the planning margin cost.
    pair = _pair({"asv": line_path(length), "auv": line_path(length)}, {"asv": (v_max, a_max), "auv": (v_max, a_max)}, {"asv": [1.0], "auv": [1.0]})
    warp = shared_warp(*pair)
    best = 2 * trapezoid_time(length / 2, a_max, v_max)
    # The jerk-limited start and stop (1 m/s^3) add up to a_max / jerk each.
    assert best <= warp.duration_s <= (best + 2 * a_max / 1.0) / WarpSettings().margin * 1.12
    _, _, _, motions = _dense_motion(pair, warp)
    peak = np.linalg.norm(motions[0].velocity, axis=1).max()
    reachable = math.sqrt(a_max * length)  # triangle profile's peak
    assert peak >= 0.8 * min(v_max, reachable)


def test_a_limit_that_binds_one_vehicle_slows_its_partner() -> None:
    # The boat turns a full circle of 1 m radius while the AUV goes straight half as far;
    # both synchronized on three equal steps, so the boat sets the pace. The turn's normal
    # acceleration (v^2 / r) slows the boat, and the shared clock slows the AUV with it.
    limits = {"asv": (0.8, 0.4), "auv": (0.5, 0.3)}
    steps = {"asv": [1.0, 1.0, 1.0], "auv": [1.0, 1.0, 1.0]}
    turning = _pair({"asv": circle_path(1.0, 2 * math.pi), "auv": line_path(math.pi)}, limits, steps)
    straight = _pair({"asv": line_path(2 * math.pi, down_m=0.0), "auv": line_path(math.pi)}, limits, steps)
    w_turn, w_line = shared_warp(*turning), shared_warp(*straight)
    assert w_turn.duration_s > w_line.duration_s * 1.05
    _, _, _, m_turn = _dense_motion(turning, w_turn)
    _, _, _, m_line = _dense_motion(straight, w_line)
    boat_turn = np.linalg.norm(m_turn[0].velocity, axis=1)
    # The boat's speed in the turn is bounded by sqrt(a_max * r) = 0.63 m/s...
    assert boat_turn.max() <= math.sqrt(0.4 * 1.0) + 1e-6
    # ...and the AUV, whose own path is the same straight line in both, is held back too.
    assert np.linalg.norm(m_turn[1].velocity, axis=1).max() < np.linalg.norm(m_line[1].velocity, axis=1).max()
