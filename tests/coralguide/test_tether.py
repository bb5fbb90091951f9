"""The length-constrained catenary tether: shape properties for random attachment points."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from coralguide.tether import catenary_batch, catenary_points, polyline_length

PROPERTY = settings(max_examples=150, deadline=None, derandomize=True, database=None)

coord = st.floats(-10.0, 10.0, allow_nan=False)
point = st.tuples(coord, coord, st.floats(0.0, 10.0, allow_nan=False)).map(np.array)
# Slack factor: tether length over the chord. Near 1 the cable is almost taut, at 3 it
# hangs in a deep U.
slack = st.floats(1.001, 3.0)


def _slack_pair(p1: np.ndarray, p2: np.ndarray) -> None:
    """Skip (near-)vertical pairs; they have their own test."""
    assume(math.hypot(*(p2 - p1)[:2]) > 1e-3)


def _horizontal_offsets(points: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offset along the horizontal chord direction and distance off the vertical plane."""
    d = p2[:2] - p1[:2]
    u = d / np.linalg.norm(d)
    rel = points[:, :2] - p1[:2]
    along = rel @ u
    across = rel @ np.array([-u[1], u[0]])
    return along, across


# ----------------------------------------------------------------------------------
# Slack cable


@PROPERTY
@given(point, point, slack)
def test_endpoints_are_exact(p1: np.ndarray, p2: np.ndarray, factor: float) -> None:
    length = max(np.linalg.norm(p2 - p1), 0.1) * factor
    pts = catenary_points(p1, p2, length, 32)
    assert pts.shape == (32, 3)
    np.testing.assert_allclose(pts[0], p1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(pts[-1], p2, rtol=0, atol=1e-9)


@PROPERTY
@given(point, point, slack)
def test_curve_length_matches_the_tether_length(p1: np.ndarray, p2: np.ndarray, factor: float) -> None:
    _slack_pair(p1, p2)
    length = np.linalg.norm(p2 - p1) * factor
    assume(length > 0.05)
    pts = catenary_points(p1, p2, length, 2001)
    assert np.all(np.isfinite(pts))
    measured = float(polyline_length(pts))
    # A polyline through points on the curve is never longer than the curve.
    assert measured <= length * (1 + 1e-9)
    assert measured == pytest.approx(length, rel=0.01)


@PROPERTY
@given(point, point, slack)
def test_points_are_equidistant_in_arc_length(p1: np.ndarray, p2: np.ndarray, factor: float) -> None:
    # Subdividing every arc between neighbouring lumped points 200 times: each piece of
    # the fine polyline must then be as long as the arc it stands for, L / (N - 1).
    _slack_pair(p1, p2)
    length = np.linalg.norm(p2 - p1) * factor
    assume(length > 0.05)
    n, k = 12, 200  # a 40-piece polyline fell 1.1 % short of a deep U's arc
    coarse = catenary_points(p1, p2, length, n)
    fine = catenary_points(p1, p2, length, k * (n - 1) + 1)
    np.testing.assert_allclose(fine[::k], coarse, rtol=0, atol=1e-7)
    pieces = polyline_length(fine.reshape(-1, 3)[:-1].reshape(n - 1, k, 3))
    last_steps = np.linalg.norm(fine[k::k] - fine[k - 1 :: k][: n - 1], axis=1)
    arcs = pieces + last_steps
    spacing = length / (n - 1)
    assert np.all(arcs <= spacing * (1 + 1e-9))
    np.testing.assert_allclose(arcs, spacing, rtol=0.01)


@PROPERTY
@given(point, point, slack)
def test_cable_hangs_in_the_vertical_plane_below_its_chord(p1: np.ndarray, p2: np.ndarray, factor: float) -> None:
    _slack_pair(p1, p2)
    length = np.linalg.norm(p2 - p1) * factor
    batch = catenary_batch(p1[None], p2[None], length, 64)
    pts = batch.points[0]
    assert not batch.taut[0] and not batch.overstretched[0]
    assert 0 < batch.sag_parameter_m[0] < np.inf
    along, across = _horizontal_offsets(pts, p1, p2)
    d = np.linalg.norm(p2[:2] - p1[:2])
    np.testing.assert_allclose(across, 0.0, atol=1e-7)
    # The cable runs from one end to the other without doubling back horizontally.
    assert np.all(np.diff(along) >= -1e-9)
    assert along[0] == pytest.approx(0.0, abs=1e-9) and along[-1] == pytest.approx(d, abs=1e-7)
    # Down is positive: the cable (convex in "up") is never above the straight chord.
    chord_down = p1[2] + along / d * (p2[2] - p1[2])
    assert np.all(pts[:, 2] >= chord_down - 1e-7)


@PROPERTY
@given(point, point, slack)
def test_lowest_point_is_no_higher_than_either_end(p1: np.ndarray, p2: np.ndarray, factor: float) -> None:
    _slack_pair(p1, p2)
    length = np.linalg.norm(p2 - p1) * factor
    batch = catenary_batch(p1[None], p2[None], length, 64)
    assert batch.lowest_down_m[0] >= max(p1[2], p2[2]) - 1e-9
    assert batch.lowest_down_m[0] == pytest.approx(batch.points[0, :, 2].max())


def test_level_ends_sag_symmetrically_by_the_catenary_depth() -> None:
    # Ends 6 m apart at the same depth, 10 m of cable: a sinh(3/a) = 5 fixes a,
    # and the sag is a (cosh(3/a) - 1), at the midpoint.
    p1, p2 = np.array([0.0, 0.0, 2.0]), np.array([6.0, 0.0, 2.0])
    batch = catenary_batch(p1[None], p2[None], 10.0, 101)
    a = float(batch.sag_parameter_m[0])
    assert a * math.sinh(3.0 / a) == pytest.approx(5.0, rel=1e-9)
    pts = batch.points[0]
    assert pts[50, 0] == pytest.approx(3.0, abs=1e-9)
    assert pts[50, 2] == pytest.approx(2.0 + a * (math.cosh(3.0 / a) - 1.0), abs=1e-9)
    np.testing.assert_allclose(pts[::-1, 0], 6.0 - pts[:, 0], atol=1e-9)
    np.testing.assert_allclose(pts[::-1, 2], pts[:, 2], atol=1e-9)


def test_sag_goes_down_in_ned() -> None:
    pts = catenary_points(np.array([0.0, 0.0, 0.0]), np.array([0.0, 4.0, 0.0]), 6.0, 9)
    assert pts[4, 2] > 1.0  # the middle hangs more than a metre below the surface


# ----------------------------------------------------------------------------------
# Degenerate cases


@PROPERTY
@given(point, point, st.floats(0.5, 1.0))
def test_taut_or_overstretched_cable_is_the_straight_segment(p1: np.ndarray, p2: np.ndarray, ratio: float) -> None:
    chord = float(np.linalg.norm(p2 - p1))
    assume(chord > 0.1)
    length = chord * ratio
    batch = catenary_batch(p1[None], p2[None], length, 17)
    straight = p1 + np.linspace(0.0, 1.0, 17)[:, None] * (p2 - p1)
    np.testing.assert_allclose(batch.points[0], straight, atol=1e-9)
    assert batch.taut[0]
    assert batch.chord_m[0] == pytest.approx(chord, rel=1e-12)
    assert batch.overstretched[0] == (batch.chord_m[0] > length)
    assert batch.sag_parameter_m[0] == np.inf


def test_exactly_taut_cable_is_taut_but_not_overstretched() -> None:
    p1, p2 = np.array([0.0, 0.0, 0.0]), np.array([3.0, 4.0, 0.0])
    batch = catenary_batch(p1[None], p2[None], 5.0, 11)
    assert batch.taut[0] and not batch.overstretched[0]
    np.testing.assert_allclose(batch.points[0, 5], [1.5, 2.0, 0.0], atol=1e-12)


@PROPERTY
@given(coord, coord, st.floats(0.0, 8.0), st.floats(0.0, 8.0), st.floats(1.001, 3.0))
def test_vertical_cable_hangs_as_a_loop_below_the_lower_end(
    n: float, e: float, down1: float, down2: float, factor: float
) -> None:
    gap = abs(down2 - down1)
    length = max(gap, 0.2) * factor
    p1, p2 = np.array([n, e, down1]), np.array([n, e, down2])
    batch = catenary_batch(p1[None], p2[None], length, 401)
    pts = batch.points[0]
    assert not batch.taut[0]
    np.testing.assert_allclose(pts[:, :2], np.broadcast_to([n, e], (401, 2)), atol=1e-12)
    np.testing.assert_allclose(pts[0], p1, atol=1e-9)
    np.testing.assert_allclose(pts[-1], p2, atol=1e-9)
    # The loop's bottom is half the slack below the lower end: (d1 + d2 + L) / 2.
    bottom = 0.5 * (down1 + down2 + length)
    assert batch.lowest_down_m[0] <= bottom + 1e-9
    assert batch.lowest_down_m[0] >= bottom - length / 400
    assert float(polyline_length(pts)) == pytest.approx(length, rel=0.01)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.all(steps <= length / 400 + 1e-9)


def test_nearly_vertical_cable_approaches_the_vertical_loop() -> None:
    top, bottom = np.array([1.0, 2.0, 0.5]), np.array([1.0, 2.0, 3.5])
    loop = catenary_points(top, bottom, 5.0, 51)
    almost = catenary_points(top, bottom + [1e-4, 0.0, 0.0], 5.0, 51)
    assert np.all(np.isfinite(almost))
    assert np.max(np.linalg.norm(loop - almost, axis=1)) < 0.05


def test_nearly_taut_cable_approaches_the_straight_segment() -> None:
    p1, p2 = np.array([0.0, 0.0, 0.2]), np.array([4.0, 3.0, 5.2])
    chord = float(np.linalg.norm(p2 - p1))
    straight = catenary_points(p1, p2, chord, 33)
    almost = catenary_points(p1, p2, chord * (1 + 1e-6), 33)
    assert np.max(np.linalg.norm(straight - almost, axis=1)) < 0.02


# ----------------------------------------------------------------------------------
# Batch interface


def test_batch_matches_single_cables_and_mixes_cases() -> None:
    first = np.array([[0.0, 0.0, 0.15], [0.0, 0.0, 0.15], [2.0, 2.0, 1.0], [-1.0, 4.0, 0.0]])
    second = np.array([[3.0, 1.0, 5.0], [30.0, 0.0, 1.0], [2.0, 2.0, 4.0], [-1.0, 6.0, 0.5]])
    batch = catenary_batch(first, second, 9.0, 20)
    assert batch.points.shape == (4, 20, 3)
    np.testing.assert_array_equal(batch.taut, [False, True, False, False])
    np.testing.assert_array_equal(batch.overstretched, [False, True, False, False])
    for i in range(4):
        np.testing.assert_allclose(batch.points[i], catenary_points(first[i], second[i], 9.0, 20), atol=1e-12)
    np.testing.assert_allclose(batch.chord_m, np.linalg.norm(second - first, axis=1))


@pytest.mark.parametrize("length, n_points", [(0.0, 10), (-1.0, 10), (5.0, 1)])
def test_bad_arguments_are_refused(length: float, n_points: int) -> None:
    with pytest.raises(ValueError):
        catenary_batch(np.zeros((1, 3)), np.ones((1, 3)), length, n_points)


def test_polyline_length_of_a_known_path() -> None:
    pts = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 2.0]])
    assert float(polyline_length(pts)) == pytest.approx(7.0)
    np.testing.assert_allclose(polyline_length(np.stack([pts, 2 * pts])), [7.0, 14.0])
