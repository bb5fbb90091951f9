"""Geometry of the console's top and side views: what to draw, as polylines in each view's axes.

Top view: x = east [m], y = north [m] (north up). Side view: the vertical plane along the
first vehicle's start-to-goal bearing, as ``coralguide plan --plot`` draws it: x = the
horizontal distance along that bearing from that start [m], y = depth [m], down positive
(the widget draws depth growing downwards). Obstacles are outlined (boxes as rectangles,
cylinders and spheres as circles, projected), the seabed as its shallowest depth across
the bounds. ``layers`` turns a ``ConsoleView`` into styled polylines; ``fit_limits`` picks
axis limits with one scale on both axes for a braille canvas (2 x 4 dots a cell, a cell
about twice as tall as wide, so a dot is square).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coralguide.obstacles import Box, Cylinder, Obstacle, Sphere
from coralguide.planfile import PlanData
from coralguide.world import Bounds, Seabed
from mission.tui.model import VEHICLES, ConsoleView, vehicle_position

TOP, SIDE = "top", "side"


@dataclass(frozen=True)
class Polyline:
    """Points of one drawn item in a view's axes (x, y), metres."""

    xs: np.ndarray
    ys: np.ndarray

    def __len__(self) -> int:
        return len(self.xs)


@dataclass(frozen=True)
class Layer:
    """A polyline with what it is (``style``: bounds, obstacle, seabed, surface, plan-asv,
    track-auv, now-asv, tether-ok, ...) and how to draw it: ``line`` or ``points``."""

    style: str
    line: Polyline
    kind: str = "line"


@dataclass(frozen=True)
class Section:
    """The side view's vertical plane: x = (north_east - origin_ne) . direction_ne."""

    origin_ne: np.ndarray
    direction_ne: np.ndarray

    @property
    def bearing_deg(self) -> float:
        """Compass bearing of the plane's x axis (0 north, clockwise)."""
        return math.degrees(math.atan2(self.direction_ne[1], self.direction_ne[0])) % 360.0

    def x(self, points_ned: np.ndarray) -> np.ndarray:
        return (np.asarray(points_ned, dtype=float)[..., :2] - self.origin_ne) @ self.direction_ne


def section_of(plan: PlanData) -> Section:
    """Along the first vehicle's start-to-goal bearing (else the other's, else north)."""
    order = [plan.first_vehicle] + [v for v in VEHICLES if v != plan.first_vehicle]
    for v in order:
        p = np.asarray(plan.position[v], dtype=float)
        delta = p[-1, :2] - p[0, :2]
        length = float(np.hypot(*delta))
        if length > 1e-6:
            return Section(p[0, :2].copy(), delta / length)
    return Section(np.asarray(plan.position[plan.first_vehicle][0][:2], dtype=float), np.array([1.0, 0.0]))


def project(points_ned: np.ndarray, view: str, section: Section | None) -> Polyline:
    """NED points (N, 3) in ``view``'s axes."""
    p = np.asarray(points_ned, dtype=float).reshape(-1, 3)
    if view == TOP:
        return Polyline(p[:, 1].copy(), p[:, 0].copy())
    assert section is not None
    return Polyline(section.x(p), p[:, 2].copy())


def _circle(cx: float, cy: float, r: float, segments: int) -> Polyline:
    a = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    return Polyline(cx + r * np.cos(a), cy + r * np.sin(a))


def _rect(x0: float, y0: float, x1: float, y1: float) -> Polyline:
    return Polyline(np.array([x0, x1, x1, x0, x0], dtype=float), np.array([y0, y0, y1, y1, y0], dtype=float))


def obstacle_outline(obstacle: Obstacle, view: str, section: Section | None = None, *, segments: int = 32) -> Polyline:
    """A closed outline of ``obstacle`` seen in ``view`` (its projection's boundary)."""
    if isinstance(obstacle, Box):
        (n0, e0, d0), (n1, e1, d1) = obstacle.min_ned, obstacle.max_ned
        if view == TOP:
            return _rect(e0, n0, e1, n1)
        assert section is not None
        xs = section.x(np.array([[n0, e0, 0], [n0, e1, 0], [n1, e0, 0], [n1, e1, 0]], dtype=float))
        return _rect(float(xs.min()), d0, float(xs.max()), d1)
    if isinstance(obstacle, Cylinder):
        cn, ce = obstacle.center_ne
        if view == TOP:
            return _circle(ce, cn, obstacle.radius_m, segments)
        assert section is not None
        x = float(section.x(np.array([cn, ce, 0.0])))
        top, bottom = obstacle.down_m
        return _rect(x - obstacle.radius_m, top, x + obstacle.radius_m, bottom)
    if isinstance(obstacle, Sphere):
        cn, ce, cd = obstacle.center_ned
        if view == TOP:
            return _circle(ce, cn, obstacle.radius_m, segments)
        assert section is not None
        return _circle(float(section.x(np.array([cn, ce, cd]))), cd, obstacle.radius_m, segments)
    lo, hi = obstacle.aabb()  # any other shape: its bounding box
    return obstacle_outline(Box(tuple(lo), tuple(hi)), view, section, segments=segments)


