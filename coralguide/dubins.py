"""Shortest paths of bounded curvature in the plane (Dubins), for the ASV.

Poses are (north, east, yaw) with yaw in radians from north, clockwise positive, so
the heading vector is (cos yaw, sin yaw) in (north, east). In these coordinates the
usual Dubins formulas apply unchanged; a "left" arc (``'L'``) is one along which yaw
increases, which on a north-up map is a turn to starboard. The words follow Shkel &
Lumelsky, "Classification of the Dubins set" (2001).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi
_EPS = 1e-9
_COINCIDENT = 1e-13  # p2 below this is roundoff: turning circles that coincide


def _mod(a: float) -> float:
    return a % TWO_PI


@dataclass(frozen=True)
class DubinsPath:
    """Segments as (kind, length_m) with kind in 'L', 'S', 'R'; from ``start`` pose."""

    start: tuple[float, float, float]
    radius_m: float
    segments: tuple[tuple[str, float], ...]

    @property
    def length_m(self) -> float:
        return sum(length for _, length in self.segments)

    def sample(self, step_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Points (M, 2) north/east and yaws (M,) every ``step_m`` or less, both ends included."""
        n, e, yaw = self.start
        pts = [(n, e)]
        yaws = [yaw]
        for kind, length in self.segments:
            if length <= 0:
                continue
            count = max(1, int(math.ceil(length / step_m)))
            s = np.linspace(0.0, length, count + 1)[1:]
            sn, se, sy = _advance(n, e, yaw, kind, s, self.radius_m)
            pts.extend(zip(sn.tolist(), se.tolist()))
            yaws.extend(sy.tolist())
            n, e, yaw = float(sn[-1]), float(se[-1]), float(sy[-1])
        return np.asarray(pts), np.asarray(yaws)

    def end_pose(self) -> tuple[float, float, float]:
        n, e, yaw = self.start
        for kind, length in self.segments:
            sn, se, sy = _advance(n, e, yaw, kind, np.array([length]), self.radius_m)
            n, e, yaw = float(sn[0]), float(se[0]), float(sy[0])
        return n, e, yaw


