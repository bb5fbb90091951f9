"""Dubins paths for the ASV: shortest words against an independent construction and known cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from coralguide.dubins import DubinsPath, arc, path_to_point, shortest_path

PROPERTY = settings(max_examples=200, deadline=None, derandomize=True, database=None)

TWO_PI = 2 * math.pi
coord = st.floats(-8.0, 8.0, allow_nan=False)
yaw = st.floats(-math.pi, math.pi, allow_nan=False)
pose = st.tuples(coord, coord, yaw)
radius = st.floats(0.5, 3.0)


def _mod(a: float) -> float:
    """A turn in [0, 2 pi), where a hair below 2 pi (roundoff of a zero turn) is 0."""
    m = a % TWO_PI
    return 0.0 if m > TWO_PI - 1e-9 else m


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % TWO_PI - math.pi)


def _centre(p: tuple[float, float, float], turn: int, r: float) -> np.ndarray:
    """Turning-circle centre; turn +1 increases yaw ('L'), -1 decreases it ('R')."""
    return np.array([p[0] - turn * r * math.sin(p[2]), p[1] + turn * r * math.cos(p[2])])


def _heading_at(c: np.ndarray, q: np.ndarray, turn: int, r: float) -> float:
    """Heading of travel at point q on the circle of centre c."""
    u = turn * (q - c) / r  # = (sin heading, -cos heading)
    return math.atan2(u[0], -u[1])


def _reference_lengths(start: tuple[float, float, float], goal: tuple[float, float, float], r: float) -> list[float]:
    """Lengths of every CSC and CCC candidate, by tangent-line and tangent-circle geometry.

    Written independently of the Shkel-Lumelsky formulas the module uses: by Dubins'
    theorem the shortest path is among these candidates.
    """
    out = []
    for s1 in (1, -1):
        for s2 in (1, -1):
            c1, c2 = _centre(start, s1, r), _centre(goal, s2, r)
            v = c2 - c1
            dist = float(np.linalg.norm(v))
            if s1 == s2:
                if dist < 1e-12:
                    out.append(r * _mod(s1 * (goal[2] - start[2])))
                    continue
                phi = math.atan2(v[1], v[0])
                straight = dist
            else:
                if dist < 2 * r:
                    continue
                straight = math.sqrt(dist * dist - 4 * r * r)
                phi = math.atan2(v[1], v[0]) + math.atan2(2 * s1 * r, straight)
            out.append(r * (_mod(s1 * (phi - start[2])) + _mod(s2 * (goal[2] - phi))) + straight)
    for s in (1, -1):
        c1, c2 = _centre(start, s, r), _centre(goal, s, r)
        v = c2 - c1
        dist = float(np.linalg.norm(v))
        if dist > 4 * r or dist < 1e-12:
            continue
        mid = 0.5 * (c1 + c2)
        normal = np.array([-v[1], v[0]]) / dist
        height = math.sqrt(max(4 * r * r - 0.25 * dist * dist, 0.0))
        for side in (1, -1):
            c3 = mid + side * height * normal
            h1 = _heading_at(c1, 0.5 * (c1 + c3), s, r)
            h2 = _heading_at(c2, 0.5 * (c2 + c3), s, r)
            out.append(r * (_mod(s * (h1 - start[2])) + _mod(-s * (h2 - h1)) + _mod(s * (goal[2] - h2))))
    return out


def _menger_curvature(p: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(p[1:-1] - p[:-2], axis=1)
    b = np.linalg.norm(p[2:] - p[1:-1], axis=1)
    c = np.linalg.norm(p[2:] - p[:-2], axis=1)
    d1, d2 = p[1:-1] - p[:-2], p[2:] - p[:-2]
    cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    return 2 * cross / np.maximum(a * b * c, 1e-300)


# ----------------------------------------------------------------------------------
# Known cases


def test_straight_ahead() -> None:
    path = shortest_path((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), 2.0)
    assert path.length_m == pytest.approx(10.0)
    assert [k for k, length in path.segments if length > 1e-9] == ["S"]


def test_goal_equal_to_start_is_a_zero_length_path() -> None:
    path = shortest_path((1.0, 2.0, 0.3), (1.0, 2.0, 0.3), 1.5)
    assert path.length_m == pytest.approx(0.0, abs=1e-9)


def test_quarter_turn_to_starboard_from_north() -> None:
    # From north, yaw increasing turns to the east: a quarter circle ends at (r, r) facing east.
    r = 2.0
    path = shortest_path((0.0, 0.0, 0.0), (r, r, math.pi / 2), r)
    assert path.length_m == pytest.approx(math.pi * r / 2)
    assert [k for k, length in path.segments if length > 1e-9] == ["L"]


def test_u_turn_is_half_a_circle() -> None:
    r = 1.5
    path = shortest_path((0.0, 0.0, 0.0), (0.0, 2 * r, math.pi), r)
    assert path.length_m == pytest.approx(math.pi * r)


def test_turning_around_in_place_needs_a_ccc_word() -> None:
    # Same position, opposite heading: the shortest way is three arcs.
    r = 1.0
    path = shortest_path((0.0, 0.0, 0.0), (0.0, 0.0, math.pi), r)
    assert "".join(k for k, _ in path.segments) in ("LRL", "RLR")
    assert path.length_m == pytest.approx(min(_reference_lengths((0.0, 0.0, 0.0), (0.0, 0.0, math.pi), r)))


# ----------------------------------------------------------------------------------
# Properties


@PROPERTY
@given(pose, pose, radius)
def test_shortest_word_is_the_shortest_candidate(start: tuple, goal: tuple, r: float) -> None:
    # Goals within roundoff of the start's turning circle at a matching heading are one
    # arc; how they round is up to the module (the ends-at-goal test covers them).
    assume(all(np.linalg.norm(_centre(start, s, r) - _centre(goal, s, r)) > 1e-5 for s in (1, -1)))
    path = shortest_path(start, goal, r)
    assert path.length_m == pytest.approx(min(_reference_lengths(start, goal, r)), rel=1e-6, abs=1e-6)
    assert path.length_m >= math.hypot(goal[0] - start[0], goal[1] - start[1]) - 1e-9


segment_length = st.one_of(st.just(0.0), st.floats(0.0, 12.0))


@PROPERTY
@given(pose, radius, st.sampled_from(["LSL", "RSR", "LSR", "RSL", "LRL", "RLR"]), segment_length, segment_length, segment_length)
def test_no_constructed_path_is_shorter(start: tuple, r: float, word: str, l1: float, l2: float, l3: float) -> None:
    # Any three-segment path (pure arcs and arc-straight pairs included, where the
    # formulas sit on their feasibility boundaries) bounds the shortest from above.
    lengths = [min(x, 2 * math.pi * r * 0.999) if k != "S" else x for k, x in zip(word, (l1, l2, l3))]
    goal = DubinsPath(start, r, tuple(zip(word, lengths))).end_pose()
    assert shortest_path(start, goal, r).length_m <= sum(lengths) + 1e-6


@PROPERTY
@given(pose, pose, radius)
def test_path_ends_at_the_goal_pose(start: tuple, goal: tuple, r: float) -> None:
    path = shortest_path(start, goal, r)
    n, e, y = path.end_pose()
    assert math.hypot(n - goal[0], e - goal[1]) < 1e-6
    assert _angle_diff(y, goal[2]) < 1e-6
    pts, yaws = path.sample(0.1)
    np.testing.assert_allclose(pts[0], start[:2], atol=1e-12)
    np.testing.assert_allclose(pts[-1], goal[:2], atol=1e-6)
    assert _angle_diff(yaws[-1], goal[2]) < 1e-6


@PROPERTY
@given(pose, pose, radius)
def test_reversed_problem_has_the_same_length(start: tuple, goal: tuple, r: float) -> None:
    # (Dubins distance jumps at coincident poses, where adding pi to the yaws can round
    # two different headings into one; those are left to the known cases above.)
    assume(math.hypot(goal[0] - start[0], goal[1] - start[1]) > 1e-6)
    forward = shortest_path(start, goal, r)
    back = shortest_path((goal[0], goal[1], goal[2] + math.pi), (start[0], start[1], start[2] + math.pi), r)
    assert back.length_m == pytest.approx(forward.length_m, rel=1e-6, abs=1e-6)


@PROPERTY
@given(pose, pose, radius, st.floats(0.05, 0.5))
def test_samples_are_close_and_curvature_is_at_most_one_over_r(start: tuple, goal: tuple, r: float, step: float) -> None:
    path = shortest_path(start, goal, r)
    pts, yaws = path.sample(step)
    assert len(pts) == len(yaws)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.all(steps <= step + 1e-9)
    # Yaw turns by at most (arc length) / r <= step / r between samples, and the
    # polyline's own curvature never exceeds 1 / r.
    assert np.all(np.abs(np.diff(yaws)) <= step / r + 1e-9)
    if len(pts) >= 3:
        keep = (steps[:-1] > 1e-6) & (steps[1:] > 1e-6)
        assert np.all(_menger_curvature(pts)[keep] <= (1 + 1e-6) / r)
    # Travel follows the sampled heading.
    moving = steps > 1e-6
    travel = np.arctan2(np.diff(pts[:, 1]), np.diff(pts[:, 0]))[moving]
    mean_yaw = 0.5 * (yaws[:-1] + yaws[1:])[moving]
    assert np.all([_angle_diff(a, b) < 1e-6 + step / r for a, b in zip(travel, mean_yaw)])


@PROPERTY
@given(pose, coord, coord, radius)
def test_path_to_point_is_the_best_turn_then_straight(start: tuple, gn: float, ge: float, r: float) -> None:
    path = path_to_point(start, (gn, ge), r)
    assert path is not None
    n, e, y = path.end_pose()
    assert math.hypot(n - gn, e - ge) < 1e-6
    assert [k for k, _ in path.segments][1] == "S"
    # No Dubins path to the point with any final heading (sampled every degree) is
    # shorter, apart from the CC paths the turn-then-straight family leaves out, which
    # only win for points inside a turning circle.
    headings = np.radians(np.arange(0.0, 360.0, 1.0))
    brute = min(shortest_path(start, (gn, ge, float(h)), r).length_m for h in headings)
    inside_a_circle = any(np.linalg.norm(_centre(start, s, r) - [gn, ge]) < r for s in (1, -1))
    if not inside_a_circle and math.hypot(gn - start[0], ge - start[1]) > 1e-3:
        assert path.length_m <= brute + 1e-6
        assert path.length_m >= brute - r * math.radians(1.0) - 1e-6
        # Its final heading points along the straight leg, away from the last circle.
        assert path.length_m >= math.hypot(gn - start[0], ge - start[1]) - 1e-9


def test_arc_has_the_requested_curvature_and_length() -> None:
    pts, yaws = arc((0.0, 0.0, 0.0), 0.5, 2 * math.pi, 0.05)
    # Curvature 0.5: radius 2, yaw increasing; 2 pi m of it is half a circle, ending
    # 4 m to the east, facing south.
    np.testing.assert_allclose(pts[-1], [0.0, 4.0], atol=1e-9)
    assert yaws[-1] == pytest.approx(math.pi)
    np.testing.assert_allclose(np.linalg.norm(pts - [0.0, 2.0], axis=1), 2.0, atol=1e-9)
    assert np.all(np.linalg.norm(np.diff(pts, axis=0), axis=1) <= 0.05 + 1e-9)
    straight, syaw = arc((1.0, 1.0, math.pi / 2), 0.0, 3.0, 0.5)
    np.testing.assert_allclose(straight[-1], [1.0, 4.0], atol=1e-12)
    np.testing.assert_allclose(syaw, math.pi / 2)


def test_path_sample_skips_zero_length_segments() -> None:
    path = DubinsPath((0.0, 0.0, 0.0), 1.0, (("L", 0.0), ("S", 1.0), ("R", 0.0)))
    pts, yaws = path.sample(0.25)
    assert len(pts) == 5
    np.testing.assert_allclose(pts[:, 0], [0.0, 0.25, 0.5, 0.75, 1.0])
    assert path.length_m == 1.0
