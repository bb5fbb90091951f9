"""Step 2 of Algorithm 1: path smoothing, by shortcuts and Bezier corners.

A lattice path zig-zags; ``shortcut`` pulls it straight wherever a straight segment
stays feasible (the caller's predicate decides: obstacle clearance for the first
vehicle, clearance plus the tether for the second). ``round_corners`` then replaces
each remaining corner by the quadratic Bezier curve of eq. (1) with control points
(A, Q, B): A and B on the incoming and outgoing segments at a distance ``delta`` from
the corner Q. The curve stays inside the triangle A-Q-B; where it is not clear
enough ``delta`` is halved, and a corner that cannot be rounded safely stays sharp.
"""

from __future__ import annotations

from math import comb
from typing import Callable

import numpy as np


def bezier(control_points: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points of the Bezier curve (eq. 1) with ``control_points`` (n+1, D) at parameters ``t``."""
    cp = np.asarray(control_points, float)
    n = cp.shape[0] - 1
    t = np.asarray(t, float)[:, None]
    basis = [comb(n, i) * (1 - t) ** (n - i) * t**i for i in range(n + 1)]
    return sum(b * p for b, p in zip(basis, cp))


def shortcut(count: int, segment_ok: Callable[[int, int], bool]) -> list[int]:
    """Indices of the points kept by greedy forward string-pulling.

    From each kept point the segment is stretched to later points while
    ``segment_ok(i, j)`` holds; the last index that worked is kept next.
    """
    kept = [0]
    i = 0
    while i < count - 1:
        j = i + 1
        while j + 1 < count and segment_ok(i, j + 1):
            j += 1
        kept.append(j)
        i = j
    return kept


def round_corners(
    points: np.ndarray,
    points_ok: Callable[[np.ndarray], bool],
    *,
    max_delta_m: float = 1.0,
    step_m: float = 0.1,
    min_angle_rad: float = np.radians(2.0),
) -> np.ndarray:
    """A dense curve through ``points`` with every corner rounded where it is safe.

    ``points_ok(samples)`` says whether a run of curve samples is acceptable
    (clear). Returns samples at most ``step_m`` apart; the first and last points are
    kept exactly.
    """
    pts = np.asarray(points, float)
    # Repeated points (a vehicle that waited) would hide the corner they sit on.
    pts = pts[np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])]
    if len(pts) < 3:
        return _densify(pts, step_m)
    out = [pts[0][None]]
    start = pts[0]
    for i in range(1, len(pts) - 1):
        q, prev, nxt = pts[i], pts[i - 1], pts[i + 1]
        din, dout = q - prev, nxt - q
        lin, lout = float(np.linalg.norm(din)), float(np.linalg.norm(dout))
        if lin < 1e-9 or lout < 1e-9:
            continue
        cos_turn = float(din @ dout) / (lin * lout)
        if np.arccos(np.clip(cos_turn, -1.0, 1.0)) < min_angle_rad:
            # Too gentle to round: kept sharp, as cutting it would leave the checked path.
            out.append(_densify(np.stack([start, q]), step_m)[1:])
            start = q
            continue
        # Half of each neighbouring segment at most, so adjacent corners never overlap.
        delta = min(max_delta_m, 0.5 * lin, 0.5 * lout)
        curve = None
        for _ in range(5):
            a = q - din / lin * delta
            b = q + dout / lout * delta
            samples = bezier(np.stack([a, q, b]), np.linspace(0.0, 1.0, max(3, int(np.ceil(2 * delta / step_m)) + 1)))
            if points_ok(samples):
                curve = samples
                break
            delta *= 0.5
        if curve is None:
            out.append(_densify(np.stack([start, q]), step_m)[1:])
            start = q
            continue
        out.append(_densify(np.stack([start, curve[0]]), step_m)[1:])
        out.append(curve[1:])
        start = curve[-1]
    out.append(_densify(np.stack([start, pts[-1]]), step_m)[1:])
    dense = np.concatenate(out)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(dense, axis=0), axis=1) > 1e-9])
    return dense[keep]


def _densify(points: np.ndarray, step_m: float) -> np.ndarray:
    out = [points[0][None]]
    for a, b in zip(points[:-1], points[1:]):
        length = float(np.linalg.norm(b - a))
        n = max(1, int(np.ceil(length / step_m)))
        s = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.append(a + s * (b - a))
    return np.concatenate(out)


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each point of a polyline (first 0)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def project_to_curve(curve: np.ndarray, curve_s: np.ndarray, points: np.ndarray, s_guess: np.ndarray, window_m: float) -> np.ndarray:
    """Arc-length position on ``curve`` nearest to each point, searched within
    ``window_m`` of ``s_guess`` and kept non-decreasing."""
    out = np.empty(len(points))
    lo = 0.0
    for i, (p, g) in enumerate(zip(points, s_guess)):
        sel = np.flatnonzero((curve_s >= max(lo, g - window_m)) & (curve_s <= g + window_m))
        if sel.size == 0:
            out[i] = max(lo, min(g, curve_s[-1]))
        else:
            j = sel[np.argmin(np.linalg.norm(curve[sel] - p, axis=1))]
            out[i] = max(lo, curve_s[j])
        lo = out[i]
    return out
