"""Signed distance fields of the obstacle shapes, against analytic and brute-force values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.obstacles import Box, Cylinder, Sphere, obstacle_from_dict

PROPERTY = settings(max_examples=150, deadline=None, derandomize=True, database=None)

coord = st.floats(-6.0, 6.0, allow_nan=False)
ned = st.tuples(coord, coord, coord).map(np.array)
size = st.floats(0.2, 4.0)


@st.composite
def boxes(draw: st.DrawFn) -> Box:
    lo = draw(ned)
    extent = np.array([draw(size), draw(size), draw(size)])
    return Box(tuple(lo), tuple(lo + extent))


@st.composite
def cylinders(draw: st.DrawFn) -> Cylinder:
    top = draw(coord)
    return Cylinder((draw(coord), draw(coord)), draw(size), (top, top + draw(size)))


@st.composite
def spheres(draw: st.DrawFn) -> Sphere:
    return Sphere(tuple(draw(ned)), draw(size))


obstacles = st.one_of(boxes(), cylinders(), spheres())


# ----------------------------------------------------------------------------------
# Independent reference values


def _box_reference(box: Box, p: np.ndarray) -> float:
    """Exact signed distance: to the clamped point outside, to the nearest face inside."""
    lo, hi = np.array(box.min_ned), np.array(box.max_ned)
    if np.all((p >= lo) & (p <= hi)):
        return -float(min(np.min(p - lo), np.min(hi - p)))
    return float(np.linalg.norm(p - np.clip(p, lo, hi)))


def _cylinder_reference(cyl: Cylinder, p: np.ndarray) -> float:
    """Exact signed distance in the (radial, down) half-plane, where the solid is a rectangle."""
    rho = math.hypot(p[0] - cyl.center_ne[0], p[1] - cyl.center_ne[1])
    top, bottom = cyl.down_m
    if rho <= cyl.radius_m and top <= p[2] <= bottom:
        return -min(cyl.radius_m - rho, p[2] - top, bottom - p[2])
    nearest_rho = min(rho, cyl.radius_m)
    nearest_down = min(max(p[2], top), bottom)
    return math.hypot(rho - nearest_rho, p[2] - nearest_down)


def _surface_samples(obstacle, count: int = 120) -> np.ndarray:
    """Dense points on the obstacle's surface (for brute-force distances)."""
    u = np.linspace(0.0, 1.0, count)
    if isinstance(obstacle, Sphere):
        theta, phi = np.meshgrid(np.linspace(0, math.pi, count), np.linspace(0, 2 * math.pi, 2 * count))
        dirs = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)
        return np.asarray(obstacle.center_ned) + obstacle.radius_m * dirs.reshape(-1, 3)
    if isinstance(obstacle, Box):
        lo, hi = np.array(obstacle.min_ned), np.array(obstacle.max_ned)
        faces = []
        a, b = np.meshgrid(u, u)
        a, b = a.ravel(), b.ravel()
        for axis in range(3):
            others = [k for k in range(3) if k != axis]
            for side in (lo[axis], hi[axis]):
                f = np.empty((a.size, 3))
                f[:, axis] = side
                f[:, others[0]] = lo[others[0]] + a * (hi[others[0]] - lo[others[0]])
                f[:, others[1]] = lo[others[1]] + b * (hi[others[1]] - lo[others[1]])
                faces.append(f)
        return np.concatenate(faces)
    c = np.array(obstacle.center_ne)
    ang = np.linspace(0, 2 * math.pi, 4 * count)
    rim = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    top, bottom = obstacle.down_m
    side = [np.column_stack([c + obstacle.radius_m * rim, np.full(len(ang), d)]) for d in top + u * (bottom - top)]
    caps = [np.column_stack([c + r * rim, np.full(len(ang), d)]) for r in obstacle.radius_m * u for d in (top, bottom)]
    return np.concatenate(side + caps)


def _inside_reference(obstacle, p: np.ndarray) -> bool:
    if isinstance(obstacle, Sphere):
        return float(np.linalg.norm(p - np.asarray(obstacle.center_ned))) < obstacle.radius_m
    if isinstance(obstacle, Box):
        return bool(np.all((p > np.array(obstacle.min_ned)) & (p < np.array(obstacle.max_ned))))
    rho = math.hypot(p[0] - obstacle.center_ne[0], p[1] - obstacle.center_ne[1])
    return rho < obstacle.radius_m and obstacle.down_m[0] < p[2] < obstacle.down_m[1]


# ----------------------------------------------------------------------------------
# Values


@PROPERTY
@given(boxes(), ned)
def test_box_distance_is_exact(box: Box, p: np.ndarray) -> None:
    assert float(box.signed_distance(p[None])[0]) == pytest.approx(_box_reference(box, p), abs=1e-9)


@PROPERTY
@given(cylinders(), ned)
def test_cylinder_distance_is_exact(cyl: Cylinder, p: np.ndarray) -> None:
    assert float(cyl.signed_distance(p[None])[0]) == pytest.approx(_cylinder_reference(cyl, p), abs=1e-9)


@PROPERTY
@given(spheres(), ned)
def test_sphere_distance_is_exact(sphere: Sphere, p: np.ndarray) -> None:
    expected = float(np.linalg.norm(p - np.asarray(sphere.center_ned))) - sphere.radius_m
    assert float(sphere.signed_distance(p[None])[0]) == pytest.approx(expected, abs=1e-9)


