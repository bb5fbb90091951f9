"""Step 2 of Algorithm 1: path smoothing into one C2 curve per vehicle.

A lattice path zig-zags; ``shortcut`` pulls it straight wherever a straight segment
stays feasible (the caller's predicate decides: obstacle clearance for the first
vehicle, clearance plus the tether for the second). Two smoothers then turn a path
into a ``SmoothPath`` whose position, tangent and curvature are continuous:

- ``blend_corners`` (the AUV, holonomic): each corner of the shortcut polyline is
  replaced by a pair of cubic Bezier curves, eq. (1) with n = 3, as in Yang and
  Sukkarieh's continuous-curvature corner (IEEE T-RO 2010): B0, B1, B2 on the incoming
  segment and E2, E1, E0 on the outgoing one, at distances d, d - g, d - g - h from the
  corner (g = c2 c3 d, h = c3 d), both curves meeting on the bisector half way between
  B2 and E2. Three collinear control points give zero curvature where a curve leaves
  its straight segment, and the symmetry gives equal curvature where the two meet, so
  curvature is continuous along the whole path. The blend stays inside the triangle of
  the corner; where it is not clear enough ``d`` is halved.
- ``smooth_heading`` (the boat): the search's path is made of arcs of bounded
  curvature (Hybrid A*, Dubins), joined with the heading continuous but the curvature
  jumping. Its curvature, as a function of arc length, is averaged over a window
  (two moving averages: a triangular kernel), and the path is rebuilt by integrating
  the heading. An average never exceeds the largest value averaged, so the turning
  radius stays at least the search's, while the curvature becomes continuous. Start
  and end headings are kept (the curvature is mirrored at both ends), and the small
  drift of the end point (millimetres to a few centimetres) is taken out by a small
  change of heading and length (Newton's method), which keeps the path at unit speed.
"""

from __future__ import annotations

from math import comb
from typing import Callable

import numpy as np

from coralguide.obstacles import FloatArray
from coralguide.path import SmoothPath

# Yang and Sukkarieh's constants for the cubic Bezier pair: with these the curvature
# peaks where the two curves meet.
_C1 = 7.2364
_C2 = 0.4 * (np.sqrt(6.0) - 1.0)
_C3 = (_C2 + 4.0) / (_C1 + 6.0)
# 4-point Gauss-Legendre rule on [0, 1] for the arc length of each Bezier piece.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_GL_X, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_W
_BEZIER_NODES = 16  # Hermite nodes per cubic Bezier curve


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


def corner_blend(corner: FloatArray, u_in: FloatArray, u_out: FloatArray, d_m: float | FloatArray) -> tuple[np.ndarray, np.ndarray]:
    """Control points (4, 3) of the two cubic Bezier curves rounding a corner.

    ``u_in`` and ``u_out`` are the unit directions of travel into and out of the
    corner; the blend leaves the incoming segment ``d_m`` before the corner and joins
    the outgoing one ``d_m`` after it. The second curve's points are in travel order.
    Corners may be stacked: (C, 3) corners and directions, (C,) distances give (C, 4, 3).
    """
    q = np.asarray(corner, float)
    u1 = -np.asarray(u_in, float)
    u2 = np.asarray(u_out, float)
    d = np.asarray(d_m, float)[..., None]
    g, h = _C2 * _C3 * d, _C3 * d
    b0, b1, b2 = q + d * u1, q + (d - g) * u1, q + (d - g - h) * u1
    e0, e1, e2 = q + d * u2, q + (d - g) * u2, q + (d - g - h) * u2
    mid = 0.5 * (b2 + e2)
    return np.stack([b0, b1, b2, mid], axis=-2), np.stack([mid, e2, e1, e0], axis=-2)


