"""A plan as the executor follows it: where each vehicle should be at plan time t.

``PlanTrack`` wraps a parsed plan (``coralguide.planfile.PlanData``). Between the plan's
samples it interpolates with cubic Hermite segments that use the file's velocity column, so
the setpoint stream is smooth at any rate (10-50 Hz) whatever the file's sample spacing.
Yaw is interpolated on the unwrapped angle. Times outside [0, duration] are clamped: before
the start a vehicle should be at its start, after the end at its goal, at rest.

``lag_s`` measures how far behind its plan point a vehicle is, in plan seconds: the
along-track component of (plan position - vehicle position) divided by the plan's speed
there. It is what synchronization acts on (eq. 2-4 of the paper applied at run time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coralguide.planfile import VEHICLES, PlanData

_MIN_SPEED_FOR_LAG_M_S = 0.03


@dataclass(frozen=True)
class PlanPoint:
    """One vehicle's plan at one time: position NED [m], velocity NED [m/s], yaw [rad]."""

    position_ned: np.ndarray
    velocity_ned: np.ndarray
    yaw_rad: float


class PlanTrack:
    """Interpolation, waypoints and progress over a parsed plan."""

    def __init__(self, plan: PlanData, plan_id: int = 0) -> None:
        self.plan = plan
        self.plan_id = plan_id
        self.t_s = np.asarray(plan.t_s, dtype=float)
        self._pos = {v: np.asarray(plan.position[v], dtype=float) for v in VEHICLES}
        self._vel = {v: np.asarray(plan.velocity[v], dtype=float) for v in VEHICLES}
        self._yaw = {v: np.unwrap(np.asarray(plan.yaw[v], dtype=float)) for v in VEHICLES}
        self.waypoint_t_s = np.asarray(plan.waypoint_t_s, dtype=float)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def waypoint_count(self) -> int:
        return len(self.waypoint_t_s)

    def start(self, vehicle: str) -> np.ndarray:
        return self._pos[vehicle][0].copy()

    def goal(self, vehicle: str) -> np.ndarray:
        return self._pos[vehicle][-1].copy()

    def start_yaw(self, vehicle: str) -> float:
        return float(self._yaw[vehicle][0])

    def at(self, vehicle: str, t_s: float) -> PlanPoint:
        """The plan of ``vehicle`` at plan time ``t_s`` (clamped to the plan)."""
        t = self.t_s
        if t_s <= t[0]:
            return PlanPoint(self._pos[vehicle][0].copy(), np.zeros(3), float(self._yaw[vehicle][0]))
        if t_s >= t[-1]:
            return PlanPoint(self._pos[vehicle][-1].copy(), np.zeros(3), float(self._yaw[vehicle][-1]))
        i = int(np.searchsorted(t, t_s, side="right")) - 1
        h = t[i + 1] - t[i]
        s = (t_s - t[i]) / h
        p0, p1 = self._pos[vehicle][i], self._pos[vehicle][i + 1]
        v0, v1 = self._vel[vehicle][i] * h, self._vel[vehicle][i + 1] * h
        s2, s3 = s * s, s * s * s
        position = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * v1
        velocity = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * v0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * v1) / h
        y0, y1 = self._yaw[vehicle][i], self._yaw[vehicle][i + 1]
        yaw = float(y0 + s * (y1 - y0))
        return PlanPoint(position, velocity, float(np.arctan2(np.sin(yaw), np.cos(yaw))))

    def waypoint_index(self, t_s: float) -> int:
        """Index of the next synchronized waypoint not yet reached at ``t_s`` (N when done)."""
        return int(np.searchsorted(self.waypoint_t_s, t_s + 1e-9, side="left"))

    def progress_s(self, vehicle: str, t_s: float, position_ned: np.ndarray, *, back_s: float = 6.0, ahead_s: float = 3.0,
                   time_weight_m_s: float = 0.1) -> float:
        """The plan time near ``t_s`` whose position best explains ``position_ned``.

        Searched over the plan's samples in [t - back_s, t + ahead_s], minimising the distance
        plus ``time_weight_m_s`` times the time from ``t_s``: where the path passes near itself
        (a loop, a wait) the nearer time wins, so a vehicle a little off its path is not taken
        for one far behind or ahead.
        """
        t = self.t_s
        lo = int(np.searchsorted(t, t_s - back_s, side="left"))
        hi = int(np.searchsorted(t, t_s + ahead_s, side="right"))
        if hi - lo < 1:
            return float(min(max(t_s, t[0]), t[-1]))
        distance = np.linalg.norm(self._pos[vehicle][lo:hi] - np.asarray(position_ned, dtype=float), axis=1)
        cost = distance + time_weight_m_s * np.abs(t[lo:hi] - t_s)
        return float(t[lo + int(np.argmin(cost))])

    def behind_s(self, vehicle: str, t_s: float, position_ned: np.ndarray) -> float:
        """Plan seconds ``vehicle`` at ``position_ned`` is behind its plan at ``t_s`` (negative:
        ahead): ``t_s`` less the plan time that best explains where it is (``progress_s``)."""
        return t_s - self.progress_s(vehicle, t_s, position_ned)

    def max_speed_m_s(self, vehicle: str) -> float:
        return float(np.linalg.norm(self._vel[vehicle], axis=1).max())


def lag_s(point: PlanPoint, position_ned: np.ndarray) -> float:
    """Plan seconds a vehicle at ``position_ned`` is behind ``point`` (negative: ahead).

    Where the plan barely moves (a wait, the start, the end) the lag is 0: there is no
    direction to be behind in.
    """
    speed = float(np.linalg.norm(point.velocity_ned))
    if speed < _MIN_SPEED_FOR_LAG_M_S:
        return 0.0
    along = float(np.dot(point.position_ned - np.asarray(position_ned, dtype=float), point.velocity_ned / speed))
    return along / speed
