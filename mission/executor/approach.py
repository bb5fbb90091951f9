"""Getting both vehicles to where the plan wants them before (or back into) the plan.

A real BlueROV2 boots at the surface and floats up whenever it is disarmed; a boat drifts
while its EKF waits for GPS. So before the plan clock starts, and again when a mission
resumes after a hold, each vehicle flies a straight leg from where it is to the plan's
position at the plan time the mission (re)starts from, with a trapezoidal speed profile
at a fraction of its limits, both legs starting together. ``ApproachTrack`` offers the same
``at(vehicle, t)`` as ``PlanTrack``, so the executor streams it the same way.

A leg that would pass through an obstacle or the seabed is refused (``ApproachError``), and
so is a pair of legs that would drag the tether across an obstacle on the way (its catenary,
``coralguide.tether``, sampled along the legs): the operator moves the vehicles, or the
executor replans from where they are, the planning core minding the tether as it always does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coralguide.planfile import PlanData
from coralguide.vehicles import VEHICLES
from coralguide.world import Bounds
from mission.events import Kinematics
from mission.executor.plan_track import PlanPoint, lag_s
from mission.executor.tether_monitor import plan_tether
from mission.executor.vehicle_profile import Role


class ApproachError(RuntimeError):
    """A straight approach leg is blocked; the message says which vehicle and by what."""


@dataclass(frozen=True)
class _Leg:
    start: np.ndarray
    end: np.ndarray
    speed_m_s: float
    accel_m_s2: float
    yaw_rad: float
    end_yaw_rad: float

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    @property
    def duration_s(self) -> float:
        length, v, a = self.length_m, self.speed_m_s, self.accel_m_s2
        if length <= 1e-9:
            return 0.0
        if length < v * v / a:  # triangular: never reaches v
            return 2.0 * math.sqrt(length / a)
        return length / v + v / a

    def at(self, t_s: float) -> PlanPoint:
        length, v, a = self.length_m, self.speed_m_s, self.accel_m_s2
        total = self.duration_s
        if length <= 1e-9 or t_s >= total:
            return PlanPoint(self.end.copy(), np.zeros(3), self.end_yaw_rad)
        t = max(0.0, t_s)
        peak = min(v, math.sqrt(length * a))
        ramp = peak / a
        if t < ramp:
            s, speed = 0.5 * a * t * t, a * t
        elif t < total - ramp:
            s, speed = 0.5 * a * ramp * ramp + peak * (t - ramp), peak
        else:
            rest = total - t
            s, speed = length - 0.5 * a * rest * rest, a * rest
        direction = (self.end - self.start) / length
        return PlanPoint(self.start + direction * s, direction * speed, self.yaw_rad)


class ApproachTrack:
    """Straight legs for both vehicles from ``here`` to ``there`` (plan-frame NED), each flown
    and checked as its ``roles`` says (``mission.executor.vehicle_profile.Role``)."""

    def __init__(self, plan: PlanData, here: dict[str, np.ndarray], there: dict[str, np.ndarray],
                 yaw_there: dict[str, float], *, roles: dict[str, Role], speed_fraction: float = 0.6,
                 check_clear: bool = True) -> None:
        self._legs: dict[str, _Leg] = {}
        for vehicle, start in here.items():
            start = np.asarray(start, dtype=float)
            end = np.asarray(there[vehicle], dtype=float)
            limits = plan.limits[vehicle]
            delta = end - start
            heading = math.atan2(delta[1], delta[0]) if np.linalg.norm(delta[:2]) > 0.3 else yaw_there[vehicle]
            leg = _Leg(start, end, speed_fraction * limits.max_speed_m_s, speed_fraction * limits.max_accel_m_s2,
                       roles[vehicle].approach_yaw_rad(heading, yaw_there[vehicle]), yaw_there[vehicle])
            if check_clear:
                self._check(plan, vehicle, roles[vehicle], leg)
            self._legs[vehicle] = leg
        if check_clear and set(self._legs) == set(VEHICLES):
            self._check_tether(plan)

    @staticmethod
    def _check(plan: PlanData, vehicle: str, role: Role, leg: _Leg) -> None:
        n = max(2, int(leg.length_m / 0.1) + 1)
        points = role.flattened(leg.start + np.linspace(0.0, 1.0, n)[:, None] * (leg.end - leg.start))
        limits = plan.limits[vehicle]
        clearance = plan.world.clearance(points)
        # The plan's own margin (body radius plus clearance, and its uncertainty budget's k sigma, as
        # the planner keeps): a leg flown in a current is set off it, and the vehicle is only where it
        # believes. A vehicle that drifted closer than that may leave, not get closer.
        budget = plan.uncertainty.clearance_margin_m(vehicle) if plan.uncertainty is not None else 0.0
        need = min(limits.radius_m + limits.clearance_m + budget, max(float(clearance[0]), limits.radius_m))
        bad = np.flatnonzero(clearance < need - 1e-9)
        if len(bad):
            where = np.round(points[bad[0]], 2).tolist()
            raise ApproachError(f"{vehicle}: the straight way to the plan passes within {max(0.0, float(clearance[bad[0]])):.2f} m "
                                f"of an obstacle or the seabed at {where}; move the vehicle clear or replan from where it is")

    def _check_tether(self, plan: PlanData, *, step_s: float = 0.25, margin_m: float = 0.05) -> None:
        """Refuse legs along which the tether would come within ``margin_m`` of an obstacle,
        unless it already hangs that close where the vehicles are (the legs cannot help that)."""
        if self.duration_s <= 0.0:
            return
        times = np.linspace(0.0, self.duration_s, max(3, int(self.duration_s / step_s) + 1))
        asv = np.array([self.at("asv", t).position_ned for t in times])
        auv = np.array([self.at("auv", t).position_ned for t in times])
        inner = plan_tether(plan).shapes(asv, auv).points[:, 1:-1]
        clearance = plan.world.obstacle_distance(inner).min(axis=-1)
        if clearance[0] < margin_m:
            return
        bad = np.flatnonzero(clearance < margin_m)
        if len(bad):
            k = int(bad[0])
            where = np.round(inner[k][int(np.argmin(plan.world.obstacle_distance(inner[k])))], 2).tolist()
            raise ApproachError(f"the tether would catch on an obstacle at {where}, {times[k]:.1f} s into the straight legs to the plan; "
                                "move the vehicles or replan from where they are")

    @property
    def duration_s(self) -> float:
        return max((leg.duration_s for leg in self._legs.values()), default=0.0)

    def at(self, vehicle: str, t_s: float) -> PlanPoint:
        return self._legs[vehicle].at(t_s)

    def distance_m(self, vehicle: str) -> float:
        return self._legs[vehicle].length_m

    def behind_s(self, vehicle: str, t_s: float, position_ned: np.ndarray) -> float:
        """Seconds ``vehicle`` at ``position_ned`` is behind its leg at ``t_s`` (negative: ahead):
        ``mission.executor.plan_track.lag_s`` of the leg's point then (a straight leg has no loop
        to search along)."""
        return lag_s(self.at(vehicle, t_s), position_ned)


def into_bounds(bounds: Bounds, position_ned) -> np.ndarray:
    """The nearest point to ``position_ned`` inside the plan's ``bounds`` (a ``coralguide.world``
    box): where the leg of a vehicle that drifted out of them starts."""
    n, e, d = (float(x) for x in position_ned)
    return np.array([min(max(n, bounds.north_m[0]), bounds.north_m[1]), min(max(e, bounds.east_m[0]), bounds.east_m[1]),
                     min(max(d, 0.0), bounds.max_depth_m)])


def settled(estimate: Kinematics | None, target_ned: np.ndarray, tolerance_m: float, max_speed_m_s: float) -> bool:
    """Within ``tolerance_m`` of ``target_ned`` and at rest there (horizontally slower than
    ``max_speed_m_s``): a vehicle still closing in would start the plan behind it."""
    if estimate is None or estimate.position_ned is None:
        return False
    if np.linalg.norm(np.asarray(estimate.position_ned) - target_ned) > tolerance_m:
        return False
    v = estimate.velocity_ned
    return v is None or float(np.linalg.norm(np.asarray(v)[:2])) <= max_speed_m_s
