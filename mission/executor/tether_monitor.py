"""Watching the tether from the two vehicles' estimates.

The chord between the attachment points over the tether's length says how stretched it
is; the length-constrained catenary (``coralguide.tether``) says where it hangs, and the
plan's world how clear of obstacles and the seabed it is. Levels: ``ok``; ``near`` from
``near_ratio`` (the leader waits: the plan clock stops until the follower closes up);
``limit`` from ``limit_ratio`` (a failsafe); ``over`` beyond the length.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from coralguide.constraints import TetherConstraint
from coralguide.planfile import PlanData
from mission.events import TetherSnapshot


@dataclass(frozen=True)
class TetherLimits:
    near_ratio: float = 0.96  # the plan clock waits: the leader stops until the follower closes up
    limit_ratio: float = 1.0  # the tether at its length: a failsafe (the cable would pull on both)
    min_clearance_m: float = 0.05


def plan_tether(plan: PlanData, n_points: int | None = None) -> TetherConstraint:
    """The plan's tether as the planner models it (catenary of its length between the attachment
    points), with no clearance or slack reserve: the cable as it is, to be judged."""
    return TetherConstraint(plan.world, float(plan.tether_length_m), tuple(plan.asv_attach_ned), tuple(plan.auv_attach_ned),
                            clearance_m=0.0, n_points=n_points or int(plan.lumped_points), max_chord_ratio=1.0)


class TetherMonitor:
    """Evaluates the tether for a pair of plan-frame vehicle positions."""

    def __init__(self, plan: PlanData, limits: TetherLimits = TetherLimits(), n_points: int | None = None) -> None:
        self.limits = limits
        self.length_m = float(plan.tether_length_m)
        self._constraint = plan_tether(plan, n_points)
        self._world = plan.world
        self._last_shape: TetherSnapshot | None = None
        self._last_shape_s = -1e9

    def evaluate(self, asv_ned: np.ndarray, auv_ned: np.ndarray, *, shape: bool = True) -> TetherSnapshot:
        """The tether between the two positions. ``shape=False`` gives the chord only (cheap:
        every cycle); the catenary and its clearance are worked out with ``shape=True``."""
        asv = np.asarray(asv_ned, dtype=float)
        auv = np.asarray(auv_ned, dtype=float)
        a = asv + np.asarray(self._constraint.asv_attach_ned)
        b = auv + np.asarray(self._constraint.auv_attach_ned)
        distance = float(np.linalg.norm(b - a))
        ratio = distance / self.length_m
        points = clearance = None
        if shape:
            points = self._constraint.shapes(asv, auv).points[0]
            clearance = float(self._world.clearance(points[1:-1]).min()) if len(points) > 2 else None
        if ratio > 1.0:
            level = "over"
        elif ratio >= self.limits.limit_ratio:
            level = "limit"
        elif ratio >= self.limits.near_ratio:
            level = "near"
        else:
            level = "ok"
        return TetherSnapshot(distance, self.length_m, ratio, self.length_m - distance, clearance, points, level)

    def watch(self, asv_ned: np.ndarray, auv_ned: np.ndarray, now_s: float | None, shape_period_s: float = 0.2) -> TetherSnapshot:
        """The tether every cycle: its chord afresh, its catenary and clearance at most every
        ``shape_period_s`` of vehicle time ``now_s`` (the last shape beside the chord meanwhile)."""
        shape = now_s is None or now_s - self._last_shape_s >= shape_period_s
        if shape and now_s is not None:
            self._last_shape_s = now_s
        tether = self.evaluate(asv_ned, auv_ned, shape=shape)
        if shape:
            self._last_shape = tether
        elif self._last_shape is not None:
            tether = replace(tether, points_ned=self._last_shape.points_ned, clearance_m=self._last_shape.clearance_m)
        return tether