def bounds_outline(bounds: Bounds, view: str, section: Section | None = None) -> Polyline:
    """The working area: its rectangle from above; across the side view, surface to max depth."""
    if view == TOP:
        return _rect(bounds.east_m[0], bounds.north_m[0], bounds.east_m[1], bounds.north_m[1])
    assert section is not None
    corners = np.array([[n, e, 0.0] for n in bounds.north_m for e in bounds.east_m])
    xs = section.x(corners)
    return _rect(float(xs.min()), 0.0, float(xs.max()), bounds.max_depth_m)


def seabed_profile(seabed: Seabed, bounds: Bounds, section: Section, *, samples: int = 48, across: int = 32) -> Polyline:
    """The shallowest seabed depth across the bounds at each x of the side view."""
    corners = np.array([[n, e, 0.0] for n in bounds.north_m for e in bounds.east_m])
    xs_c = section.x(corners)
    x = np.linspace(float(xs_c.min()), float(xs_c.max()), samples)
    normal = np.array([-section.direction_ne[1], section.direction_ne[0]])
    half = float(np.hypot(bounds.north_m[1] - bounds.north_m[0], bounds.east_m[1] - bounds.east_m[0]))
    w = np.linspace(-half, half, across)
    ne = section.origin_ne + x[:, None, None] * section.direction_ne + w[None, :, None] * normal
    inside = ((ne[..., 0] >= bounds.north_m[0]) & (ne[..., 0] <= bounds.north_m[1])
              & (ne[..., 1] >= bounds.east_m[0]) & (ne[..., 1] <= bounds.east_m[1]))
    depth = np.where(inside, seabed.depth(ne), np.inf).min(axis=1)
    keep = np.isfinite(depth)
    return Polyline(x[keep], depth[keep])


def decimate(line: Polyline, max_points: int) -> Polyline:
    """At most ``max_points`` of ``line``, evenly spaced, both ends kept."""
    n = len(line)
    if n <= max_points or max_points < 2:
        return line
    idx = np.unique(np.round(np.linspace(0, n - 1, max_points)).astype(int))
    return Polyline(line.xs[idx], line.ys[idx])


def _clip_segment(x0: float, y0: float, x1: float, y1: float, box: tuple[float, float, float, float]) -> tuple[float, float, float, float] | None:
    """Liang-Barsky: the part of the segment inside ``box`` (xmin, xmax, ymin, ymax), or None."""
    xmin, xmax, ymin, ymax = box
    dx, dy = x1 - x0, y1 - y0
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, x0 - xmin), (dx, xmax - x0), (-dy, y0 - ymin), (dy, ymax - y0)):
        if p == 0.0:
            if q < 0.0:
                return None
            continue
        r = q / p
        if p < 0.0:
            if r > t1:
                return None
            t0 = max(t0, r)
        else:
            if r < t0:
                return None
            t1 = min(t1, r)
    return x0 + t0 * dx, y0 + t0 * dy, x0 + t1 * dx, y0 + t1 * dy


def clip(line: Polyline, x_lim: tuple[float, float], y_lim: tuple[float, float]) -> list[Polyline]:
    """The pieces of ``line`` inside the limits, each cut where it leaves them. (A plotting
    canvas interpolates every segment dot by dot, off-canvas parts included: an unclipped
    segment from a vehicle reported kilometres away would cost millions of dots.)"""
    box = (min(x_lim), max(x_lim), min(y_lim), max(y_lim))
    pieces: list[Polyline] = []
    xs: list[float] = []
    ys: list[float] = []

    def flush() -> None:
        if len(xs) >= 2:
            pieces.append(Polyline(np.asarray(xs), np.asarray(ys)))
        xs.clear()
        ys.clear()

    px, py = line.xs.tolist(), line.ys.tolist()
    for i in range(len(px) - 1):
        if not all(math.isfinite(v) for v in (px[i], py[i], px[i + 1], py[i + 1])):
            flush()
            continue
        seg = _clip_segment(px[i], py[i], px[i + 1], py[i + 1], box)
        if seg is None:
            flush()
            continue
        ax, ay, bx, by = seg
        if not xs or (xs[-1], ys[-1]) != (ax, ay):
            flush()
            xs.append(ax)
            ys.append(ay)
        xs.append(bx)
        ys.append(by)
    flush()
    return pieces


