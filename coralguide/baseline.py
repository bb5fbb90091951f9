"""The paper's ablation row "A*": each vehicle's own A* path, no pairing, no
synchronization, no optimization, stop-and-go timing (eq. 2 per search segment).

It is kept so that Table I can be rerun (``coralguide evaluate``), and it is returned
as it is: its sharp corners, speed jumps and tether violations are what it measures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coralguide.smoothing import arc_lengths, project_to_curve
from coralguide.timing import independent_knots
from coralguide.trajectory import Trajectory, heading_yaw, sample_times


@dataclass
class Polyline:
    """A searched path as it is: dense points, arc lengths, segment ends, limits."""

    curve: np.ndarray
    curve_s: np.ndarray
    sync_s: np.ndarray
    max_speed_m_s: float
    max_accel_m_s2: float


def point_at(path: Polyline, s: np.ndarray) -> np.ndarray:
    """NED points at arc-length positions ``s`` on the polyline."""
    return np.column_stack([np.interp(s, path.curve_s, path.curve[:, a]) for a in range(3)])


def tangent_at(path: Polyline, s: np.ndarray) -> np.ndarray:
    """Unit tangents at arc-length positions ``s``: the mean of the adjacent segment
    directions at the points, interpolated linearly in between."""
    d = np.diff(path.curve, axis=0)
    unit = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    vertex = np.vstack([unit[:1], unit[:-1] + unit[1:], unit[-1:]])
    t = np.column_stack([np.interp(s, path.curve_s, vertex[:, a]) for a in range(3)])
    return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)


def stop_and_go(path: Polyline, knots: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each segment from rest at eq. (2)'s law, speed dropping to 0 at its end."""
    a, vmax = path.max_accel_m_s2, path.max_speed_m_s
    seg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    tau = np.clip(t - knots[seg], 0.0, None)
    t_acc = vmax / a
    dist = np.where(tau < t_acc, 0.5 * a * tau**2, 0.5 * a * t_acc**2 + vmax * (tau - t_acc))
    speed = np.where(tau < t_acc, a * tau, vmax)
    seg_len = np.diff(path.sync_s)[seg]
    done = dist >= seg_len
    s = path.sync_s[seg] + np.minimum(dist, seg_len)
    speed = np.where(done, 0.0, speed)
    finished = t >= knots[-1]
    s = np.where(finished, path.sync_s[-1], s)
    speed = np.where(finished, 0.0, speed)
    return s, speed


def baseline_trajectory(found: dict, limits: dict[str, tuple[float, float]], start_yaw: dict[str, float], dt_s: float) -> Trajectory:
    """Both vehicles' searched paths (``found[v]``: points and nodes) flown stop-and-go.

    ``limits[v]`` is (max speed, max acceleration); ``start_yaw[v]`` the initial yaw.
    """
    paths, knots = {}, {}
    for v, result in found.items():
        curve = result.points
        cs = arc_lengths(curve)
        node_s = project_to_curve(curve, cs, result.nodes, np.linspace(0, cs[-1], len(result.nodes)), window_m=cs[-1] + 1)
        node_s[0], node_s[-1] = 0.0, cs[-1]
        paths[v] = Polyline(curve, cs, np.unique(node_s), *limits[v])
        knots[v] = independent_knots(paths[v])
    duration = max(float(k[-1]) for k in knots.values())
    t = sample_times(duration, dt_s)
    pos, vel, yaw = {}, {}, {}
    for v in found:
        s, speed = stop_and_go(paths[v], knots[v], t)
        pos[v] = point_at(paths[v], s)
        vel[v] = tangent_at(paths[v], s) * speed[:, None]
    pos["asv"][:, 2] = 0.0
    vel["asv"][:, 2] = 0.0
    yaw["asv"] = heading_yaw(vel["asv"], start_yaw["asv"])
    yaw["auv"] = np.full(len(t), start_yaw["auv"])
    wt = np.array([0.0, duration])
    wps = {v: np.stack([pos[v][0], pos[v][-1]]) for v in found}
    return Trajectory(t, pos, vel, yaw, wt, wps)
