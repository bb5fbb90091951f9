"""The world a plan lives in: bounds, seabed and obstacles, in local NED metres.

``World.clearance`` is the one question the planner, the checker and the simulator
ask of the geometry: how far is each point from the nearest obstacle or the seabed?
It is vectorised over points and culls obstacles by bounding box, so a wind farm of a
hundred monopiles costs little more per query than a tank with one panel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from coralguide.obstacles import FloatArray, Obstacle


@dataclass(frozen=True)
class Bounds:
    """Rectangular working area: ``north_m`` and ``east_m`` as (min, max); down from
    the surface (0) to ``max_depth_m``."""

    north_m: tuple[float, float]
    east_m: tuple[float, float]
    max_depth_m: float

    def contains(self, points: FloatArray, margin_m: float = 0.0) -> np.ndarray:
        """True for each NED point inside the bounds shrunk by ``margin_m`` horizontally."""
        p = np.asarray(points, float)
        return (
            (p[..., 0] >= self.north_m[0] + margin_m)
            & (p[..., 0] <= self.north_m[1] - margin_m)
            & (p[..., 1] >= self.east_m[0] + margin_m)
            & (p[..., 1] <= self.east_m[1] - margin_m)
            & (p[..., 2] >= -1e-9)
            & (p[..., 2] <= self.max_depth_m + 1e-9)
        )


class Seabed:
    """Seabed depth (down positive) as a function of north/east.

    Either flat (``depth_m``) or a regular grid of depths sampled at ``north_m`` x
    ``east_m`` (bilinear between samples, clamped outside). ``clearance`` is the
    vertical gap scaled by the cosine of the steepest slope, so that, like the
    obstacle fields, it never overstates the true distance to the bed.
    """

    def __init__(
        self,
        depth_m: float | None = None,
        *,
        north_m: Sequence[float] | None = None,
        east_m: Sequence[float] | None = None,
        depths_m: Sequence[Sequence[float]] | None = None,
    ) -> None:
        if depths_m is None:
            if depth_m is None or depth_m <= 0:
                raise ValueError("a flat seabed needs a positive depth_m")
            self._flat: float | None = float(depth_m)
            self._interp = None
            self._slope_scale = 1.0
            self.max_depth_m = float(depth_m)
            self.min_depth_m = float(depth_m)
            return
        grid = np.asarray(depths_m, float)
        n = np.asarray(north_m, float)
        e = np.asarray(east_m, float)
        if grid.shape != (n.size, e.size):
            raise ValueError(
                f"seabed grid is {grid.shape[0]}x{grid.shape[1]} but north has {n.size} "
                f"and east {e.size} samples"
            )
        if n.size < 2 or e.size < 2 or np.any(np.diff(n) <= 0) or np.any(np.diff(e) <= 0):
            raise ValueError("seabed north and east samples must be increasing, at least 2 each")
        if np.any(grid <= 0):
            raise ValueError("seabed depths must be positive (down is positive)")
        self._flat = None
        self._interp = RegularGridInterpolator((n, e), grid, bounds_error=False, fill_value=None)
        dn = np.abs(np.diff(grid, axis=0)) / np.diff(n)[:, None]
        de = np.abs(np.diff(grid, axis=1)) / np.diff(e)[None, :]
        max_grad = float(np.hypot(dn.max(initial=0.0), de.max(initial=0.0)))
        self._slope_scale = 1.0 / np.sqrt(1.0 + max_grad**2)
        self.max_depth_m = float(grid.max())
        self.min_depth_m = float(grid.min())
        self._grid = (n, e, grid)

    @property
    def is_flat(self) -> bool:
        return self._flat is not None

    def depth(self, north_east: FloatArray) -> FloatArray:
        """Seabed depth [m, down positive] below each (north, east) point (..., 2)."""
        ne = np.asarray(north_east, float)
        if self._flat is not None:
            return np.full(ne.shape[:-1], self._flat)
        n, e, _ = self._grid
        clipped = np.stack(
            [np.clip(ne[..., 0], n[0], n[-1]), np.clip(ne[..., 1], e[0], e[-1])], axis=-1
        )
        return self._interp(clipped.reshape(-1, 2)).reshape(ne.shape[:-1])

    def clearance(self, points: FloatArray) -> FloatArray:
        """Conservative distance [m] above the seabed; negative below it."""
        p = np.asarray(points, float)
        return (self.depth(p[..., :2]) - p[..., 2]) * self._slope_scale

    def to_dict(self) -> dict:
        if self._flat is not None:
            return {"depth_m": self._flat}
        n, e, grid = self._grid
        return {"north_m": n.tolist(), "east_m": e.tolist(), "depths_m": grid.tolist()}


_CULL_CHUNK = 2048
_CULL_MIN_OBSTACLES = 4


@dataclass
class World:
    """Bounds, seabed and obstacles; answers clearance queries for NED points."""

    bounds: Bounds
    seabed: Seabed
    obstacles: list[Obstacle] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.obstacles:
            boxes = [o.aabb() for o in self.obstacles]
            self._lo = np.array([b[0] for b in boxes])
            self._hi = np.array([b[1] for b in boxes])
        else:
            self._lo = np.zeros((0, 3))
            self._hi = np.zeros((0, 3))

    def _candidates(self, points: FloatArray, cutoff_m: float) -> list[int]:
        """Indices of obstacles that could be nearer than ``cutoff_m`` to any point."""
        if not self.obstacles:
            return []
        if not np.isfinite(cutoff_m) or len(self.obstacles) <= _CULL_MIN_OBSTACLES:
            # With a handful of obstacles the box test costs more than it saves.
            return list(range(len(self.obstacles)))
        lo = points.min(axis=0) - cutoff_m
        hi = points.max(axis=0) + cutoff_m
        hit = np.all((self._hi >= lo) & (self._lo <= hi), axis=1)
        return np.flatnonzero(hit).tolist()

    def obstacle_distance(self, points: FloatArray, cutoff_m: float = np.inf) -> FloatArray:
        """Signed distance [m] to the nearest obstacle, capped at ``cutoff_m``."""
        p = np.asarray(points, float)
        flat = p.reshape(-1, 3)
        out = np.full(flat.shape[0], cutoff_m if np.isfinite(cutoff_m) else np.inf)
        if flat.shape[0] == 0 or not self.obstacles:
            return out.reshape(p.shape[:-1])
        # Consecutive points (along a path, a tether, a tile) lie close together, so
        # culling per chunk keeps only the few obstacles near each stretch of a long
        # query: a 500 m transit through a hundred piles meets a handful at a time.
        chunk = _CULL_CHUNK if len(self.obstacles) > _CULL_MIN_OBSTACLES else flat.shape[0]
        for start in range(0, flat.shape[0], chunk):
            part = flat[start : start + chunk]
            view = out[start : start + chunk]
            reach = cutoff_m
            if not np.isfinite(reach):
                # Without a cutoff the nearest obstacle must be found: bound the search by
                # the distance to the nearest obstacle's box from the chunk's centre.
                reach = self._reach_bound(part)
            for i in self._candidates(part, reach):
                np.minimum(view, self.obstacles[i].signed_distance(part), out=view)
        return out.reshape(p.shape[:-1])

    def _reach_bound(self, points: FloatArray) -> float:
        """A distance within which the nearest obstacle of every point surely lies."""
        lo, hi = points.min(axis=0), points.max(axis=0)
        centre = 0.5 * (lo + hi)
        # Every obstacle lies inside its box, so some point of it is no further from the
        # centre than the box's farthest corner; add the chunk's own radius.
        far = np.linalg.norm(np.maximum(np.abs(self._lo - centre), np.abs(self._hi - centre)), axis=1)
        return float(far.min() + 0.5 * np.linalg.norm(hi - lo))

    def clearance(self, points: FloatArray, cutoff_m: float = np.inf) -> FloatArray:
        """Distance [m] to the nearest obstacle or the seabed (negative inside)."""
        p = np.asarray(points, float)
        return np.minimum(self.obstacle_distance(p, cutoff_m), self.seabed.clearance(p))

    def nearest_obstacle(self, point: FloatArray) -> tuple[int, float]:
        """Index and signed distance of the obstacle nearest to one point (-1 if none)."""
        if not self.obstacles:
            return -1, float("inf")
        d = [float(o.signed_distance(np.asarray(point, float)[None, :])[0]) for o in self.obstacles]
        i = int(np.argmin(d))
        return i, d[i]
