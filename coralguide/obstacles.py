"""Obstacles in the local NED frame and their exact signed distance fields.

Every obstacle answers ``signed_distance(points)`` for an ``(N, 3)`` array of NED
points (north, east, down; metres): negative inside, zero on the surface, positive
outside, and never larger than the true Euclidean distance to the solid. That last
property (the field is 1-Lipschitz) is what lets the planner and the checker turn
samples into guarantees: if a point is ``c + h/2`` clear, every point within
``h/2`` of it is at least ``c`` clear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class Obstacle(Protocol):
    """What the world needs of an obstacle."""

    def signed_distance(self, points: FloatArray) -> FloatArray:
        """Signed distance [m] of each NED point in ``points`` (N, 3) to the solid."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The obstacle as the plan file writes it."""
        ...

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        """Axis-aligned bounding box (min NED, max NED)."""
        ...


def _box_sdf(points: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    # Written per axis rather than with norm/max over the last axis: reductions over a
    # length-3 axis are several times slower in numpy than element-wise operations,
    # and this runs on every lumped tether point of every candidate the planner tries.
    qs = [np.abs(points[..., a] - 0.5 * (lo[a] + hi[a])) - 0.5 * (hi[a] - lo[a]) for a in range(3)]
    pos = [np.maximum(q, 0.0) for q in qs]
    outside = np.sqrt(pos[0] * pos[0] + pos[1] * pos[1] + pos[2] * pos[2])
    inside = np.minimum(np.maximum(np.maximum(qs[0], qs[1]), qs[2]), 0.0)
    return outside + inside


@dataclass(frozen=True)
class Box:
    """Axis-aligned box from ``min_ned`` to ``max_ned`` (metres, NED)."""

    min_ned: tuple[float, float, float]
    max_ned: tuple[float, float, float]

    def __post_init__(self) -> None:
        if any(lo >= hi for lo, hi in zip(self.min_ned, self.max_ned)):
            raise ValueError("box min must be below max on every axis")

    def signed_distance(self, points: FloatArray) -> FloatArray:
        return _box_sdf(np.asarray(points, float), np.asarray(self.min_ned), np.asarray(self.max_ned))

    def to_dict(self) -> dict[str, Any]:
        return {"type": "box", "min": list(self.min_ned), "max": list(self.max_ned)}

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        return np.asarray(self.min_ned, float), np.asarray(self.max_ned, float)


@dataclass(frozen=True)
class Cylinder:
    """Vertical cylinder: axis at ``center_ne`` (north, east), ``radius_m``, spanning
    depths ``down_m = (top, bottom)`` (down positive, top < bottom).

    A monopile that pierces the surface and stands on the seabed has a top above the
    water (negative down) and a bottom at or below the seabed depth.
    """

    center_ne: tuple[float, float]
    radius_m: float
    down_m: tuple[float, float]

    def __post_init__(self) -> None:
        if self.radius_m <= 0:
            raise ValueError("cylinder radius must be positive")
        if self.down_m[0] >= self.down_m[1]:
            raise ValueError("cylinder down range must be (top, bottom) with top < bottom")

    def signed_distance(self, points: FloatArray) -> FloatArray:
        p = np.asarray(points, float)
        radial = np.hypot(p[..., 0] - self.center_ne[0], p[..., 1] - self.center_ne[1]) - self.radius_m
        mid = 0.5 * (self.down_m[0] + self.down_m[1])
        half = 0.5 * (self.down_m[1] - self.down_m[0])
        vertical = np.abs(p[..., 2] - mid) - half
        r_out = np.maximum(radial, 0.0)
        v_out = np.maximum(vertical, 0.0)
        return np.sqrt(r_out * r_out + v_out * v_out) + np.minimum(np.maximum(radial, vertical), 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": "cylinder",
            "center": list(self.center_ne),
            "radius": self.radius_m,
            "down": list(self.down_m),
        }

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        n, e = self.center_ne
        r = self.radius_m
        return (
            np.array([n - r, e - r, self.down_m[0]]),
            np.array([n + r, e + r, self.down_m[1]]),
        )


@dataclass(frozen=True)
class Sphere:
    """Sphere of ``radius_m`` centred at ``center_ned``."""

    center_ned: tuple[float, float, float]
    radius_m: float

    def __post_init__(self) -> None:
        if self.radius_m <= 0:
            raise ValueError("sphere radius must be positive")

    def signed_distance(self, points: FloatArray) -> FloatArray:
        p = np.asarray(points, float)
        c = self.center_ned
        dn, de, dd = p[..., 0] - c[0], p[..., 1] - c[1], p[..., 2] - c[2]
        return np.sqrt(dn * dn + de * de + dd * dd) - self.radius_m

    def to_dict(self) -> dict[str, Any]:
        return {"type": "sphere", "center": list(self.center_ned), "radius": self.radius_m}

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        c = np.asarray(self.center_ned, float)
        return c - self.radius_m, c + self.radius_m


def _floats(value: Any, what: str, size: int) -> list[float]:
    try:
        arr = [float(v) for v in value]
    except (TypeError, ValueError):
        arr = []
    if not arr or not all(math.isfinite(v) for v in arr):
        raise ValueError(f"{what} needs {size} finite numbers, got {value!r}")
    return arr


def _field(data: dict[str, Any], key: str) -> Any:
    if key not in data:
        raise ValueError(f"{key} is missing")
    return data[key]


def _radius(data: dict[str, Any]) -> float:
    value = _field(data, "radius")
    try:
        radius = float(value)
    except (TypeError, ValueError):
        radius = math.nan
    if not math.isfinite(radius):
        raise ValueError(f"radius must be a finite number, got {value!r}")
    return radius


def _triple(value: Any, what: str) -> tuple[float, float, float]:
    arr = _floats(value, what, 3)
    if len(arr) != 3:
        raise ValueError(f"{what} needs 3 numbers [north, east, down], got {len(arr)}")
    return (arr[0], arr[1], arr[2])


def _pair(value: Any, what: str) -> tuple[float, float]:
    arr = _floats(value, what, 2)
    if len(arr) != 2:
        raise ValueError(f"{what} needs 2 numbers, got {len(arr)}")
    return (arr[0], arr[1])


def obstacle_from_dict(data: dict[str, Any]) -> Obstacle:
    """Build an obstacle from its plan-file / scenario-file form.

    Raises ``ValueError`` (with the offending key in the message) on bad input.
    """
    if not isinstance(data, dict):
        raise ValueError(f"an obstacle must be a table with a type, got {data!r}")
    kind = data.get("type")
    if kind == "box":
        return Box(_triple(_field(data, "min"), "min"), _triple(_field(data, "max"), "max"))
    if kind == "cylinder":
        return Cylinder(_pair(_field(data, "center"), "center"), _radius(data), _pair(_field(data, "down"), "down"))
    if kind == "sphere":
        return Sphere(_triple(_field(data, "center"), "center"), _radius(data))
    raise ValueError(f"unknown obstacle type {kind!r}: use 'box', 'cylinder' or 'sphere'")
