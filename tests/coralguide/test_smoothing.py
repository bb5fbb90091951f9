"""Path smoothing: shortcuts, Bezier corners (eq. 1), arc lengths and projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.smoothing import arc_lengths, bezier, project_to_curve, round_corners, shortcut

PROPERTY = settings(max_examples=100, deadline=None, derandomize=True, database=None)

L_PATH = np.array([[0.0, 0.0, 2.0], [5.0, 0.0, 2.0], [5.0, 5.0, 2.0]])


def _distance_to_polyline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest segment of ``poly``."""
    best = np.full(len(points), np.inf)
    for a, b in zip(poly[:-1], poly[1:]):
        ab = b - a
        t = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * ab), axis=1))
    return best


def _passes_through(curve: np.ndarray, point: np.ndarray) -> bool:
    return bool(np.min(np.linalg.norm(curve - point, axis=1)) < 1e-9)


# ----------------------------------------------------------------------------------
# Bezier curves (eq. 1)


def test_quadratic_bezier_is_eq_1() -> None:
    a, q, b = np.array([0.0, 0.0]), np.array([1.0, 2.0]), np.array([3.0, 0.0])
    t = np.linspace(0.0, 1.0, 11)
    expected = (1 - t)[:, None] ** 2 * a + 2 * ((1 - t) * t)[:, None] * q + (t**2)[:, None] * b
    np.testing.assert_allclose(bezier(np.stack([a, q, b]), t), expected, atol=1e-12)


@PROPERTY
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=5))
def test_bezier_starts_and_ends_on_its_end_points_inside_the_hull(cps: list) -> None:
    cp = np.array(cps)
    t = np.linspace(0.0, 1.0, 50)
    curve = bezier(cp, t)
    np.testing.assert_allclose(curve[0], cp[0], atol=1e-12)
    np.testing.assert_allclose(curve[-1], cp[-1], atol=1e-12)
    # Convex hull property, checked on each axis.
    assert np.all(curve >= cp.min(axis=0) - 1e-9) and np.all(curve <= cp.max(axis=0) + 1e-9)


# ----------------------------------------------------------------------------------
# Shortcuts


def test_shortcut_with_everything_allowed_keeps_the_ends() -> None:
    assert shortcut(7, lambda i, j: True) == [0, 6]
    assert shortcut(1, lambda i, j: True) == [0]
    assert shortcut(2, lambda i, j: False) == [0, 1]


def test_shortcut_with_nothing_allowed_keeps_every_point() -> None:
    assert shortcut(5, lambda i, j: False) == [0, 1, 2, 3, 4]


@PROPERTY
@given(st.integers(2, 30), st.sets(st.tuples(st.integers(0, 29), st.integers(0, 29)), max_size=200))
def test_shortcut_keeps_only_allowed_jumps_greedily(count: int, allowed: set) -> None:
    ok = lambda i, j: (i, j) in allowed  # noqa: E731
    kept = shortcut(count, ok)
    assert kept[0] == 0 and kept[-1] == count - 1
    assert all(j > i for i, j in zip(kept[:-1], kept[1:]))
    for i, j in zip(kept[:-1], kept[1:]):
        # Neighbours are always joined; longer jumps only if the predicate allowed them,
        # and each stretch stops where the next one would have been refused.
        assert j == i + 1 or ok(i, j)
        if j < count - 1:
            assert not ok(i, j + 1)


def test_shortcut_pulls_a_grid_path_around_a_box_straight() -> None:
    # A staircase path around the square [2, 4] x [2, 4]; segments may not cross it.
    path = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [4, 0], [5, 0], [5, 1], [5, 2], [5, 3], [5, 4], [5, 5], [5, 6]], float)

    def clear(i: int, j: int) -> bool:
        s = np.linspace(0.0, 1.0, 200)[:, None]
        seg = path[i] + s * (path[j] - path[i])
        return not np.any((seg[:, 0] > 2) & (seg[:, 0] < 4) & (seg[:, 1] > 2) & (seg[:, 1] < 4))

    kept = shortcut(len(path), clear)
    assert kept[0] == 0 and kept[-1] == len(path) - 1
    assert len(kept) <= 3
    assert all(clear(i, j) for i, j in zip(kept[:-1], kept[1:]))


# ----------------------------------------------------------------------------------
# Rounded corners


def test_corner_is_rounded_by_a_bezier_inside_its_triangle() -> None:
    curve = round_corners(L_PATH, lambda pts: True, max_delta_m=1.0, step_m=0.1)
    np.testing.assert_allclose(curve[0], L_PATH[0])
    np.testing.assert_allclose(curve[-1], L_PATH[-1])
    assert np.all(np.linalg.norm(np.diff(curve, axis=0), axis=1) <= 0.1 + 1e-9)
    corner = L_PATH[1]
    # The curve misses the corner by the Bezier midpoint's offset: |A + B - 2Q| / 4.
    assert np.min(np.linalg.norm(curve - corner, axis=1)) == pytest.approx(math.sqrt(2) / 4, abs=0.01)
    # It leaves the polyline 1 m before the corner and rejoins it 1 m after.
    off = _distance_to_polyline(curve, L_PATH) > 1e-6
    assert np.all(np.linalg.norm(curve[off] - corner, axis=1) <= 1.0 + 1e-9)
    # Inside the triangle A-Q-B: never beyond the corner on either axis.
    assert np.all(curve[:, 0] <= 5.0 + 1e-9) and np.all(curve[:, 1] >= -1e-9)
    np.testing.assert_allclose(curve[:, 2], 2.0)