@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(obstacles, ned)
def test_distance_matches_brute_force_over_the_surface(obstacle, p: np.ndarray) -> None:
    surface = _surface_samples(obstacle)
    brute = float(np.min(np.linalg.norm(surface - p, axis=1)))
    sign = -1.0 if _inside_reference(obstacle, p) else 1.0
    # The surface samples are at most ~4 cm apart for the largest shapes drawn.
    assert float(obstacle.signed_distance(p[None])[0]) == pytest.approx(sign * brute, abs=0.06)


def test_cylinder_with_a_limited_down_range() -> None:
    # A riser from 5 m to 6.5 m deep, radius 0.4, on the origin.
    riser = Cylinder((0.0, 0.0), 0.4, (5.0, 6.5))
    pts = np.array(
        [
            [0.0, 0.0, 3.0],  # 2 m above the top cap
            [0.0, 0.0, 8.0],  # 1.5 m below the bottom cap
            [1.4, 0.0, 5.5],  # 1 m from the side
            [0.0, 0.0, 5.75],  # on the axis, mid-height: 0.4 m from the side, 0.75 from the caps
            [0.0, 0.0, 5.1],  # just under the top: 0.1 m from it
            [3.4, 4.0, 1.0],  # beyond the rim edge: (radial 4.6, up 4)
        ]
    )
    expected = [2.0, 1.5, 1.0, -0.4, -0.1, math.hypot(math.hypot(3.4, 4.0) - 0.4, 4.0)]
    np.testing.assert_allclose(riser.signed_distance(pts), expected, atol=1e-12)


def test_monopile_through_the_surface_is_a_wall_at_every_depth() -> None:
    pile = Cylinder((2.0, -1.0), 1.0, (-15.0, 10.5))
    depths = np.linspace(0.0, 10.0, 11)
    pts = np.column_stack([np.full(11, 5.0), np.full(11, -1.0), depths])
    np.testing.assert_allclose(pile.signed_distance(pts), 2.0, atol=1e-12)


@PROPERTY
@given(obstacles, ned, ned)
def test_distance_is_1_lipschitz(obstacle, p: np.ndarray, q: np.ndarray) -> None:
    dp, dq = obstacle.signed_distance(np.stack([p, q]))
    assert abs(dp - dq) <= float(np.linalg.norm(p - q)) + 1e-9


@PROPERTY
@given(obstacles, ned)
def test_points_inside_lie_in_the_bounding_box(obstacle, p: np.ndarray) -> None:
    lo, hi = obstacle.aabb()
    d = float(obstacle.signed_distance(p[None])[0])
    outside_box = float(np.linalg.norm(p - np.clip(p, lo, hi)))
    # Nothing of the solid is outside its bounding box: outside it, the distance to the
    # box bounds the field from below, and no point with a negative field lies outside.
    if outside_box > 0:
        assert d >= outside_box - 1e-9
    if d < 0:
        assert outside_box == 0.0
        assert _inside_reference(obstacle, p)


def test_distance_is_vectorised_over_leading_axes() -> None:
    sphere = Sphere((0.0, 0.0, 5.0), 1.0)
    pts = np.zeros((4, 7, 3))
    pts[..., 2] = 5.0
    pts[..., 0] = np.arange(7)
    out = sphere.signed_distance(pts)
    assert out.shape == (4, 7)
    np.testing.assert_allclose(out[2], np.arange(7) - 1.0)


# ----------------------------------------------------------------------------------
# Construction


@pytest.mark.parametrize("obstacle", [Box((0, 1, 2), (3, 4, 5)), Cylinder((1, 2), 0.5, (-1, 3)), Sphere((1, 2, 3), 0.7)])
def test_dict_round_trip(obstacle) -> None:
    again = obstacle_from_dict(obstacle.to_dict())
    assert again == obstacle
    assert type(again) is type(obstacle)


@pytest.mark.parametrize(
    "data, key",
    [
        ({"type": "cone", "center": [0, 0, 0]}, "cone"),
        ({"center": [0, 0, 0], "radius": 1}, "type"),
        ({"type": "box", "min": [0, 0], "max": [1, 1, 1]}, "min"),
        ({"type": "box", "min": [0, 0, 0], "max": [1, 1, 1, 1]}, "max"),
        ({"type": "box", "min": [0, 0, 0]}, "max"),
        ({"type": "box", "min": 5, "max": [1, 1, 1]}, "min"),
        ({"type": "box", "min": ["a", 0, 0], "max": [1, 1, 1]}, "min"),
        ({"type": "box", "min": [2, 0, 0], "max": [1, 1, 1]}, "min"),
        ({"type": "cylinder", "center": [0, 0], "down": [0, 5]}, "radius"),
        ({"type": "cylinder", "center": [0, 0], "radius": -1, "down": [0, 5]}, "radius"),
        ({"type": "cylinder", "center": [0, 0], "radius": "wide", "down": [0, 5]}, "radius"),
        ({"type": "cylinder", "center": [0, 0, 0], "radius": 1, "down": [0, 5]}, "center"),
        ({"type": "cylinder", "center": [0, 0], "radius": 1, "down": [5, 0]}, "down"),
        ({"type": "sphere", "center": [0, 0, 0], "radius": 0}, "radius"),
        ({"type": "sphere", "radius": 1}, "center"),
        ([1, 2, 3], "type"),
        ({"type": "sphere", "center": [0, float("nan"), 0], "radius": 1}, "center"),
        ({"type": "sphere", "center": [0, 0, 0], "radius": float("inf")}, "radius"),
    ],
)
def test_bad_obstacle_dicts_raise_value_error_naming_the_key(data: dict, key: str) -> None:
    with pytest.raises(ValueError, match=key):
        obstacle_from_dict(data)
