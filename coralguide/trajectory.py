"""Step 4 of Algorithm 1: cubic-spline velocity smoothing and sampling of the timed plan.

Each vehicle moves along its fixed path curve; its progress s(t) is a C2 cubic
spline through its synchronized knots (clamped: at rest at both ends), so its speed
profile s'(t) is smooth. Where that spline would run backwards (a vehicle waiting
between moves makes flat stretches) the monotone piecewise-cubic (PCHIP) interpolant
is used instead, which never overshoots. If the result breaks a speed or
acceleration limit anywhere (curvature included), all knot times are stretched and
the splines rebuilt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PchipInterpolator

from coralguide.timing import VehiclePath


class Progress:
    """Arc-length progress s(t) [m] of one vehicle; ``kind`` says which interpolant."""

    def __init__(self, knot_times_s: np.ndarray, knot_values_m: np.ndarray) -> None:
        self.knots = np.asarray(knot_times_s, float)
        values = np.asarray(knot_values_m, float)
        spline = CubicSpline(self.knots, values, bc_type="clamped")
        dense = np.linspace(self.knots[0], self.knots[-1], 20 * len(self.knots))
        if np.all(spline(dense, 1) >= -1e-9):
            self._f = spline
            self.kind = "cubic"
        else:
            # PCHIP's slopes, but zero at both ends: the vehicle starts and stops at rest.
            # A zero end slope stays inside the Fritsch-Carlson monotone region.
            slopes = PchipInterpolator(self.knots, values).derivative()(self.knots)
            slopes[0] = slopes[-1] = 0.0
            self._f = CubicHermiteSpline(self.knots, values, slopes)
            self.kind = "pchip"
        self.total_m = float(values[-1])

    def __call__(self, t_s: np.ndarray, derivative: int = 0) -> np.ndarray:
        t = np.clip(np.asarray(t_s, float), self.knots[0], self.knots[-1])
        out = self._f(t, derivative)
        if derivative == 0:
            out = np.clip(out, 0.0, self.total_m)
        return np.asarray(out, float)


def point_at(path: VehiclePath, s: np.ndarray) -> np.ndarray:
    """NED points at arc-length positions ``s`` on the path curve."""
    return np.column_stack([np.interp(s, path.curve_s, path.curve[:, a]) for a in range(3)])


def tangent_at(path: VehiclePath, s: np.ndarray) -> np.ndarray:
    """Unit tangents at arc-length positions ``s`` (the direction of travel).

    Tangents at the curve's points are the mean of the adjacent segment directions and
    are interpolated linearly in between, so the direction of travel, and with it the
    velocity, turns continuously along a sampled curve instead of jumping at its points.
    """
    d = np.diff(path.curve, axis=0)
    unit = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    vertex = np.vstack([unit[:1], unit[:-1] + unit[1:], unit[-1:]])
    t = np.column_stack([np.interp(s, path.curve_s, vertex[:, a]) for a in range(3)])
    return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)


def limit_ratio(path: VehiclePath, progress: Progress, samples: int = 2000) -> float:
    """Largest of speed / v_max and |acceleration| / a_max along the trajectory."""
    t = np.linspace(progress.knots[0], progress.knots[-1], samples)
    s = progress(t)
    v = progress(t, 1)
    a_t = progress(t, 2)
    kappa = np.interp(s, path.curve_s, path.curvature())
    a = np.sqrt(a_t**2 + (kappa * v**2) ** 2)
    return float(max(np.max(np.abs(v)) / path.max_speed_m_s, np.max(a) / path.max_accel_m_s2))


@dataclass
class Trajectory:
    """Both vehicles sampled on one clock.

    ``t_s`` (N,) shared sample times; per vehicle (N, 3) ``position`` and ``velocity``
    in NED and (N,) ``yaw`` in radians (0 north, clockwise positive);
    ``waypoint_t_s`` (M,) and ``waypoints`` per vehicle (M, 3): the synchronized
    waypoints both vehicles reach together.
    """

    t_s: np.ndarray
    position: dict[str, np.ndarray]
    velocity: dict[str, np.ndarray]
    yaw: dict[str, np.ndarray]
    waypoint_t_s: np.ndarray
    waypoints: dict[str, np.ndarray]

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])


def sample_times(duration_s: float, dt_s: float) -> np.ndarray:
    """0, dt, 2 dt, ... and the exact end (spacing never above ``dt_s``)."""
    n = int(np.floor(duration_s / dt_s + 1e-9))
    t = np.arange(n + 1) * dt_s
    if duration_s - t[-1] > 1e-9:
        t = np.append(t, duration_s)
    return t


def heading_yaw(velocity: np.ndarray, initial_yaw_rad: float, min_speed_m_s: float = 0.02) -> np.ndarray:
    """Yaw along the direction of horizontal travel, held while (nearly) stopped."""
    yaw = np.empty(len(velocity))
    current = initial_yaw_rad
    for i, (vn, ve, _) in enumerate(velocity):
        if np.hypot(vn, ve) > min_speed_m_s:
            current = float(np.arctan2(ve, vn))
        yaw[i] = current
    return np.unwrap(yaw)


def interpolated_yaw(fraction: np.ndarray, start_rad: float, goal_rad: float | None) -> np.ndarray:
    """Yaw turning the short way from ``start_rad`` to ``goal_rad`` as ``fraction`` goes 0 -> 1."""
    if goal_rad is None:
        return np.full(len(fraction), start_rad)
    delta = (goal_rad - start_rad + np.pi) % (2 * np.pi) - np.pi
    return start_rad + delta * np.clip(fraction, 0.0, 1.0)


def sample_vehicle(path: VehiclePath, progress: Progress, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities of a vehicle at times ``t``."""
    s = progress(t)
    v = progress(t, 1)
    return point_at(path, s), tangent_at(path, s) * v[:, None]
