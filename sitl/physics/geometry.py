"""Scalar-point queries on a coralguide ``World``, fast enough for every physics step.

``World.clearance`` is vectorised for many points; for one point per vehicle per step
its numpy overhead (~50 us) dominates. ``WorldGeometry`` answers the same signed
distances with plain floats for the obstacle types coralguide defines (Box, Cylinder,
Sphere: the same formulas as their ``signed_distance``) and falls back to the
world's own method for any other obstacle. It also casts the vertical ray a DVL's
altitude needs (down to the seabed or the top of an obstacle).
"""

from __future__ import annotations

import math

import numpy as np

from coralguide.obstacles import Box, Cylinder, Sphere
from coralguide.world import World


def _box_sd(o: Box, n: float, e: float, d: float) -> float:
    lo, hi = o.min_ned, o.max_ned
    qn = abs(n - 0.5 * (lo[0] + hi[0])) - 0.5 * (hi[0] - lo[0])
    qe = abs(e - 0.5 * (lo[1] + hi[1])) - 0.5 * (hi[1] - lo[1])
    qd = abs(d - 0.5 * (lo[2] + hi[2])) - 0.5 * (hi[2] - lo[2])
    outside = math.sqrt(max(qn, 0.0) ** 2 + max(qe, 0.0) ** 2 + max(qd, 0.0) ** 2)
    return outside + min(max(qn, qe, qd), 0.0)


def _cylinder_sd(o: Cylinder, n: float, e: float, d: float) -> float:
    radial = math.hypot(n - o.center_ne[0], e - o.center_ne[1]) - o.radius_m
    top, bottom = o.down_m
    vertical = abs(d - 0.5 * (top + bottom)) - 0.5 * (bottom - top)
    return math.hypot(max(radial, 0.0), max(vertical, 0.0)) + min(max(radial, vertical), 0.0)


def _sphere_sd(o: Sphere, n: float, e: float, d: float) -> float:
    c = o.center_ned
    return math.sqrt((n - c[0]) ** 2 + (e - c[1]) ** 2 + (d - c[2]) ** 2) - o.radius_m


def _box_ray(o: Box, n: float, e: float, d: float) -> float:
    lo, hi = o.min_ned, o.max_ned
    if lo[0] <= n <= hi[0] and lo[1] <= e <= hi[1] and d <= hi[2]:
        return max(lo[2] - d, 0.0)
    return math.inf


def _cylinder_ray(o: Cylinder, n: float, e: float, d: float) -> float:
    if math.hypot(n - o.center_ne[0], e - o.center_ne[1]) <= o.radius_m and d <= o.down_m[1]:
        return max(o.down_m[0] - d, 0.0)
    return math.inf


def _sphere_ray(o: Sphere, n: float, e: float, d: float) -> float:
    c = o.center_ned
    h2 = (n - c[0]) ** 2 + (e - c[1]) ** 2
    if h2 > o.radius_m**2:
        return math.inf
    half = math.sqrt(o.radius_m**2 - h2)
    if d > c[2] + half:
        return math.inf
    return max(c[2] - half - d, 0.0)


class WorldGeometry:
    """Fast single-point distance queries on one ``World``."""

    def __init__(self, world: World) -> None:
        self.world = world
        self._flat_depth = world.seabed.max_depth_m if world.seabed.is_flat else None
        self._fast: list[tuple[object, object, object]] = []
        self._slow: list[object] = []
        for o in world.obstacles:
            if isinstance(o, Box):
                self._fast.append((o, _box_sd, _box_ray))
            elif isinstance(o, Cylinder):
                self._fast.append((o, _cylinder_sd, _cylinder_ray))
            elif isinstance(o, Sphere):
                self._fast.append((o, _sphere_sd, _sphere_ray))
            else:
                self._slow.append(o)

    def seabed_depth(self, north_m: float, east_m: float) -> float:
        """Seabed depth [m, down positive] below a point."""
        if self._flat_depth is not None:
            return self._flat_depth
        return float(self.world.seabed.depth(np.array([north_m, east_m])))

    def seabed_clearance(self, north_m: float, east_m: float, down_m: float) -> float:
        """Conservative height above the seabed [m] (negative below it), as ``Seabed.clearance``."""
        if self._flat_depth is not None:
            return self._flat_depth - down_m
        return float(self.world.seabed.clearance(np.array([[north_m, east_m, down_m]]))[0])

    def obstacle_distance(self, north_m: float, east_m: float, down_m: float) -> float:
        """Signed distance [m] to the nearest obstacle (inf without obstacles)."""
        best = math.inf
        for o, sd, _ in self._fast:
            v = sd(o, north_m, east_m, down_m)  # type: ignore[operator]
            if v < best:
                best = v
        if self._slow:
            p = np.array([[north_m, east_m, down_m]])
            for o in self._slow:
                v = float(o.signed_distance(p)[0])  # type: ignore[attr-defined]
                if v < best:
                    best = v
        return best

    def obstacle_normal(self, north_m: float, east_m: float, down_m: float, eps_m: float = 1e-4) -> tuple[float, float, float]:
        """Unit outward gradient of the obstacle distance field (central differences)."""
        f = self.obstacle_distance
        gn = f(north_m + eps_m, east_m, down_m) - f(north_m - eps_m, east_m, down_m)
        ge = f(north_m, east_m + eps_m, down_m) - f(north_m, east_m - eps_m, down_m)
        gd = f(north_m, east_m, down_m + eps_m) - f(north_m, east_m, down_m - eps_m)
        length = math.sqrt(gn * gn + ge * ge + gd * gd)
        if length < 1e-12:
            return (0.0, 0.0, -1.0)
        return (gn / length, ge / length, gd / length)

    def seabed_normal(self, north_m: float, east_m: float, down_m: float, eps_m: float = 1e-3) -> tuple[float, float, float]:
        """Unit normal of the seabed pointing up into the water (NED)."""
        if self._flat_depth is not None:
            return (0.0, 0.0, -1.0)
        dn = self.seabed_depth(north_m + eps_m, east_m) - self.seabed_depth(north_m - eps_m, east_m)
        de = self.seabed_depth(north_m, east_m + eps_m) - self.seabed_depth(north_m, east_m - eps_m)
        gn, ge, gd = dn / (2 * eps_m), de / (2 * eps_m), -1.0
        length = math.sqrt(gn * gn + ge * ge + 1.0)
        return (gn / length, ge / length, gd / length)

    def range_down(self, north_m: float, east_m: float, down_m: float, max_range_m: float) -> float:
        """Distance [m] straight down to the seabed or an obstacle top (inf beyond ``max_range_m``)."""
        best = self.seabed_depth(north_m, east_m) - down_m
        for o, _, ray in self._fast:
            v = ray(o, north_m, east_m, down_m)  # type: ignore[operator]
            if v < best:
                best = v
        if self._slow:
            # Sphere tracing on the exact field of the other obstacle types.
            travelled = 0.0
            while travelled < min(best, max_range_m):
                p = np.array([[north_m, east_m, down_m + travelled]])
                step = min(float(o.signed_distance(p)[0]) for o in self._slow)  # type: ignore[attr-defined]
                if step < 1e-3:
                    best = min(best, travelled)
                    break
                travelled += step
        return best if best <= max_range_m else math.inf