def _cubic(cp: np.ndarray, t: np.ndarray, nu: int) -> np.ndarray:
    """``nu``-th derivative (0-2) of cubic Bezier curves (..., 4, 3) at parameters ``t`` (k,): (..., k, 3)."""
    t = np.asarray(t, float)[:, None]
    p0, p1, p2, p3 = (cp[..., i, None, :] for i in range(4))
    if nu == 0:
        return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3
    if nu == 1:
        return 3 * ((1 - t) ** 2 * (p1 - p0) + 2 * (1 - t) * t * (p2 - p1) + t**2 * (p3 - p2))
    return 6 * ((1 - t) * (p2 - 2 * p1 + p0) + t * (p3 - 2 * p2 + p1))


def _cubic_nodes(cp: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Arc lengths (..., count+1), points, unit tangents and curvature vectors (..., count+1, 3)
    of cubic Bezier curves (..., 4, 3) at ``count`` + 1 even parameters."""
    t = np.linspace(0.0, 1.0, count + 1)
    tq = (t[:-1, None] + np.diff(t)[:, None] * _GL_X[None, :]).ravel()
    speed = np.linalg.norm(_cubic(cp, tq, 1), axis=-1).reshape(cp.shape[:-2] + (count, len(_GL_X)))
    s = np.cumsum((speed * _GL_W).sum(axis=-1) * np.diff(t), axis=-1)
    s = np.concatenate([np.zeros(cp.shape[:-2] + (1,)), s], axis=-1)
    d1, d2 = _cubic(cp, t, 1), _cubic(cp, t, 2)
    n1 = np.linalg.norm(d1, axis=-1, keepdims=True)
    tangent = d1 / n1
    normal_part = d2 - np.sum(d2 * tangent, axis=-1, keepdims=True) * tangent
    return s, _cubic(cp, t, 0), tangent, normal_part / n1**2


def blend_corners(
    points: FloatArray,
    points_ok: Callable[[np.ndarray], bool] | None,
    *,
    max_delta_m: float = 1.0,
    halvings: int = 6,
    step_m: float = 0.05,
) -> SmoothPath:
    """The C2 path through a polyline's ends with every corner blended.

    ``points_ok(samples)`` says whether a corner's blend samples (at most ``step_m``
    apart) are acceptable (clear); None accepts every blend. Each corner's ``d`` starts
    at the smaller of ``max_delta_m`` and half of each neighbouring segment (so blends
    never overlap) and is halved up to ``halvings`` times until the blend is clear; the
    smallest is kept if none is (it departs from the corner by under 0.5 d, and the
    plan check decides). A path that turns straight back on itself (a 180 degree
    corner) cannot be blended: ``ValueError``.
    """
    pts = np.asarray(points, float)
    pts = pts[np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])]
    if len(pts) < 2:
        return SmoothPath.line(pts[0], pts[0])
    seg = np.diff(pts, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    unit = seg / seg_len[:, None]
    cos_turn = np.einsum("ij,ij->i", unit[:-1], unit[1:])
    if np.any(cos_turn < -1.0 + 1e-9):
        i = int(np.argmin(cos_turn)) + 1
        raise ValueError(f"the path turns straight back at {np.round(pts[i], 3).tolist()}; it cannot be rounded")
    corner = np.flatnonzero(cos_turn <= 1.0 - 1e-12) + 1  # collinear points need no blend
    u_in, u_out = unit[corner - 1], unit[corner]
    delta = np.minimum(max_delta_m, 0.5 * np.minimum(seg_len[corner - 1], seg_len[corner]))
    if points_ok is not None:
        pending = np.arange(len(corner))
        for _ in range(halvings):
            first, second = corner_blend(pts[corner[pending]], u_in[pending], u_out[pending], delta[pending])
            failed = []
            for k, c in enumerate(pending.tolist()):
                count = max(3, int(np.ceil(1.2 * delta[c] / step_m)) + 1)
                t = np.linspace(0.0, 1.0, count)
                if not points_ok(np.concatenate([bezier(first[k], t), bezier(second[k], t)])):
                    failed.append(c)
            if not failed:
                break
            pending = np.array(failed)
            delta[pending] *= 0.5
    return _blended_path(pts, cum, corner, u_in, u_out, delta)


def _blended_path(pts: np.ndarray, cum: np.ndarray, corner: np.ndarray, u_in: np.ndarray, u_out: np.ndarray, delta: np.ndarray) -> SmoothPath:
    """Hermite nodes of the polyline with the given corners blended, all corners at once."""
    first, second = corner_blend(pts[corner], u_in, u_out, delta)
    s1, p1, t1, k1 = _cubic_nodes(first, _BEZIER_NODES)
    s2, p2, t2, k2 = _cubic_nodes(second, _BEZIER_NODES)
    c = len(corner)
    # Per corner: its start (on the incoming segment) and the two curves' further nodes.
    blend_s = np.concatenate([s1, s1[:, -1:] + s2[:, 1:]], axis=1)  # (C, 2 n + 1), from the blend's start
    blend_p = np.concatenate([p1, p2[:, 1:]], axis=1)
    blend_t = np.concatenate([t1, t2[:, 1:]], axis=1)
    blend_k = np.concatenate([k1, k2[:, 1:]], axis=1)
    # Straight runs: from the previous blend's end (or the start) to this blend's start.
    prev_end = np.vstack([pts[:1], blend_p[:-1, -1]]) if c else pts[:1]
    run = np.linalg.norm(blend_p[:, 0] - prev_end, axis=1) if c else np.zeros(0)
    # start_s[k]: arc length at corner k's blend start.
    start_s = np.cumsum(run + np.concatenate([[0.0], blend_s[:-1, -1]])) if c else np.zeros(0)
    node_s = [np.zeros(1)] + [(start_s[:, None] + blend_s).ravel()] if c else [np.zeros(1)]
    node_p = [pts[:1]] + ([blend_p.reshape(-1, 3)] if c else [])
    node_t = [(u_in[:1] if c else (pts[-1:] - pts[:1]) / max(float(cum[-1]), 1e-12))] + ([blend_t.reshape(-1, 3)] if c else [])
    node_k = [np.zeros((1, 3))] + ([blend_k.reshape(-1, 3)] if c else [])
    end_s = (start_s[-1] + blend_s[-1, -1]) if c else 0.0
    last = float(np.linalg.norm(pts[-1] - (blend_p[-1, -1] if c else pts[0])))
    node_s.append(np.array([end_s + last]))
    node_p.append(pts[-1:])
    node_t.append(u_out[-1:] if c else node_t[0])
    node_k.append(np.zeros((1, 3)))
    s = np.concatenate(node_s)
    keep = np.concatenate([[True], np.diff(s) > 1e-12])  # a blend that starts where the last ended
    # Where each corner's blend maps onto the polyline it replaces.
    src = np.concatenate([[0.0], np.column_stack([cum[corner] - delta, cum[corner] + delta]).ravel(), [cum[-1]]])
    here = np.concatenate([[0.0], np.column_stack([start_s, start_s + blend_s[:, -1]]).ravel() if c else np.zeros(0), [s[-1]]])
    return SmoothPath(s[keep], np.concatenate(node_p)[keep], np.concatenate(node_t)[keep], np.concatenate(node_k)[keep], (src, here))


def _spaced(points: np.ndarray, min_step_m: float) -> np.ndarray:
    """The points without those closer than ``min_step_m`` (horizontally) to the last one
    kept, both ends kept: a sliver of a segment would concentrate its vertex's turn."""
    keep = [0]
    for i in range(1, len(points)):
        if float(np.linalg.norm(points[i, :2] - points[keep[-1], :2])) >= min_step_m:
            keep.append(i)
    if keep[-1] != len(points) - 1:
        if len(keep) > 1 and float(np.linalg.norm(points[-1, :2] - points[keep[-1], :2])) < min_step_m:
            keep[-1] = len(points) - 1
        else:
            keep.append(len(points) - 1)
    out = points[keep]
    return out if len(out) > 1 or len(points) == 1 else points[[0, -1]]


