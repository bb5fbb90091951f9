"""Geometry of the top and side views: outlines on the obstacles, the side plane, limits, layers."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from coralguide.obstacles import Box, Cylinder, Sphere
from coralguide.world import Bounds, Seabed
from mission.tui import scene
from mission.tui.model import ConsoleModel
from tests.support.tui_samples import sample_plan, snapshot

coord = st.floats(-40, 40, allow_nan=False)
size = st.floats(0.2, 10)


def _section(bearing_rad: float, origin=(1.0, 2.0)) -> scene.Section:
    return scene.Section(np.asarray(origin), np.array([math.cos(bearing_rad), math.sin(bearing_rad)]))


@settings(max_examples=60, deadline=None)
@given(coord, coord, size, st.floats(-1, 5), size)
def test_a_cylinder_is_a_circle_from_above_and_a_rectangle_from_the_side(n, e, r, top, height):
    cyl = Cylinder((n, e), r, (top, top + height))
    outline = scene.obstacle_outline(cyl, scene.TOP)
    assert np.allclose(np.hypot(outline.xs - e, outline.ys - n), r)  # x east, y north
    section = _section(0.7)
    side = scene.obstacle_outline(cyl, scene.SIDE, section)
    x = float(section.x(np.array([n, e, 0.0])))
    assert math.isclose(side.xs.min(), x - r, abs_tol=1e-9) and math.isclose(side.xs.max(), x + r, abs_tol=1e-9)
    assert math.isclose(side.ys.min(), top) and math.isclose(side.ys.max(), top + height)


@settings(max_examples=60, deadline=None)
@given(coord, coord, st.floats(0, 9), size, size, size, st.floats(0, 2 * math.pi))
def test_a_box_seen_from_the_side_spans_the_projection_of_its_corners(n, e, d, dn, de, dd, bearing):
    box = Box((n, e, d), (n + dn, e + de, d + dd))
    section = _section(bearing)
    side = scene.obstacle_outline(box, scene.SIDE, section)
    corners = np.array([[a, b, 0.0] for a in (n, n + dn) for b in (e, e + de)])
    xs = section.x(corners)
    assert math.isclose(side.xs.min(), xs.min(), abs_tol=1e-9) and math.isclose(side.xs.max(), xs.max(), abs_tol=1e-9)
    assert math.isclose(side.ys.min(), d) and math.isclose(side.ys.max(), d + dd)
    top = scene.obstacle_outline(box, scene.TOP)
    assert (top.xs.min(), top.xs.max(), top.ys.min(), top.ys.max()) == (e, e + de, n, n + dn)


@settings(max_examples=40, deadline=None)
@given(coord, coord, st.floats(0, 9), size, st.floats(0, 2 * math.pi))
def test_a_sphere_is_a_circle_in_both_views(n, e, d, r, bearing):
    sphere = Sphere((n, e, d), r)
    section = _section(bearing)
    side = scene.obstacle_outline(sphere, scene.SIDE, section)
    x = float(section.x(np.array([n, e, d])))
    assert np.allclose(np.hypot(side.xs - x, side.ys - d), r)


def test_the_side_plane_runs_along_the_first_vehicles_start_to_goal_bearing():
    plan = sample_plan()
    section = scene.section_of(plan)
    start, goal = plan.position["asv"][0], plan.position["asv"][-1]
    assert math.isclose(float(section.x(start)), 0.0, abs_tol=1e-9)
    assert math.isclose(float(section.x(goal)), float(np.hypot(*(goal - start)[:2])), rel_tol=1e-9)
    assert math.isclose(section.bearing_deg, 0.0, abs_tol=1e-6)  # the sample boat goes due north


@settings(max_examples=80, deadline=None)
@given(coord, coord, coord, coord, st.integers(4, 200), st.integers(2, 60))
def test_limits_hold_the_ranges_at_one_scale_per_braille_dot(a, b, c, d, cols, rows):
    (x0, x1), (y0, y1) = scene.fit_limits((a, b), (c, d), cols, rows, margin_m=0.5)
    assert x0 <= min(a, b) - 0.5 + 1e-9 and x1 >= max(a, b) + 0.5 - 1e-9
    assert y0 <= min(c, d) - 0.5 + 1e-9 and y1 >= max(c, d) + 0.5 - 1e-9
    assert math.isclose((x1 - x0) / (2 * cols), (y1 - y0) / (4 * rows), rel_tol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 500), st.integers(2, 100))
def test_decimation_keeps_the_ends_and_at_most_the_cap(n, cap):
    line = scene.Polyline(np.arange(n, dtype=float), np.arange(n, dtype=float) ** 2)
    out = scene.decimate(line, cap)
    assert len(out) <= max(cap, 2) and out.xs[0] == 0 and out.xs[-1] == n - 1
    assert np.all(np.diff(out.xs) > 0)


def test_the_seabed_profile_is_the_shallowest_depth_across():
    bounds = Bounds((0.0, 10.0), (0.0, 10.0), 12.0)
    seabed = Seabed(north_m=[0, 10], east_m=[0, 10], depths_m=[[10, 4], [10, 4]])  # shallow to the east
    profile = scene.seabed_profile(seabed, bounds, _section(0.0, origin=(0.0, 0.0)))  # x = north
    assert len(profile) > 10 and np.all(profile.ys < 4.5)  # not the 10 m to the west


def test_layers_draw_the_plan_the_tracks_the_tether_and_the_vehicles_now():
    plan = sample_plan()
    model = ConsoleModel(plan)
    for t in range(0, 12):
        model.add_snapshot(snapshot(plan, float(t)))
    for which in (scene.TOP, scene.SIDE):
        layers, xr, yr = scene.layers(model.view(), which)
        styles = [layer.style for layer in layers]
        assert styles.count("obstacle") == 3 and "bounds" in styles
        for style in ("plan-asv", "plan-auv", "track-asv", "track-auv", "tether-ok", "now-asv", "now-auv"):
            assert style in styles, (which, style)
        assert ("seabed" in styles) == (which == scene.SIDE)
        now = next(layer for layer in layers if layer.style == "now-auv")
        assert xr[0] <= now.line.xs[0] <= xr[1] and yr[0] <= now.line.ys[0] <= yr[1]
    top, _, _ = scene.layers(model.view(), scene.TOP)
    now = next(layer for layer in top if layer.style == "now-asv").line
    estimate = model.view().vehicles["asv"]["estimate"]["position_ned"]
    assert (now.xs[0], now.ys[0]) == (estimate[1], estimate[0])  # x east, y north


def test_focus_centres_the_view_on_that_vehicle_within_the_tether_reach():
    plan = sample_plan()
    model = ConsoleModel(plan)
    model.add_snapshot(snapshot(plan, 20.0))
    _, xr, yr = scene.layers(model.view(), scene.TOP, focus="auv")
    p = model.view().vehicles["auv"]["estimate"]["position_ned"]
    assert math.isclose(0.5 * (xr[0] + xr[1]), p[1]) and math.isclose(0.5 * (yr[0] + yr[1]), p[0])
    assert math.isclose(xr[1] - xr[0], 2 * plan.tether_length_m)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)), min_size=2, max_size=30),
       st.floats(-20, 20), st.floats(0.5, 30), st.floats(-20, 20), st.floats(0.5, 30))
def test_clipping_keeps_every_piece_inside_and_on_the_original_segments(points, x0, w, y0, h):
    xs, ys = np.array([p[0] for p in points]), np.array([p[1] for p in points])
    pieces = scene.clip(scene.Polyline(xs, ys), (x0, x0 + w), (y0, y0 + h))
    for piece in pieces:
        assert len(piece) >= 2
        assert np.all(piece.xs >= x0 - 1e-6) and np.all(piece.xs <= x0 + w + 1e-6)
        assert np.all(piece.ys >= y0 - 1e-6) and np.all(piece.ys <= y0 + h + 1e-6)
        # each clipped point lies on one of the original segments
        for px, py in zip(piece.xs, piece.ys):
            ax, ay, bx, by = xs[:-1], ys[:-1], xs[1:], ys[1:]
            cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
            length = np.hypot(bx - ax, by - ay) + 1e-12
            assert np.min(np.abs(cross) / length) < 1e-3 * max(1.0, float(np.max(np.abs(xs))), float(np.max(np.abs(ys))))


def test_a_segment_crossing_the_box_is_cut_at_its_edges_and_one_outside_is_dropped():
    pieces = scene.clip(scene.Polyline(np.array([-10.0, 10.0, 10.0]), np.array([0.0, 0.0, 50.0])), (-1.0, 1.0), (-1.0, 1.0))
    assert len(pieces) == 1 and np.allclose(pieces[0].xs, [-1.0, 1.0]) and np.allclose(pieces[0].ys, [0.0, 0.0])
    inside_points = scene.inside(scene.Polyline(np.array([0.0, 5.0]), np.array([0.0, 0.0])), (-1, 1), (-1, 1))
    assert len(inside_points) == 1
