"""Path smoothing: shortcuts, continuous-curvature Bezier corners (eq. 1), the boat's curvature averaging, arc lengths and projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.smoothing import arc_lengths, bezier, blend_corners, corner_blend, project_to_curve, shortcut, smooth_heading

PROPERTY = settings(max_examples=100, deadline=None, derandomize=True, database=None)
FEW = settings(max_examples=40, deadline=None, derandomize=True, database=None)

L_PATH = np.array([[0.0, 0.0, 2.0], [5.0, 0.0, 2.0], [5.0, 5.0, 2.0]])


def _distance_to_polyline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest segment of ``poly``."""
    best = np.full(len(points), np.inf)
    for a, b in zip(poly[:-1], poly[1:]):
        ab = b - a
        t = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * ab), axis=1))
    return best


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
# Continuous-curvature corners (cubic Bezier pairs, eq. 1 with n = 3)


def _fine(path, step: float = 0.005) -> np.ndarray:
    return np.linspace(0.0, path.length_m, max(3, int(path.length_m / step)))


def _assert_c2_and_faithful(path, speed_tolerance: float = 1e-3) -> None:
    """Position, tangent and curvature continuous at every node (left and right limits),
    unit speed, and no curvature between nodes beyond what the nodes carry."""
    nodes = path.nodes_s[1:-1]
    eps = 1e-7
    for nu in (0, 1, 2):
        left, right = path.derivative(nodes - eps, nu) if nu else path.position(nodes - eps), path.derivative(nodes + eps, nu) if nu else path.position(nodes + eps)
        assert np.max(np.linalg.norm(left - right, axis=1), initial=0.0) <= 1e-4 * (1.0 + np.abs(right).max(initial=0.0))
    s = _fine(path)
    np.testing.assert_allclose(np.linalg.norm(path.derivative(s, 1), axis=1), 1.0, atol=speed_tolerance)
    node_kappa = np.linalg.norm(path.derivative(path.nodes_s, 2), axis=1)
    assert path.curvature(s).max() <= 1.02 * node_kappa.max() + 1e-9


def test_corner_blend_leaves_and_joins_its_segments_without_curvature() -> None:
    q = np.array([5.0, 0.0, 2.0])
    first, second = corner_blend(q, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), 1.0)
    # B0, B1, B2 on the incoming segment, E2, E1, E0 on the outgoing one, d = 1 m from the corner.
    np.testing.assert_allclose(first[0], [4.0, 0.0, 2.0])
    np.testing.assert_allclose(second[-1], [5.0, 1.0, 2.0])
    assert np.allclose(first[:3, 1], 0.0) and np.allclose(second[1:, 0], 5.0)
    np.testing.assert_allclose(first[-1], second[0])
    path = blend_corners(L_PATH, lambda p: True, max_delta_m=1.0)
    s = _fine(path)
    k = path.curvature(s)
    # Zero curvature on the straight parts and at the blend's ends, one peak in between.
    assert k[s < 3.9].max() < 1e-6 and k[s > path.length_m - 3.9].max() < 1e-6
    peak = int(np.argmax(k))
    assert np.all(np.diff(k[: peak + 1][s[: peak + 1] > 4.0]) >= -1e-6)
    _assert_c2_and_faithful(path)


def test_blended_corner_stays_inside_its_triangle() -> None:
    path = blend_corners(L_PATH, lambda p: True, max_delta_m=1.0)
    _, pts = path.samples(0.01)
    inside = pts[(pts[:, 0] > 4.0 - 1e-9) & (pts[:, 1] < 1.0 + 1e-9)]
    # Triangle (4, 0), (5, 0), (5, 1): x <= 5, y >= 0, and on the corner's side of x - y = 4.
    assert len(inside) > 10
    assert np.all(inside[:, 0] <= 5.0 + 1e-9) and np.all(inside[:, 1] >= -1e-9)
    assert np.all(inside[:, 0] - inside[:, 1] >= 4.0 - 1e-9)


def test_unsafe_corner_halves_the_blend_until_clear() -> None:
    # Keep out of a disc of radius 0.5 around (4.45, 0.55), which the polyline clears
    # (by 0.05 m) and the 1 m blend cuts into.
    centre = np.array([4.45, 0.55])
    ok = lambda p: bool(np.all(np.linalg.norm(p[:, :2] - centre, axis=1) >= 0.5))  # noqa: E731
    assert not ok(blend_corners(L_PATH, lambda p: True, max_delta_m=1.0).samples(0.01)[1])
    path = blend_corners(L_PATH, ok, max_delta_m=1.0)
    _, pts = path.samples(0.01)
    assert ok(pts)
    assert path.length_m > blend_corners(L_PATH, lambda p: True, max_delta_m=1.0).length_m


def test_a_path_that_turns_straight_back_cannot_be_blended() -> None:
    with pytest.raises(ValueError, match="turns straight back"):
        blend_corners(np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0], [0.5, 0.0, 1.0]]), lambda p: True)


def test_repeated_points_do_not_hide_the_corner() -> None:
    pts = np.array([[0.0, 0.0, 2.0], [5.0, 0.0, 2.0], [5.0, 0.0, 2.0], [5.0, 5.0, 2.0]])
    path = blend_corners(pts, lambda p: True)
    assert path.curvature(_fine(path)).max() > 0.5
    np.testing.assert_allclose(path.length_m, blend_corners(L_PATH, lambda p: True).length_m)


_polyline = st.lists(
    st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(0, 6)), min_size=2, max_size=7
).map(np.array).filter(
    lambda p: np.all(np.linalg.norm(np.diff(p, axis=0), axis=1) > 0.3)
    and all(
        float((b - a) @ (c - b)) / (np.linalg.norm(b - a) * np.linalg.norm(c - b)) > -0.97
        for a, b, c in zip(p[:-2], p[1:-1], p[2:])
    )
)