def _moving_average(values: np.ndarray, radius: int) -> np.ndarray:
    """Centred mean over 2 * radius + 1 samples (the caller pads the ends)."""
    c = np.concatenate([[0.0], np.cumsum(values)])
    w = 2 * radius + 1
    return (c[w:] - c[:-w]) / w


def smooth_heading(
    points: FloatArray,
    start_yaw_rad: float,
    end_yaw_rad: float | None,
    path_ok: Callable[[SmoothPath, np.ndarray], bool],
    *,
    max_curvature: float = np.inf,
    window_m: float = 0.5,
    halvings: int = 4,
    cell_m: float = 0.01,
    node_step_m: float = 0.1,
) -> SmoothPath:
    """The boat's C2 path: its curvature averaged over a triangular window ``window_m`` wide
    on each side, the path rebuilt from the heading, ends and end headings kept.

    ``points`` (P, 3) is a forward path whose heading is continuous (arcs joined
    tangentially); ``start_yaw_rad`` its initial heading, ``end_yaw_rad`` the final one
    (None: the last segment's). ``path_ok(path, samples)`` judges the rebuilt path
    (``samples``: its points about ``node_step_m`` apart), and so does its largest
    curvature against ``max_curvature``; the window is halved up to ``halvings`` times
    until both pass. If none does, the best attempt is kept (the plan check decides):
    one that passes ``path_ok``, then the least over ``max_curvature``.
    """
    pts = _spaced(np.asarray(points, float), 0.02)
    if len(pts) < 2:
        return SmoothPath.line(pts[0], pts[0])
    seg = np.diff(pts[:, :2], axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    total = float(seg_len.sum())
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    psi = np.unwrap(np.concatenate([[start_yaw_rad], np.arctan2(seg[:, 1], seg[:, 0])]))
    end = psi[-1] if end_yaw_rad is None else psi[-1] + ((end_yaw_rad - psi[-1] + np.pi) % (2 * np.pi) - np.pi)
    # Heading through the start, every segment's midpoint and the end: piecewise linear,
    # i.e. each vertex's turn spread evenly over the half segments either side of it.
    knot_s = np.concatenate([[0.0], 0.5 * (cum[:-1] + cum[1:]), [total]])
    knot_theta = np.concatenate([psi, [end]])
    cells = max(4, int(np.ceil(total / cell_m)))
    delta = total / cells
    edges = np.linspace(0.0, total, cells + 1)
    kappa = np.diff(np.interp(edges, knot_s, knot_theta)) / delta  # mean curvature of each cell
    window = window_m
    best: tuple[tuple[bool, float], SmoothPath] | None = None
    for _ in range(halvings + 1):
        radius = max(1, int(round(0.5 * window / delta)))
        # Mirrored ends (the heading is kept at both), then two centred moving averages.
        smooth = np.pad(kappa, 2 * radius, mode="symmetric")
        smooth = _moving_average(_moving_average(smooth, radius), radius)
        # Nodes close enough to follow the narrowest curvature ramp (2 windows wide).
        path, samples = _integrate_heading(pts[0], pts[-1], start_yaw_rad, smooth, delta, min(node_step_m, window / 3.0), total)
        bend = float(path.curvature(path.sample_s(0.01)).max(initial=0.0))
        ok = path_ok(path, samples)
        if ok and bend <= max_curvature:
            return path
        # A narrower window follows the search's path more closely (for the check), but
        # does not help the curvature: keep the best so far, preferring wide windows.
        rank = (not ok, max(bend - max_curvature, 0.0))
        if best is None or rank < best[0]:
            best = (rank, path)
        window *= 0.5
    assert best is not None
    return best[1]


def _heading_to_points(start: np.ndarray, theta: np.ndarray, delta: float) -> np.ndarray:
    """North-east points at the cell edges of a path whose heading is linear in each cell."""
    a, b = theta[:-1], theta[1:] - theta[:-1]
    small = np.abs(b) < 1e-6
    bs = np.where(small, 1.0, b)
    # Exact integrals of cos/sin over a cell where the heading is linear.
    dn = np.where(small, np.cos(a + 0.5 * b), (np.sin(a + b) - np.sin(a)) / bs)
    de = np.where(small, np.sin(a + 0.5 * b), (np.cos(a) - np.cos(a + b)) / bs)
    return start[:2] + delta * np.column_stack([np.concatenate([[0.0], np.cumsum(dn)]), np.concatenate([[0.0], np.cumsum(de)])])


def _integrate_heading(
    start: np.ndarray, goal: np.ndarray, yaw0: float, kappa: np.ndarray, delta: float, node_step_m: float, source_length_m: float
) -> tuple[SmoothPath, np.ndarray]:
    """The path whose curvature is ``kappa`` per cell of length ``delta`` from ``start`` at
    ``yaw0``, corrected to end exactly at ``goal``; and its points at the cell edges.

    The averaged curvature ends a few millimetres to centimetres off the goal. That drift
    is taken out by Newton's method on three small changes that keep the path's unit
    speed and both end headings: two heading perturbations c1 sin(pi u) + c2 sin(2 pi u)
    (u = s / length; they bend the path by about 5 drift / length^2) and a scaling of its
    length (which scales the curvature by its inverse).
    """
    u = (np.arange(len(kappa) + 1)) / len(kappa)
    base = yaw0 + np.concatenate([[0.0], np.cumsum(kappa) * delta])
    shapes = np.stack([np.sin(np.pi * u), np.sin(2.0 * np.pi * u)])
    c, scale = np.zeros(2), 1.0
    for _ in range(4):
        theta = base + c @ shapes
        ne = _heading_to_points(start, theta, delta * scale)
        miss = ne[-1] - goal[:2]
        if float(np.linalg.norm(miss)) < 1e-10:
            break
        # d(end)/d(c_i) = integral of the normal times the shape; d(end)/d(scale) = end - start.
        normal = np.column_stack([-np.sin(theta), np.cos(theta)])
        cols = [np.sum(0.5 * (normal[:-1] * shp[:-1, None] + normal[1:] * shp[1:, None]), axis=0) * delta * scale for shp in shapes]
        jac = np.column_stack(cols + [(ne[-1] - start[:2]) / scale])
        weights = np.array([1.0, 1.0, 1.0 / max(len(kappa) * delta, 1e-9)])  # length change counted per metre
        jw = jac / weights
        step = -jw.T @ np.linalg.solve(jw @ jw.T + 1e-15 * np.eye(2), miss) / weights
        c += step[:2]
        scale += step[2]
    theta = base + c @ shapes
    cell = delta * scale
    ne = _heading_to_points(start, theta, cell)
    ne[-1] = goal[:2]
    kappa_cells = np.diff(theta) / cell
    s = np.arange(len(theta)) * cell
    total = s[-1]
    k_edge = np.concatenate([[kappa_cells[0]], 0.5 * (kappa_cells[:-1] + kappa_cells[1:]), [kappa_cells[-1]]])
    tangent = np.column_stack([np.cos(theta), np.sin(theta)])
    curv = k_edge[:, None] * np.column_stack([-np.sin(theta), np.cos(theta)])
    z = np.full((len(s), 1), start[2])
    every = max(1, int(round(node_step_m / cell)))
    idx = np.unique(np.concatenate([np.arange(0, len(s), every), [len(s) - 1]]))
    points = np.hstack([ne, z])
    path = SmoothPath(
        s[idx],
        points[idx],
        np.hstack([tangent, np.zeros((len(s), 1))])[idx],
        np.hstack([curv, np.zeros((len(s), 1))])[idx],
        (np.array([0.0, source_length_m]), np.array([0.0, total])),
    )
    return path, points[::every]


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