def inside(line: Polyline, x_lim: tuple[float, float], y_lim: tuple[float, float]) -> Polyline:
    """The points of ``line`` within the limits."""
    keep = ((line.xs >= min(x_lim)) & (line.xs <= max(x_lim)) & (line.ys >= min(y_lim)) & (line.ys <= max(y_lim)))
    return Polyline(line.xs[keep], line.ys[keep])


def fit_limits(x_range: tuple[float, float], y_range: tuple[float, float], cols: int, rows: int, *,
               margin_m: float = 0.5) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis limits holding both ranges (plus ``margin_m``) with one scale, metres per braille
    dot, on both axes of a ``cols`` x ``rows`` cell canvas (each cell 2 x 4 dots)."""
    x0, x1 = min(x_range) - margin_m, max(x_range) + margin_m
    y0, y1 = min(y_range) - margin_m, max(y_range) + margin_m
    dots_x, dots_y = max(2 * cols, 2), max(4 * rows, 4)
    scale = max((x1 - x0) / dots_x, (y1 - y0) / dots_y, 1e-6)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    hx, hy = 0.5 * scale * dots_x, 0.5 * scale * dots_y
    return (cx - hx, cx + hx), (cy - hy, cy + hy)


def layers(view: ConsoleView, which: str, *, focus: str | None = None, max_points: int = 120) -> tuple[list[Layer], tuple[float, float], tuple[float, float]]:
    """Everything ``which`` (top or side) view draws, and the x and y ranges [m] it must show
    (the working area, or around the ``focus`` vehicle)."""
    plan = view.plan
    out: list[Layer] = []
    section = section_of(plan) if plan is not None else None
    if which == SIDE and section is None:
        return out, (0.0, 1.0), (0.0, 1.0)
    if plan is not None:
        bounds = plan.world.bounds
        out.append(Layer("bounds", bounds_outline(bounds, which, section)))
        if which == SIDE:
            assert section is not None
            out.append(Layer("seabed", seabed_profile(plan.world.seabed, bounds, section)))
        for obstacle in plan.world.obstacles:
            out.append(Layer("obstacle", obstacle_outline(obstacle, which, section)))
        for v in VEHICLES:
            out.append(Layer(f"plan-{v}", decimate(project(plan.position[v], which, section), max_points)))
    for v in VEHICLES:
        track = view.tracks.get(v)
        if track is not None and len(track) >= 2:
            out.append(Layer(f"track-{v}", decimate(project(track, which, section), max_points)))
    tether = view.snapshot.get("tether") if isinstance(view.snapshot, dict) else None
    if isinstance(tether, dict) and isinstance(tether.get("points_ned"), list) and len(tether["points_ned"]) >= 2:
        try:
            points = np.asarray(tether["points_ned"], dtype=float).reshape(-1, 3)
            out.append(Layer(f"tether-{tether.get('level') or 'ok'}", project(points, which, section)))
        except (TypeError, ValueError):
            pass
    now = {}
    for v in VEHICLES:
        position = vehicle_position(view.vehicles.get(v))
        if position is not None:
            now[v] = project(np.array([position]), which, section)
            out.append(Layer(f"now-{v}", now[v], kind="points"))
    if focus in now:
        reach = max(5.0, float(view.tether_length_m or 0.0))
        x, y = float(now[focus].xs[0]), float(now[focus].ys[0])
        y_range = (y - reach, y + reach) if which == TOP else (max(-1.0, y - reach), y + reach)
        return out, (x - reach, x + reach), y_range
    if plan is not None:
        frame = bounds_outline(plan.world.bounds, which, section)
        y_range = (float(frame.ys.min()), float(frame.ys.max()))
        if which == SIDE:
            y_range = (-1.0, y_range[1])
        return out, (float(frame.xs.min()), float(frame.xs.max())), y_range
    xs = np.concatenate([layer.line.xs for layer in out]) if out else np.zeros(1)
    ys = np.concatenate([layer.line.ys for layer in out]) if out else np.zeros(1)
    return out, (float(xs.min()), float(xs.max())), (float(ys.min()), float(ys.max()))