@FEW
@given(_polyline, st.floats(0.1, 2.0))
def test_blended_path_is_c2_by_arc_length_through_the_polyline_ends(pts: np.ndarray, max_delta: float) -> None:
    path = blend_corners(pts, lambda p: True, max_delta_m=max_delta)
    np.testing.assert_allclose(path.position([0.0, path.length_m]), pts[[0, -1]], atol=1e-9)
    _assert_c2_and_faithful(path)
    # Parametrized by arc length, shorter than the polyline by the cut corners.
    s = _fine(path)
    assert path.length_m <= arc_lengths(pts)[-1] + 1e-9
    chords = np.linalg.norm(np.diff(path.position(s), axis=0), axis=1).sum()
    # A chord of an arc of curvature k and length h is short by k^2 h^3 / 24: sharp blends sum that.
    h, kappa = np.diff(s), path.curvature(s)
    deficit = float(np.sum(np.maximum(kappa[:-1], kappa[1:]) ** 2 * h**3) / 24.0)
    assert path.length_m - 2.0 * deficit - 1e-6 <= chords <= path.length_m + 1e-9
    # Every point within max_delta of the polyline.
    _, dense = path.samples(0.02)
    assert np.all(_distance_to_polyline(dense, pts) <= max_delta + 1e-9)


# ----------------------------------------------------------------------------------
# The boat: curvature averaging of a search path made of arcs


def _arc_path(start: tuple[float, float, float], pieces: list[tuple[float, float]], step: float = 0.25) -> tuple[np.ndarray, float]:
    """Points every ``step`` along arcs (curvature, length) joined tangentially, and the end heading."""
    n, e, yaw = start
    pts = [[n, e, 0.0]]
    for kappa, length in pieces:
        count = max(1, int(math.ceil(length / step)))
        h = length / count
        for _ in range(count):
            if abs(kappa) < 1e-12:
                n, e = n + h * math.cos(yaw), e + h * math.sin(yaw)
            else:
                yaw2 = yaw + kappa * h
                n += (math.sin(yaw2) - math.sin(yaw)) / kappa
                e += (math.cos(yaw) - math.cos(yaw2)) / kappa
                yaw = yaw2
            pts.append([n, e, 0.0])
    return np.array(pts), yaw


_arcs = st.lists(st.tuples(st.sampled_from([-1.0, -0.5, 0.0, 0.5, 1.0]), st.floats(0.3, 3.0)), min_size=1, max_size=8).filter(
    lambda pieces: sum(length for _, length in pieces) >= 2.0
)


@FEW
@given(_arcs, st.floats(-math.pi, math.pi), st.floats(0.25, 0.8))
def test_boat_path_keeps_its_turning_radius_ends_and_headings(pieces: list, yaw0: float, window: float) -> None:
    pts, yaw_end = _arc_path((1.0, -2.0, yaw0), pieces)
    path = smooth_heading(pts, yaw0, yaw_end, lambda p, samples: True, max_curvature=1.0, window_m=window)
    np.testing.assert_allclose(path.position([0.0, path.length_m]), pts[[0, -1]], atol=1e-9)
    heading = path.heading(np.array([0.0, path.length_m]))
    assert abs((heading[0] - yaw0 + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    assert abs((heading[1] - yaw_end + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    s = _fine(path)
    k = path.curvature(s)
    # The arcs turn at radius 1 m at most. With continuous curvature, the same ends and
    # headings need a slightly tighter turn somewhere (the correction of the end drift;
    # a few per cent on short paths): the planner's search turns 5 % wider than the boat can.
    assert k.max() <= 1.0 * 1.05
    _assert_c2_and_faithful(path)
    # On the surface, close to the search's path, and as long (arc length is kept).
    assert np.allclose(path.position(s)[:, 2], 0.0)
    _, dense = path.samples(0.02)
    assert np.all(_distance_to_polyline(dense, pts) <= 0.1)
    assert path.length_m == pytest.approx(arc_lengths(pts)[-1], rel=0.01)


def test_boat_path_rejected_by_its_check_gets_a_narrower_window() -> None:
    pts, yaw_end = _arc_path((0.0, 0.0, 0.0), [(0.0, 2.0), (1.0, 1.5), (-1.0, 1.5), (0.0, 2.0)])
    seen = []

    def ok(path, samples) -> bool:
        seen.append(path)
        return len(seen) >= 3

    path = smooth_heading(pts, 0.0, yaw_end, ok, window_m=0.8)
    assert path is seen[2] and len(seen) == 3
    # A narrower window follows the arcs more closely.
    apart = [_distance_to_polyline(p.samples(0.02)[1], pts).max() for p in seen]
    assert apart[0] > apart[1] > apart[2]


def test_boat_path_over_its_curvature_bound_keeps_the_least_bent_attempt() -> None:
    pts, yaw_end = _arc_path((0.0, 0.0, 0.0), [(1.0, 2.0), (0.0, 1.0)])
    tries = [smooth_heading(pts, 0.0, yaw_end, lambda p, samples: True, window_m=w, halvings=0) for w in (0.6, 0.3, 0.15)]
    bends = [p.curvature(_fine(p)).max() for p in tries]
    # The arc itself turns at 1/m: no window brings it to 0.5; the least bent is kept.
    path = smooth_heading(pts, 0.0, yaw_end, lambda p, samples: True, max_curvature=0.5, window_m=0.6, halvings=2)
    assert path.curvature(_fine(path)).max() == pytest.approx(min(bends), rel=1e-6)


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
