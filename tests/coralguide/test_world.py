"""World geometry: bounds, flat and gridded seabeds, and clearance queries."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.obstacles import Box, Cylinder, Sphere
from coralguide.world import Bounds, Seabed, World

PROPERTY = settings(max_examples=150, deadline=None, derandomize=True, database=None)

BOUNDS = Bounds((-10.0, 10.0), (-10.0, 10.0), 10.0)
# A sloping, bumpy seabed: 8 m deep in the south-west corner to 12 m in the north-east.
GRID_NORTH = [-10.0, -4.0, 0.0, 5.0, 10.0]
GRID_EAST = [-10.0, 0.0, 10.0]
GRID_DEPTHS = [[8.0, 8.5, 9.0], [8.5, 9.5, 10.0], [9.0, 9.0, 11.0], [10.0, 11.5, 11.0], [11.0, 11.5, 12.0]]

inside = st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(0, 10)).map(np.array)
anywhere = st.tuples(st.floats(-14, 14), st.floats(-14, 14), st.floats(-2, 14)).map(np.array)


def _grid() -> Seabed:
    return Seabed(north_m=GRID_NORTH, east_m=GRID_EAST, depths_m=GRID_DEPTHS)


def _bilinear(n: float, e: float) -> float:
    """Reference bilinear interpolation of GRID_DEPTHS, clamped to the grid."""
    n = min(max(n, GRID_NORTH[0]), GRID_NORTH[-1])
    e = min(max(e, GRID_EAST[0]), GRID_EAST[-1])
    i = min(int(np.searchsorted(GRID_NORTH, n, side="right")) - 1, len(GRID_NORTH) - 2)
    j = min(int(np.searchsorted(GRID_EAST, e, side="right")) - 1, len(GRID_EAST) - 2)
    fn = (n - GRID_NORTH[i]) / (GRID_NORTH[i + 1] - GRID_NORTH[i])
    fe = (e - GRID_EAST[j]) / (GRID_EAST[j + 1] - GRID_EAST[j])
    z = np.array(GRID_DEPTHS)
    return float(
        (1 - fn) * (1 - fe) * z[i, j] + fn * (1 - fe) * z[i + 1, j] + (1 - fn) * fe * z[i, j + 1] + fn * fe * z[i + 1, j + 1]
    )


def _world(seabed: Seabed | None = None) -> World:
    return World(
        BOUNDS,
        seabed or Seabed(10.0),
        [
            Box((-1.2, -1.6, 6.5), (1.2, 1.6, 10.5)),
            Cylinder((5.0, 5.0), 1.0, (-15.0, 10.5)),
            Sphere((-5.0, 5.0, 4.0), 1.5),
        ],
    )


# ----------------------------------------------------------------------------------
# Bounds


def test_bounds_contain_the_box_from_the_surface_to_the_deepest_bed() -> None:
    pts = np.array(
        [
            [0.0, 0.0, 0.0],  # on the surface
            [10.0, -10.0, 10.0],  # a corner at the bottom
            [10.01, 0.0, 1.0],  # north of the box
            [0.0, -10.5, 1.0],  # west
            [0.0, 0.0, -0.1],  # above the surface
            [0.0, 0.0, 10.1],  # below the deepest bed
        ]
    )
    np.testing.assert_array_equal(BOUNDS.contains(pts), [True, True, False, False, False, False])


def test_bounds_margin_shrinks_only_horizontally() -> None:
    pts = np.array([[9.5, 0.0, 0.0], [9.4, -9.4, 10.0], [0.0, 9.7, 5.0]])
    np.testing.assert_array_equal(BOUNDS.contains(pts, margin_m=0.6), [False, True, False])


# ----------------------------------------------------------------------------------
# Seabed


def test_flat_seabed() -> None:
    bed = Seabed(10.0)
    assert bed.is_flat and bed.max_depth_m == bed.min_depth_m == 10.0
    pts = np.array([[0.0, 0.0, 0.0], [50.0, -3.0, 9.5], [1.0, 1.0, 10.5]])
    np.testing.assert_allclose(bed.depth(pts[:, :2]), 10.0)
    np.testing.assert_allclose(bed.clearance(pts), [10.0, 0.5, -0.5])
    assert bed.to_dict() == {"depth_m": 10.0}


def test_grid_seabed_depth_is_exact_at_samples_and_bilinear_between() -> None:
    bed = _grid()
    assert not bed.is_flat
    assert bed.min_depth_m == 8.0 and bed.max_depth_m == 12.0
    nodes = np.array([[n, e] for n in GRID_NORTH for e in GRID_EAST])
    np.testing.assert_allclose(bed.depth(nodes), np.array(GRID_DEPTHS).ravel(), atol=1e-12)
    rng = np.random.default_rng(3)
    ne = rng.uniform(-15.0, 15.0, size=(200, 2))  # some outside the grid: clamped
    np.testing.assert_allclose(bed.depth(ne), [_bilinear(n, e) for n, e in ne], atol=1e-9)
    assert bed.to_dict() == {"north_m": GRID_NORTH, "east_m": GRID_EAST, "depths_m": GRID_DEPTHS}


def test_grid_seabed_clearance_is_a_scaled_vertical_gap() -> None:
    bed = _grid()
    pts = np.array([[-10.0, -10.0, 5.0], [2.0, 3.0, 1.0], [7.0, 7.0, 13.0]])
    gap = bed.depth(pts[:, :2]) - pts[:, 2]
    clear = bed.clearance(pts)
    assert np.all(np.sign(clear) == np.sign(gap))
    assert np.all(np.abs(clear) <= np.abs(gap) + 1e-12)
    ratio = clear / gap
    np.testing.assert_allclose(ratio, ratio[0])  # one slope factor for the whole bed
    assert 0.0 < ratio[0] < 1.0


@PROPERTY
@given(anywhere, anywhere)
def test_grid_seabed_clearance_is_1_lipschitz(p: np.ndarray, q: np.ndarray) -> None:
    c = _grid().clearance(np.stack([p, q]))
    assert abs(c[0] - c[1]) <= float(np.linalg.norm(p - q)) + 1e-9


def test_grid_seabed_clearance_never_overstates_the_distance_to_the_bed() -> None:
    bed = _grid()
    ne = np.stack(np.meshgrid(np.linspace(-12, 12, 241), np.linspace(-12, 12, 241)), axis=-1).reshape(-1, 2)
    surface = np.column_stack([ne, bed.depth(ne)])
    rng = np.random.default_rng(11)
    pts = np.column_stack([rng.uniform(-8, 8, 60), rng.uniform(-8, 8, 60), rng.uniform(0.0, 8.0, 60)])
    for p in pts:
        brute = float(np.min(np.linalg.norm(surface - p, axis=1)))
        assert float(bed.clearance(p[None])[0]) <= brute + 0.02


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"depth_m": 0.0}, "positive"),
        ({"depth_m": None}, "positive"),
        ({"north_m": [0, 1], "east_m": [0, 1, 2], "depths_m": [[1, 1], [1, 1]]}, "2x2"),
        ({"north_m": [0, 0], "east_m": [0, 1], "depths_m": [[1, 1], [1, 1]]}, "increasing"),
        ({"north_m": [0], "east_m": [0, 1], "depths_m": [[1, 1]]}, "increasing"),
        ({"north_m": [0, 1], "east_m": [0, 1], "depths_m": [[1, -1], [1, 1]]}, "positive"),
    ],
)
def test_bad_seabeds_are_refused(kwargs: dict, match: str) -> None:
    depth = kwargs.pop("depth_m", None)
    with pytest.raises(ValueError, match=match):
        Seabed(depth, **kwargs)


# ----------------------------------------------------------------------------------
# Clearance


@PROPERTY
@given(anywhere)
def test_clearance_is_the_nearest_of_obstacles_and_flat_seabed(p: np.ndarray) -> None:
    world = _world()
    expected = min(min(float(o.signed_distance(p[None])[0]) for o in world.obstacles), 10.0 - p[2])
    assert float(world.clearance(p[None])[0]) == pytest.approx(expected, abs=1e-12)


@PROPERTY
@given(anywhere)
def test_clearance_with_a_grid_seabed(p: np.ndarray) -> None:
    world = _world(_grid())
    obstacle = min(float(o.signed_distance(p[None])[0]) for o in world.obstacles)
    bed = float(world.seabed.clearance(p[None])[0])
    assert float(world.clearance(p[None])[0]) == pytest.approx(min(obstacle, bed), abs=1e-12)
    assert float(world.obstacle_distance(p[None])[0]) == pytest.approx(obstacle, abs=1e-12)


@PROPERTY
@given(st.lists(inside, min_size=1, max_size=30), st.floats(0.1, 6.0))
def test_cutoff_caps_distances_without_changing_near_ones(points: list[np.ndarray], cutoff: float) -> None:
    # Bounding-box culling may skip far obstacles, but never one nearer than the cutoff.
    world = _world()
    pts = np.array(points)
    exact = world.obstacle_distance(pts)
    np.testing.assert_allclose(world.obstacle_distance(pts, cutoff_m=cutoff), np.minimum(exact, cutoff), atol=1e-12)
    np.testing.assert_allclose(world.clearance(pts, cutoff_m=cutoff), np.minimum(np.minimum(exact, cutoff), 10.0 - pts[:, 2]), atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_crowded_world_with_long_queries_matches_brute_force(seed: int) -> None:
    # Enough obstacles and points for the culling to work chunk by chunk: a wandering
    # path of 6000 points through a site of 60 random piles, boxes and spheres.
    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(20):
        c = rng.uniform(-40, 40, 2)
        obstacles.append(Cylinder((float(c[0]), float(c[1])), float(rng.uniform(0.5, 2.0)), (-15.0, float(rng.uniform(5, 30)))))
        lo = rng.uniform([-40, -40, 0], [40, 40, 20])
        obstacles.append(Box(tuple(lo), tuple(lo + rng.uniform(0.3, 4.0, 3))))
        obstacles.append(Sphere(tuple(rng.uniform([-40, -40, 0], [40, 40, 20])), float(rng.uniform(0.2, 3.0))))
    world = World(Bounds((-50.0, 50.0), (-50.0, 50.0), 30.0), Seabed(30.0), obstacles)
    path = np.cumsum(rng.normal(0.0, 0.3, size=(6000, 3)), axis=0) + [-30.0, -30.0, 10.0]
    scattered = rng.uniform([-60, -60, -5], [60, 60, 35], size=(500, 3))
    for pts in (path, scattered, np.concatenate([path[::7], scattered])):
        brute = np.min([o.signed_distance(pts) for o in obstacles], axis=0)
        np.testing.assert_allclose(world.obstacle_distance(pts), brute, atol=1e-12)
        for cutoff in (0.5, 3.0):
            np.testing.assert_allclose(world.obstacle_distance(pts, cutoff_m=cutoff), np.minimum(brute, cutoff), atol=1e-12)
        np.testing.assert_allclose(world.clearance(pts), np.minimum(brute, 30.0 - pts[:, 2]), atol=1e-12)
    index, distance = world.nearest_obstacle(path[0])
    assert distance == pytest.approx(float(np.min([o.signed_distance(path[:1])[0] for o in obstacles])))
    assert obstacles[index].signed_distance(path[:1])[0] == pytest.approx(distance)


@PROPERTY
@given(anywhere, anywhere)
def test_world_clearance_is_1_lipschitz(p: np.ndarray, q: np.ndarray) -> None:
    c = _world(_grid()).clearance(np.stack([p, q]))
    assert abs(c[0] - c[1]) <= float(np.linalg.norm(p - q)) + 1e-9


def test_clearance_keeps_the_shape_of_the_query() -> None:
    world = _world()
    pts = np.zeros((3, 5, 3))
    pts[..., 2] = 2.0
    assert world.clearance(pts).shape == (3, 5)
    assert world.clearance(np.zeros((0, 3))).shape == (0,)


def test_world_without_obstacles() -> None:
    world = World(BOUNDS, Seabed(10.0))
    p = np.array([[0.0, 0.0, 4.0]])
    assert world.obstacle_distance(p)[0] == np.inf
    assert world.obstacle_distance(p, cutoff_m=2.0)[0] == 2.0
    assert world.clearance(p)[0] == pytest.approx(6.0)
    assert world.nearest_obstacle(p[0]) == (-1, math.inf)


def test_nearest_obstacle() -> None:
    world = _world()
    index, distance = world.nearest_obstacle(np.array([5.0, 2.0, 3.0]))
    assert index == 1 and distance == pytest.approx(2.0)
    index, distance = world.nearest_obstacle(np.array([0.0, 0.0, 8.0]))
    assert index == 0 and distance == pytest.approx(-1.2)
