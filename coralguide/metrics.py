"""Table I metrics of a plan, with this project's definitions (docs/analysis.md, "Metrics"):

LASV, LAUV   path length of each vehicle [m]
NC           collision events: contiguous intervals in which a vehicle body or the
             tether is inside an obstacle or the seabed
NT           tether over-stretch events (ends further apart than its length)
CASV, CAUV   computation time of the ASV's and AUV's path [s] (set by the planner)
AVGD         mean ASV-AUV distance over the trajectory [m]
STDS, STDU   standard deviation of the ASV's and AUV's speed over the trajectory [m/s]
STDT         standard deviation of the speed of the tether's middle lumped point [m/s]
DOBS         smallest distance from a vehicle body or the tether to any obstacle [m]
             (None without obstacles)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from coralguide.planfile import PlanData
from coralguide.verify import CheckReport


def _length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _speed_std(points: np.ndarray, t: np.ndarray) -> float:
    v = np.linalg.norm(np.diff(points, axis=0), axis=1) / np.diff(t)
    return float(np.std(v))


def plan_metrics(plan: PlanData, report: CheckReport) -> dict[str, Any]:
    """Metrics from a checked plan (the check's dense inspection is reused)."""
    ins = report.inspection
    if ins is None:
        raise ValueError("plan_metrics needs the report of check_plan (it reuses its dense inspection)")
    t = plan.t_s
    mid = ins.tether_points[:, ins.tether_points.shape[1] // 2]
    # Tether midpoint speed on the plan's own sample times, like the vehicles' speeds.
    mid_on_t = np.column_stack([np.interp(t, ins.t_s, mid[:, a]) for a in range(3)])
    collisions = report.count({"collision", "seabed", "tether_collision", "tether_seabed"})
    has_obstacles = bool(plan.world.obstacles)
    dobs = None
    if has_obstacles:
        dobs = float(min(ins.body_obstacle_m["asv"].min(), ins.body_obstacle_m["auv"].min(), ins.tether_obstacle_m.min()))
    return {
        "LASV": _length(ins.position["asv"]),
        "LAUV": _length(ins.position["auv"]),
        "NC": collisions,
        "NT": report.count({"tether_length"}),
        "AVGD": float(np.mean(np.linalg.norm(plan.position["asv"] - plan.position["auv"], axis=1))),
        "STDS": float(np.std(np.linalg.norm(plan.velocity["asv"], axis=1))),
        "STDU": float(np.std(np.linalg.norm(plan.velocity["auv"], axis=1))),
        "STDT": _speed_std(mid_on_t, t),
        "DOBS": dobs,
        "DURATION": float(t[-1]),
    }
