"""Arrival times at the synchronized waypoints and the skew between the two vehicles.

A vehicle arrives at waypoint ``i`` when it crosses the plane through the waypoint
perpendicular to its planned direction there (the planned velocity at the waypoint,
or the direction it comes from when the plan stops there), first upward crossing among
its samples whose plan time lies from the previous waypoint's time (at most ``WINDOW_S``
before) to ``WINDOW_S`` after (no limit after the last waypoint). The crossing instant is
interpolated between the two samples around it, on the mission clock and the plan
clock. At a waypoint where its plan stops it (the last, or one it then leaves slowly, as
defined below) a vehicle also arrives when it first comes within ``ARRIVED_M`` of it. That
instant is carried on by the time its plan itself takes over its last ``ARRIVED_M``, so that
a vehicle flying its plan exactly arrives at the waypoint's time by either rule. The radius
is the tracking budget (0.2 m), not a few centimetres: a plan creeps into its stop, so that
near the stop a centimetre of tracking error is a second of "arrival", and a boat held 10 cm
downstream of its goal by the current crosses the plane through it sideways, or never, at
an instant that says nothing about when it got there. Measured at the radius, where the plan
still moves, the arrival compares when each vehicle reached its goal's neighbourhood with
when its plan did; how near each came to its goal is reported apart (``goals``). One that
stops short of a final waypoint "arrives" at its closest approach (the first sample within
``CLOSE_M`` of its closest distance); one still closing in when the plan's samples end has
not arrived. The first waypoint (the start) is not an arrival, nor is one a vehicle's plan reaches slowly: at less
than ``SLOW_M_S`` on average from the previous waypoint (parked at its goal, or creeping
while its partner walks on). There an arrival time says little (a few centimetres of
tracking error are seconds), so the row says ``{v}_slow`` and has no skew; the summary
counts the waypoints both vehicles move into (``both_moving``).

Skew is ``arrival(ASV) - arrival(AUV)`` in mission seconds (positive: the AUV was
first); lateness is the plan time of the arrival minus the waypoint's time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from logs.deviation import MOVING_M_S, PlanCurves, Samples

WINDOW_S = 10.0
CLOSE_M = 0.02
ARRIVED_M = 0.2
SLOW_M_S = 0.1
_BACK_S = 1.0
_END_S = 0.5


def _direction(curves: PlanCurves, vehicle: str, t_s: float) -> np.ndarray | None:
    v = curves.velocity(vehicle, np.array([t_s]))[0]
    if np.linalg.norm(v) > MOVING_M_S:
        return v / np.linalg.norm(v)
    back = curves.position(vehicle, np.array([t_s])) - curves.position(vehicle, np.array([max(t_s - _BACK_S, 0.0)]))
    length = float(np.linalg.norm(back))
    return back[0] / length if length > 1e-3 else None


def _last_stretch_s(curves: PlanCurves, vehicle: str, t0_s: float, t1_s: float, waypoint: np.ndarray) -> float:
    """Plan seconds the plan takes over its last ``ARRIVED_M`` into ``waypoint`` (reached at ``t1_s``)."""
    grid = np.linspace(t0_s, t1_s, 400)
    outside = np.flatnonzero(np.linalg.norm(curves.position(vehicle, grid) - waypoint, axis=1) > ARRIVED_M)
    return float(t1_s - grid[outside[-1]]) if outside.size else float(t1_s - t0_s)


def _arrival(samples: Samples, idx: np.ndarray, waypoint: np.ndarray, direction: np.ndarray, last: bool,
             stretch_s: float | None) -> tuple[float, float] | None:
    """(mission, plan) time of the arrival; ``stretch_s`` (a waypoint where the plan stops the
    vehicle) is its plan's own time over the last ``ARRIVED_M``."""
    if idx.size == 0:
        return None
    s = (samples.position_ned[idx] - waypoint) @ direction
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    near = np.empty(0, int)
    if stretch_s is not None:
        near = np.flatnonzero(np.linalg.norm(samples.position_ned[idx] - waypoint, axis=1) <= ARRIVED_M)
    if near.size and (not up.size or near[0] <= up[0]):
        j = near[0]
        lo, hi = idx[max(j - 5, 0)], idx[min(j + 5, idx.size - 1)]
        span = samples.mission_s[hi] - samples.mission_s[lo]
        rate = (samples.plan_time_s[hi] - samples.plan_time_s[lo]) / span if span > 0 else 1.0
        k = idx[j]
        return float(samples.mission_s[k] + stretch_s / max(rate, 0.05)), float(samples.plan_time_s[k] + stretch_s)
    if up.size:
        k = up[0]
        a, b = idx[k], idx[k + 1]
        f = -s[k] / (s[k + 1] - s[k])
        mission = samples.mission_s[a] + f * (samples.mission_s[b] - samples.mission_s[a])
        tau = samples.plan_time_s[a] + f * (samples.plan_time_s[b] - samples.plan_time_s[a])
        return float(mission), float(tau)
    if not last:
        return None
    dist = np.linalg.norm(samples.position_ned[idx] - waypoint, axis=1)
    if int(np.argmin(dist)) == len(dist) - 1 and len(dist) > 1 and dist[-1] < dist[-2] - 1e-4:
        return None  # still closing in when the samples end: it did not arrive while flying the plan
    k = idx[int(np.flatnonzero(dist <= dist.min() + CLOSE_M)[0])]
    return float(samples.mission_s[k]), float(samples.plan_time_s[k])


