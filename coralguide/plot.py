"""A picture of a plan: top view and side view of both paths, obstacles and tether.

Left, the top view (east on x, north on y, equal aspect): the world bounds, each
obstacle's footprint (boxes as rectangles, cylinders and spheres as circles), seabed
depth contours when the seabed is a grid, both paths with start and goal markers,
the synchronized waypoints, and the tether's horizontal projection at a few instants.

Right, the side view: everything projected onto the vertical plane along the
mission's main bearing (from the first vehicle's start to its goal); x is the
horizontal distance along that bearing from the first vehicle's start, y the depth
(down positive, drawn increasing downwards). It shows the surface, the seabed (the
shallowest depth across the bounds at each x), the obstacles' vertical extents, both
paths and the tether catenary at the same instants as the top view.

matplotlib is imported inside the functions (object-oriented API with the Agg
canvas, no pyplot, no screen), so importing ``coralguide`` stays light.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from coralguide.export import (
    PlanError,
    check_plan_header,
    plan_array,
    plan_number,
    plan_positions,
    plan_times,
    plan_waypoints,
)
from coralguide.obstacles import Box, Cylinder, FloatArray, Obstacle, Sphere, obstacle_from_dict
from coralguide.tether import catenary_points
from coralguide.vehicles import VEHICLES
from coralguide.world import Seabed

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

_COLORS = {"asv": "tab:blue", "auv": "tab:orange"}
_LABELS = {"asv": "ASV", "auv": "AUV"}
_OBSTACLE_STYLE = {"facecolor": "0.55", "edgecolor": "0.25", "alpha": 0.55, "gid": "obstacle"}
_SEABED_COLOR = "#d9c59a"
_TETHER_POINTS = 40
_METRIC_FORMATS = (
    ("LASV", "{:.1f} m"),
    ("LAUV", "{:.1f} m"),
    ("NC", "{:.0f}"),
    ("AVGD", "{:.2f} m"),
    ("DOBS", "{:.2f} m"),
    ("STDS", "{:.3f}"),
    ("STDU", "{:.3f}"),
    ("STDT", "{:.3f}"),
    ("CASV", "{:.2f} s"),
    ("CAUV", "{:.2f} s"),
)


@dataclass(frozen=True)
class _Section:
    """Vertical plane of the side view: x = (north_east - origin_ne) . direction_ne."""

    origin_ne: FloatArray
    direction_ne: FloatArray

    @property
    def bearing_deg(self) -> float:
        return math.degrees(math.atan2(self.direction_ne[1], self.direction_ne[0])) % 360.0

    def x(self, north_east: FloatArray) -> FloatArray:
        return (np.asarray(north_east, float)[..., :2] - self.origin_ne) @ self.direction_ne


@dataclass(frozen=True)
class _PlanView:
    """The parts of a plan the figure draws, validated."""

    scenario: str
    first_vehicle: str
    t: FloatArray
    positions: dict[str, FloatArray]
    waypoints: dict[str, FloatArray]
    north_bounds: FloatArray
    east_bounds: FloatArray
    down_bounds: FloatArray
    tether_length_m: float
    asv_attach_ned: FloatArray
    auv_attach_ned: FloatArray
    obstacles: list[Obstacle]
    seabed: Seabed
    seabed_dict: dict[str, Any]
    metrics: dict[str, Any]


def _read_plan(plan: dict) -> _PlanView:
    check_plan_header(plan)
    t = plan_times(plan)
    positions = {v: plan_positions(plan, v, t.size) for v in VEHICLES}
    waypoints: dict[str, FloatArray] = {}
    if plan.get("waypoints"):
        for v in VEHICLES:
            waypoints[v] = plan_waypoints(plan, v)[1]
    obstacles_raw = plan.get("obstacles", [])
    if not isinstance(obstacles_raw, list):
        raise PlanError("obstacles", "must be a list of obstacle objects", "re-create the plan file with `coralguide plan`")
    obstacles = []
    for i, data in enumerate(obstacles_raw):
        try:
            obstacles.append(obstacle_from_dict(data))
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise PlanError(f"obstacles[{i}]", f"is not a valid obstacle ({exc})", "fix the obstacle in the scenario and re-plan") from None
    seabed_raw = plan.get("seabed")
    if not isinstance(seabed_raw, dict):
        raise PlanError("seabed", "is missing or not an object", "re-create the plan file with `coralguide plan`")
    try:
        seabed = Seabed(**seabed_raw)
    except (ValueError, TypeError) as exc:
        raise PlanError("seabed", f"is not a valid seabed ({exc})", "use {depth_m} or {north_m, east_m, depths_m}") from None
    first = plan.get("first_vehicle", "asv")
    metrics = plan.get("metrics")
    return _PlanView(
        scenario=str(plan.get("scenario", "plan")),
        first_vehicle=first if first in VEHICLES else "asv",
        t=t,
        positions=positions,
        waypoints=waypoints,
        north_bounds=plan_array(plan, "bounds.north", (2,), "[min, max] in metres"),
        east_bounds=plan_array(plan, "bounds.east", (2,), "[min, max] in metres"),
        down_bounds=plan_array(plan, "bounds.down", (2,), "[0, seabed depth] in metres"),
        tether_length_m=plan_number(plan, "tether.length_m", positive=True),
        asv_attach_ned=plan_array(plan, "tether.asv_attach", (3,), "[north, east, down] offset in metres"),
        auv_attach_ned=plan_array(plan, "tether.auv_attach", (3,), "[north, east, down] offset in metres"),
        obstacles=obstacles,
        seabed=seabed,
        seabed_dict=seabed_raw,
        metrics=metrics if isinstance(metrics, dict) else {},
    )


def _section(view: _PlanView) -> _Section:
    """Side-view plane along the first vehicle's start-to-goal bearing (else the other's, else north)."""
    order = [view.first_vehicle] + [v for v in VEHICLES if v != view.first_vehicle]
    for v in order:
        p = view.positions[v]
        delta = p[-1, :2] - p[0, :2]
        length = float(np.hypot(*delta))
        if length > 1e-6:
            return _Section(p[0, :2].copy(), delta / length)
    return _Section(view.positions[view.first_vehicle][0, :2].copy(), np.array([1.0, 0.0]))


def _tether_indices(n_samples: int, instants: int) -> FloatArray:
    if instants <= 0:
        return np.array([], dtype=int)
    return np.unique(np.round(np.linspace(0, n_samples - 1, instants)).astype(int))


def _title(view: _PlanView) -> str:
    parts = []
    for key, fmt in _METRIC_FORMATS:
        value = view.metrics.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            parts.append(f"{key} {fmt.format(value)}")
    head = f"{view.scenario}: {_LABELS[view.first_vehicle]} plans first, {view.t[-1] - view.t[0]:.1f} s"
    return head + ("\n" + ", ".join(parts) if parts else "")


def _draw_top_obstacle(ax: Axes, obstacle: Obstacle, label: str | None) -> None:
    from matplotlib.patches import Circle, Rectangle

    if isinstance(obstacle, Box):
        (n0, e0, _), (n1, e1, _) = obstacle.min_ned, obstacle.max_ned
        ax.add_patch(Rectangle((e0, n0), e1 - e0, n1 - n0, label=label, **_OBSTACLE_STYLE))
    elif isinstance(obstacle, Cylinder):
        cn, ce = obstacle.center_ne
        ax.add_patch(Circle((ce, cn), obstacle.radius_m, label=label, **_OBSTACLE_STYLE))
    elif isinstance(obstacle, Sphere):
        cn, ce, _ = obstacle.center_ned
        ax.add_patch(Circle((ce, cn), obstacle.radius_m, label=label, **_OBSTACLE_STYLE))


def _draw_side_obstacle(ax: Axes, obstacle: Obstacle, section: _Section) -> None:
    from matplotlib.patches import Ellipse, Rectangle

    if isinstance(obstacle, Box):
        (n0, e0, d0), (n1, e1, d1) = obstacle.min_ned, obstacle.max_ned
        xs = section.x(np.array([[n0, e0], [n0, e1], [n1, e0], [n1, e1]]))
        ax.add_patch(Rectangle((xs.min(), d0), xs.max() - xs.min(), d1 - d0, **_OBSTACLE_STYLE))
    elif isinstance(obstacle, Cylinder):
        x = float(section.x(np.array(obstacle.center_ne)))
        top, bottom = obstacle.down_m
        r = obstacle.radius_m
        ax.add_patch(Rectangle((x - r, top), 2 * r, bottom - top, **_OBSTACLE_STYLE))
    elif isinstance(obstacle, Sphere):
        x = float(section.x(np.array(obstacle.center_ned[:2])))
        d = 2 * obstacle.radius_m
        ax.add_patch(Ellipse((x, obstacle.center_ned[2]), d, d, **_OBSTACLE_STYLE))


def _seabed_profile(view: _PlanView, section: _Section, x_range: tuple[float, float]) -> tuple[FloatArray, FloatArray]:
    """Shallowest seabed depth across the bounds at each x of the side view."""
    x = np.linspace(x_range[0], x_range[1], 200)
    normal = np.array([-section.direction_ne[1], section.direction_ne[0]])
    half = float(np.hypot(np.ptp(view.north_bounds), np.ptp(view.east_bounds)))
    w = np.linspace(-half, half, 120)
    ne = section.origin_ne + x[:, None, None] * section.direction_ne + w[None, :, None] * normal
    inside = (
        (ne[..., 0] >= view.north_bounds[0]) & (ne[..., 0] <= view.north_bounds[1])
        & (ne[..., 1] >= view.east_bounds[0]) & (ne[..., 1] <= view.east_bounds[1])
    )
    depth = np.where(inside, view.seabed.depth(ne), np.inf).min(axis=1)
    return x, np.where(np.isfinite(depth), depth, np.nan)


def _figure_legend(fig: Figure, axes: tuple[Axes, ...]) -> None:
    """One legend under both views, each label once."""
    handles: dict[str, Any] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    fig.legend(list(handles.values()), list(handles.keys()), loc="outside lower center", ncols=6, fontsize="small")


def plan_figure(plan: dict, *, tether_instants: int = 6) -> Figure:
    """A matplotlib Figure of ``plan``: ``fig.axes[0]`` is the top view, ``fig.axes[1]`` the side view.

    ``tether_instants`` tether shapes are drawn, evenly spread over the plan's time
    (0 draws none). Drawn artists carry gids: "obstacle" (patches), "tether" and
    "path-asv" / "path-auv" (lines, NED data: top view x = east, y = north; side view
    y = down). The plan dict is not modified. Raises ``PlanError`` (a ValueError)
    naming the field when the plan cannot be drawn.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    if tether_instants < 0:
        raise ValueError(f"tether_instants must be >= 0, got {tether_instants}")
    view = _read_plan(plan)
    section = _section(view)

    fig = Figure(figsize=(14.0, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    top, side = fig.subplots(1, 2, width_ratios=[1.0, 1.35])
    fig.suptitle(_title(view))

    # Top view ------------------------------------------------------------------
    (n0, n1), (e0, e1) = view.north_bounds, view.east_bounds
    top.add_patch(Rectangle((e0, n0), e1 - e0, n1 - n0, fill=False, edgecolor="0.3", linestyle="--", label="bounds"))
    if not view.seabed.is_flat:
        sb = view.seabed_dict
        contours = top.contour(sb["east_m"], sb["north_m"], np.asarray(sb["depths_m"], float), colors=_SEABED_COLOR, linewidths=0.8)
        top.clabel(contours, fontsize="x-small", fmt="%.1f m")
    for i, obstacle in enumerate(view.obstacles):
        _draw_top_obstacle(top, obstacle, "obstacle" if i == 0 else None)

    # Side view: surface, seabed, obstacles ---------------------------------------
    corners = np.array([[n0, e0], [n0, e1], [n1, e0], [n1, e1]])
    x_bounds = section.x(corners)
    x_range = (float(x_bounds.min()), float(x_bounds.max()))
    deepest = max(float(view.down_bounds[1]), view.seabed.max_depth_m)
    x_seabed, d_seabed = _seabed_profile(view, section, x_range)
    side.fill_between(x_seabed, d_seabed, deepest + 1.0, color=_SEABED_COLOR, alpha=0.8, label="seabed (shallowest across)")
    side.axhline(0.0, color="tab:cyan", linestyle="--", linewidth=1.0, label="surface")
    for obstacle in view.obstacles:
        _draw_side_obstacle(side, obstacle, section)

    # Tether at a few instants ----------------------------------------------------
    indices = _tether_indices(view.t.size, tether_instants)
    if indices.size:
        from matplotlib import colormaps

        cmap = colormaps["viridis"]
        times = ", ".join(f"{view.t[i]:.0f}" for i in indices)
        for k, i in enumerate(indices):
            first = view.positions["asv"][i] + view.asv_attach_ned
            second = view.positions["auv"][i] + view.auv_attach_ned
            cable = catenary_points(first, second, view.tether_length_m, _TETHER_POINTS)
            color = cmap(k / max(1, indices.size - 1) * 0.85)
            label = f"tether at t = {times} s" if k == 0 else None
            top.plot(cable[:, 1], cable[:, 0], color=color, linewidth=1.2, alpha=0.9, label=label, gid="tether")
            side.plot(section.x(cable), cable[:, 2], color=color, linewidth=1.2, alpha=0.9, label=label, gid="tether")

    # Paths, waypoints, start and goal ----------------------------------------------
    for v in VEHICLES:
        p = view.positions[v]
        color, name = _COLORS[v], _LABELS[v]
        top.plot(p[:, 1], p[:, 0], color=color, linewidth=2.0, label=f"{name} path", gid=f"path-{v}")
        side.plot(section.x(p), p[:, 2], color=color, linewidth=2.0, label=f"{name} path", gid=f"path-{v}")
        if v in view.waypoints:
            w = view.waypoints[v]
            top.plot(w[:, 1], w[:, 0], linestyle="none", marker=".", color=color, markersize=4, alpha=0.7)
        for ax, xs, ys in ((top, p[[0, -1], 1], p[[0, -1], 0]), (side, section.x(p[[0, -1]]), p[[0, -1], 2])):
            ax.plot(xs[:1], ys[:1], linestyle="none", marker="o", markersize=8, markerfacecolor="white",
                    markeredgecolor=color, markeredgewidth=2, label=f"{name} start" if ax is top else None)
            ax.plot(xs[1:], ys[1:], linestyle="none", marker="*", markersize=14, color=color,
                    markeredgecolor="black", markeredgewidth=0.6, label=f"{name} goal" if ax is top else None)

    margin = 0.05 * max(e1 - e0, n1 - n0)
    top.set_xlim(e0 - margin, e1 + margin)
    top.set_ylim(n0 - margin, n1 + margin)
    top.set_aspect("equal", adjustable="box")
    top.set_xlabel("east [m]")
    top.set_ylabel("north [m]")
    top.set_title("top view")
    top.grid(True, alpha=0.3)

    side.set_xlim(x_range[0] - margin, x_range[1] + margin)
    side.set_ylim(deepest + 0.5, -1.0)  # depth grows downwards
    side.set_xlabel(f"horizontal distance along bearing {section.bearing_deg:.0f} deg from the {_LABELS[view.first_vehicle]} start [m]")
    side.set_ylabel("depth [m] (down)")
    side.set_title("side view (projected on the vertical plane along the bearing)")
    side.grid(True, alpha=0.3)
    _figure_legend(fig, (top, side))
    return fig


def plot_plan(plan: dict, path: Path, *, tether_instants: int = 6, dpi: int = 110) -> None:
    """Draw ``plan`` (top view and side view) and save it as an image at ``path`` (PNG by its suffix).

    Missing parent folders are created; the plan dict is not modified.
    """
    fig = plan_figure(plan, tether_instants=tether_instants)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
