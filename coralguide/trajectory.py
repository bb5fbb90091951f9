"""Step 4c of Algorithm 1: sampling the timed plan.

Each vehicle's position at plan time t is p_v(s_v(sigma(t))): its C2 path (``path``),
its progress along the C2 coordination path (``coordination``) and the shared C2
clock (``warp``). The plan
file samples that one smooth curve every ``dt`` (0.1 s): positions, and velocities
that are its exact derivative by the chain rule (not a separately smoothed series),
so a follower of position and velocity setpoints sees one consistent trajectory.
The boat's yaw is its path's heading (continuous, held while stopped); the AUV's
turns from its start yaw to its goal yaw with its progress.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coralguide.coordination import CoordinationPath
from coralguide.timing import VehiclePath
from coralguide.warp import Motion, TimeWarp, motion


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


def sample_motion(path: VehiclePath, coord: CoordinationPath, index: int, warp: TimeWarp, t_s: np.ndarray) -> Motion:
    """Vehicle ``index``'s exact position, velocity and acceleration at plan times ``t_s``."""
    sigma, rate, rate_dot = (a[:, 0] for a in warp.derivatives(t_s))
    return motion(path, coord, index, sigma, rate, rate_dot)


def path_yaw(path: VehiclePath, s_m: np.ndarray, start_yaw_rad: float) -> np.ndarray:
    """The boat's yaw: its path's heading at ``s_m``, unwrapped from its start yaw."""
    yaw = np.unwrap(np.concatenate([[start_yaw_rad], path.path.heading(s_m)]))[1:]
    return yaw