def _advance(n: float, e: float, yaw: float, kind: str, s: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if kind == "S":
        return n + s * math.cos(yaw), e + s * math.sin(yaw), np.full_like(s, yaw)
    sign = 1.0 if kind == "L" else -1.0
    new_yaw = yaw + sign * s / radius
    dn = sign * radius * (np.sin(new_yaw) - math.sin(yaw))
    de = -sign * radius * (np.cos(new_yaw) - math.cos(yaw))
    return n + dn, e + de, new_yaw


def arc(start: tuple[float, float, float], curvature_per_m: float, length_m: float, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and yaws along a constant-curvature arc (curvature > 0 increases yaw)."""
    count = max(1, int(math.ceil(length_m / step_m)))
    s = np.linspace(0.0, length_m, count + 1)
    n, e, yaw = start
    if abs(curvature_per_m) < 1e-12:
        sn, se, sy = _advance(n, e, yaw, "S", s, 1.0)
    else:
        sn, se, sy = _advance(n, e, yaw, "L" if curvature_per_m > 0 else "R", s, 1.0 / abs(curvature_per_m))
    return np.stack([sn, se], axis=-1), sy


def shortest_path(start: tuple[float, float, float], goal: tuple[float, float, float], radius_m: float) -> DubinsPath:
    """The shortest of the six Dubins words from pose ``start`` to pose ``goal``."""
    dn, de = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dn, de) / radius_m
    if d == 0.0 and _mod(goal[2] - start[2]) == 0.0:
        # Already there: the formulas below would take atan2(0, 0) and go round a full circle.
        return DubinsPath(start, radius_m, (("S", 0.0),))
    phi = math.atan2(de, dn)
    a = _mod(start[2] - phi)
    b = _mod(goal[2] - phi)
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    cab = math.cos(a - b)
    candidates: list[tuple[str, tuple[float, float, float]]] = []

    # Paths without a straight part sit exactly on the p2 = 0 and |tmp| = 1 boundaries,
    # where rounding alone would drop the shortest word: hence the tolerances. Where
    # p2 vanishes for LSL / RSR the turning circles coincide: the path is one arc, and
    # the straight's direction (the atan2 of two roundoff-sized numbers) is meaningless.
    p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
    if p2 < _COINCIDENT:
        candidates.append(("LSL", (_mod(b - a), 0.0, 0.0)))
    else:
        tmp = math.atan2(cb - ca, d + sa - sb)
        candidates.append(("LSL", (_mod(-a + tmp), math.sqrt(p2), _mod(b - tmp))))
    p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
    if p2 < _COINCIDENT:
        candidates.append(("RSR", (_mod(a - b), 0.0, 0.0)))
    else:
        tmp = math.atan2(ca - cb, d - sa + sb)
        candidates.append(("RSR", (_mod(a - tmp), math.sqrt(p2), _mod(-b + tmp))))
    p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
    if p2 >= -_EPS:
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        candidates.append(("LSR", (_mod(-a + tmp), p, _mod(-b + tmp))))
    p2 = -2 + d * d + 2 * cab - 2 * d * (sa + sb)
    if p2 >= -_EPS:
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        candidates.append(("RSL", (_mod(a - tmp), p, _mod(b - tmp))))
    tmp = (6 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8
    if abs(tmp) <= 1 + _EPS:
        p = _mod(TWO_PI - math.acos(max(-1.0, min(1.0, tmp))))
        t = _mod(a - math.atan2(ca - cb, d - sa + sb) + p / 2)
        candidates.append(("RLR", (t, p, _mod(a - b - t + p))))
    tmp = (6 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8
    if abs(tmp) <= 1 + _EPS:
        p = _mod(TWO_PI - math.acos(max(-1.0, min(1.0, tmp))))
        t = _mod(-a - math.atan2(ca - cb, d + sa - sb) + p / 2)
        candidates.append(("LRL", (t, p, _mod(b - a - t + p))))

    # A turn a hair below 2 pi is a zero turn that rounding pushed through _mod.
    candidates = [
        (w, tuple(0.0 if kind != "S" and v > TWO_PI - _EPS else v for kind, v in zip(w, params))) for w, params in candidates
    ]
    word, params = min(candidates, key=lambda c: sum(c[1]))
    segments = tuple((k, v * radius_m) for k, v in zip(word, params))
    return DubinsPath(start, radius_m, segments)


def path_to_point(start: tuple[float, float, float], goal_ne: tuple[float, float], radius_m: float) -> DubinsPath | None:
    """Shortest turn-then-straight path to a point, free final heading (None if the
    point lies inside both turning circles)."""
    n, e, yaw = start
    best: DubinsPath | None = None
    for kind, sign in (("L", 1.0), ("R", -1.0)):
        cn = n - sign * radius_m * math.sin(yaw)
        ce = e + sign * radius_m * math.cos(yaw)
        rho = math.hypot(goal_ne[0] - cn, goal_ne[1] - ce)
        if rho < radius_m * (1.0 - _EPS):
            continue
        rho = max(rho, radius_m)  # a point on the circle, up to rounding
        gamma = math.atan2(goal_ne[1] - ce, goal_ne[0] - cn)
        straight = math.sqrt(max(rho * rho - radius_m * radius_m, 0.0))
        if sign > 0:
            zeta = gamma - math.acos(radius_m / rho)
            turn = _mod(zeta - (yaw - math.pi / 2))
        else:
            zeta = gamma + math.acos(radius_m / rho)
            turn = _mod((yaw + math.pi / 2) - zeta)
        if turn > TWO_PI - 1e-9:
            turn = 0.0
        candidate = DubinsPath(start, radius_m, ((kind, turn * radius_m), ("S", straight)))
        if best is None or candidate.length_m < best.length_m:
            best = candidate
    return best