def _slow(curves: PlanCurves, vehicle: str, i: int) -> bool:
    """The vehicle's plan goes from waypoint i-1 to i at less than ``SLOW_M_S`` on average."""
    wt, points = curves.plan.waypoint_t_s, curves.plan.waypoints[vehicle]
    step_m = float(np.linalg.norm(points[i] - points[i - 1]))
    return step_m < SLOW_M_S * float(wt[i] - wt[i - 1])


def _by_plan(s: Samples) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per plan id: sample indices in time order, and their plan times made non-decreasing
    (for window look-ups by bisection)."""
    out = {}
    for pid in np.unique(s.plan_id).tolist():
        idx = np.flatnonzero(s.plan_id == pid)
        out[int(pid)] = (idx, np.maximum.accumulate(s.plan_time_s[idx]))
    return out


def arrivals(samples: dict[str, Samples], curves: dict[int, PlanCurves]) -> dict[str, Any]:
    """Per waypoint arrivals and skew, with a summary (mean and largest |skew|)."""
    rows: list[dict[str, Any]] = []
    lookup = {v: _by_plan(s) for v, s in samples.items()}
    for pid, c in sorted(curves.items()):
        wt = c.plan.waypoint_t_s
        for i in range(1, len(wt)):
            row: dict[str, Any] = {"plan_id": pid, "index": i, "t_s": round(float(wt[i]), 3)}
            last = i == len(wt) - 1
            lo = wt[i] - min(wt[i] - wt[i - 1], WINDOW_S)
            hi = np.inf if last else wt[i] + WINDOW_S
            got = {}
            for v, s in samples.items():
                if pid not in lookup[v]:
                    continue
                if _slow(c, v, i):
                    row[f"{v}_slow"] = True
                    continue
                stops = last or _slow(c, v, i + 1)
                stretch = _last_stretch_s(c, v, float(wt[i - 1]), float(wt[i]), c.plan.waypoints[v][i]) if stops else None
                direction = _direction(c, v, float(wt[i]))
                if direction is None:
                    continue
                idx, tau = lookup[v][pid]
                window = idx[np.searchsorted(tau, lo, side="left") : np.searchsorted(tau, hi, side="right")]
                hit = _arrival(s, window, c.plan.waypoints[v][i], direction, last, stretch)
                if hit is not None:
                    got[v] = hit
                    row[f"{v}_late_s"] = round(hit[1] - float(wt[i]), 3)
            if "asv" in got and "auv" in got:
                row["skew_s"] = round(got["asv"][0] - got["auv"][0], 3)
            rows.append(row)
    skews = np.array([r["skew_s"] for r in rows if "skew_s" in r])
    both_moving = sum(1 for r in rows if not any(r.get(f"{v}_slow") for v in samples))
    summary: dict[str, Any] = {"waypoints": len(rows), "both_moving": both_moving, "with_both": int(skews.size)}
    if skews.size:
        worst = max((r for r in rows if "skew_s" in r), key=lambda r: abs(r["skew_s"]))
        summary.update({"mean_skew_s": round(float(skews.mean()), 3), "mean_abs_skew_s": round(float(np.abs(skews).mean()), 3),
                        "max_abs_skew_s": round(abs(worst["skew_s"]), 3), "worst": {"plan_id": worst["plan_id"], "index": worst["index"]}})  # fmt: skip
    return {"summary": summary, "waypoints": rows}


def goals(samples: dict[str, Samples], curves: dict[int, PlanCurves]) -> dict[str, dict[str, Any] | None]:
    """How near each vehicle came to its goal (the last plan's last waypoint), in mm: at its
    last sample under the plan clock (``end_mm``; ``plan_done``: that sample lies within
    ``_END_S`` of the plan's end, rather than the flight stopping short of it) and at its
    closest (``closest_mm``)."""
    out: dict[str, dict[str, Any] | None] = {}
    last_plan = max(curves) if curves else None
    for v, s in samples.items():
        idx = np.flatnonzero(s.plan_id == last_plan) if last_plan is not None else np.empty(0, int)
        if idx.size == 0:
            out[v] = None
            continue
        plan = curves[last_plan].plan
        dist = np.linalg.norm(s.position_ned[idx] - np.asarray(plan.waypoints[v][-1]), axis=1)
        out[v] = {"end_mm": round(1000.0 * float(dist[-1]), 1), "closest_mm": round(1000.0 * float(dist.min()), 1),
                  "plan_done": bool(s.plan_time_s[idx[-1]] >= float(plan.waypoint_t_s[-1]) - _END_S)}
    return out