def test_unsafe_corner_halves_delta_until_clear() -> None:
    corner = L_PATH[1]
    seen = []

    def near_corner(pts: np.ndarray) -> bool:
        seen.append(float(np.max(np.linalg.norm(pts - corner, axis=1))))
        return bool(np.all(np.linalg.norm(pts - corner, axis=1) <= 0.6))

    curve = round_corners(L_PATH, near_corner, max_delta_m=1.0, step_m=0.05)
    assert seen[:2] == pytest.approx([1.0, 0.5])
    assert np.min(np.linalg.norm(curve - corner, axis=1)) == pytest.approx(0.5 * math.sqrt(2) / 4, abs=0.01)


def test_corner_that_cannot_be_rounded_stays_sharp() -> None:
    curve = round_corners(L_PATH, lambda pts: False, step_m=0.1)
    assert _passes_through(curve, L_PATH[1])
    assert np.max(_distance_to_polyline(curve, L_PATH)) < 1e-9


def test_gentle_corner_stays_on_the_path_when_it_may_not_be_rounded() -> None:
    # A 1.5 degree bend between two 10 m legs. Rounding is refused, so the curve must
    # keep the corner: cutting it would leave the checked path by about 13 cm.
    bend = math.radians(1.5)
    poly = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0 + 10.0 * math.cos(bend), 10.0 * math.sin(bend), 0.0]])
    curve = round_corners(poly, lambda pts: False, step_m=0.1)
    assert np.max(_distance_to_polyline(curve, poly)) < 1e-6


def test_repeated_points_do_not_cut_the_corner() -> None:
    poly = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 0.0, 0.0], [5.0, 5.0, 0.0]])
    curve = round_corners(poly, lambda pts: False, step_m=0.1)
    assert np.max(_distance_to_polyline(curve, poly)) < 1e-6


@PROPERTY
@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(0, 10)), min_size=2, max_size=8), st.floats(0.05, 0.5))
def test_rounded_curve_is_dense_and_keeps_both_ends(pts: list, step: float) -> None:
    poly = np.array(pts)
    curve = round_corners(poly, lambda p: True, max_delta_m=1.0, step_m=step)
    np.testing.assert_allclose(curve[0], poly[0], atol=1e-12)
    np.testing.assert_allclose(curve[-1], poly[-1], atol=1e-9)
    steps = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    assert np.all(steps <= step + 1e-9)
    assert np.all(steps > 1e-9)  # no repeated samples
    # Each rounded corner stays within max_delta of its corner, so the curve stays
    # within 1 m of the polyline.
    assert np.max(_distance_to_polyline(curve, poly)) <= 1.0 + 1e-9


def test_two_points_are_densified() -> None:
    curve = round_corners(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), lambda p: True, step_m=0.3)
    np.testing.assert_allclose(curve[:, 0], [0.0, 0.25, 0.5, 0.75, 1.0])


# ----------------------------------------------------------------------------------
# Arc length and projection


def test_arc_lengths() -> None:
    pts = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 1.0]])
    np.testing.assert_allclose(arc_lengths(pts), [0.0, 5.0, 6.0])


def test_project_to_curve_finds_nearest_positions_monotonically() -> None:
    curve = np.column_stack([np.linspace(0.0, 10.0, 101), np.zeros(101), np.zeros(101)])
    s = arc_lengths(curve)
    pts = np.array([[1.02, 0.3, 0.0], [4.0, -0.1, 0.0], [3.0, 0.0, 0.0], [9.96, 0.0, 0.0]])
    out = project_to_curve(curve, s, pts, np.array([1.0, 4.0, 3.0, 10.0]), window_m=1.0)
    # Nearest samples, but never going back: the third point stays at the second's 4.0.
    np.testing.assert_allclose(out, [1.0, 4.0, 4.0, 10.0], atol=1e-9)
    assert np.all(np.diff(out) >= 0)


def test_project_to_curve_searches_only_its_window() -> None:
    # A U-shaped curve: the point near the start is also near the return leg; the
    # window around the guess picks the leg the vehicle is on.
    leg = np.linspace(0.0, 5.0, 51)
    curve = np.concatenate([np.column_stack([leg, np.zeros(51)]), np.column_stack([leg[::-1], np.full(51, 0.4)])[1:]])
    curve = np.column_stack([curve, np.zeros(len(curve))])
    s = arc_lengths(curve)
    out = project_to_curve(curve, s, np.array([[1.0, 0.3, 0.0]]), np.array([9.0]), window_m=1.0)
    assert out[0] == pytest.approx(s[np.argmin(np.abs(s - 9.4))], abs=0.11)
