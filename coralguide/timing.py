"""Step 3a of Algorithm 1: timing and synchronization (eqs. 2-4).

Each vehicle's speed along its path follows the trapezoidal law of eq. (2):
accelerate at ``a`` up to ``v_max``, cruise, decelerate. The law is applied as a
speed-limit profile over arc length (forward pass from rest, backward pass to rest),
which also stops the vehicle wherever it must wait for its partner and slows it where
the path curves (lateral acceleration). The time each vehicle needs for each
synchronized segment follows, ``T_sync`` is the larger of the two (eq. 3), and each
vehicle's segment speed is its segment length over that common duration (eq. 4).

These knot times are the reference clock of both vehicles' progress (``progress``);
the limits themselves are then enforced exactly, on the smooth trajectory, by the
shared time scaling of ``warp``. The shares of the acceleration budget below only
shape the reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coralguide.path import SmoothPath

# Share of the acceleration budget given to speeding up along the path; the rest
# is left for the normal (turning) acceleration.
TANGENTIAL_SHARE = 0.8
LATERAL_SHARE = 0.5


@dataclass
class VehiclePath:
    """A vehicle's smoothed geometric path and its synchronized waypoints.

    ``path`` the C2 curve (arc length ``s`` in metres); ``sync_s`` (M,) the arc-length
    position at each synchronized waypoint (non-decreasing: equal values mean the
    vehicle waits).
    """

    name: str
    path: SmoothPath
    sync_s: np.ndarray
    max_speed_m_s: float
    max_accel_m_s2: float
    grid_step_m: float = 0.05
    curve_s: np.ndarray = field(init=False, repr=False)  # an even grid along the path

    def __post_init__(self) -> None:
        self.curve_s = self.path.sample_s(self.grid_step_m)
        self._kappa: np.ndarray | None = None

    @property
    def length_m(self) -> float:
        return self.path.length_m

    def curvature(self) -> np.ndarray:
        """Curvature [1/m] of the path at ``curve_s``."""
        if self._kappa is None:
            self._kappa = self.path.curvature(self.curve_s)
        return self._kappa


def trapezoid_time(distance_m: float, accel_m_s2: float, max_speed_m_s: float) -> float:
    """Eq. (2): time to cover ``distance_m`` from rest, accelerating at ``accel`` up to ``v_max``."""
    t_accel = max_speed_m_s / accel_m_s2
    d_accel = 0.5 * accel_m_s2 * t_accel**2
    if distance_m <= d_accel:
        return float(np.sqrt(2.0 * distance_m / accel_m_s2))
    return float(t_accel + (distance_m - d_accel) / max_speed_m_s)


def speed_profile(path: VehiclePath) -> np.ndarray:
    """Trapezoidal speed limit [m/s] at each curve point: rest at both ends and at
    every waypoint where the vehicle waits, ``v_max`` and the turning limit elsewhere."""
    s = path.curve_s
    a_t = TANGENTIAL_SHARE * path.max_accel_m_s2
    a_n = LATERAL_SHARE * path.max_accel_m_s2
    kappa = path.curvature()
    limit = np.minimum(path.max_speed_m_s, np.sqrt(a_n / np.maximum(kappa, 1e-9)))
    limit[0] = limit[-1] = 0.0
    waits = path.sync_s[1:][np.diff(path.sync_s) <= 1e-9]
    if waits.size:
        idx = np.clip(np.searchsorted(s, waits), 0, len(s) - 1)
        limit[idx] = 0.0
    v = limit.copy()
    ds = np.diff(s)
    for i in range(1, len(s)):
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2.0 * a_t * ds[i - 1]))
    for i in range(len(s) - 2, -1, -1):
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * a_t * ds[i]))
    return v


def segment_times(path: VehiclePath) -> np.ndarray:
    """Time [s] the vehicle needs for each synchronized segment at its speed profile."""
    v = speed_profile(path)
    s = path.curve_s
    ds = np.diff(s)
    v_mid = 0.5 * (v[:-1] + v[1:])
    # A sub-segment between two rest points (v = 0 at both ends) is never needed in
    # practice; guard the division all the same.
    dt = ds / np.maximum(v_mid, 1e-3)
    t_cum = np.concatenate([[0.0], np.cumsum(dt)])
    t_sync = np.interp(path.sync_s, s, t_cum)
    return np.diff(t_sync)


@dataclass
class Synchronization:
    """Common knot times and each vehicle's segment speeds (eqs. 3-4)."""

    knot_times_s: np.ndarray  # (M,) T_sync, first 0
    segment_speeds_m_s: dict[str, np.ndarray]  # per vehicle (M-1,) V_i


def synchronize(paths: list[VehiclePath], min_segment_s: float = 0.05) -> Synchronization:
    """Eq. (3): T_sync per waypoint is the slower vehicle's arrival; eq. (4) speeds."""
    times = np.stack([segment_times(p) for p in paths])
    dt = np.maximum(times.max(axis=0), min_segment_s)
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    speeds = {p.name: np.diff(p.sync_s) / dt for p in paths}
    return Synchronization(knot_times_s=knots, segment_speeds_m_s=speeds)


def independent_knots(path: VehiclePath) -> np.ndarray:
    """Knot times for one vehicle alone, each segment started from rest (eq. 2 per segment).

    This is the ablation baseline's timing: no synchronization, stop-and-go.
    """
    d = np.diff(path.sync_s)
    dt = np.array([trapezoid_time(x, path.max_accel_m_s2, path.max_speed_m_s) if x > 0 else 0.0 for x in d])
    return np.concatenate([[0.0], np.cumsum(dt)])
