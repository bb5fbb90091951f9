"""How the vehicles held after the mission: their distance from their goals once it was done.

The executor stays attached after the plan is flown and keeps both on their goals until it
releases them (``mission.executor``, ``--on-done hold``); the run log goes on recording that
hold. From the first ``done`` or ``failed`` state that follows a ``running`` one, each
vehicle's distance from its goal (the last plan's last waypoint; horizontal for the boat) is
read off a source's track at ``AT_S`` seconds of mission (vehicle) time after that moment,
and its worst over the hold the log covers. ``None`` where the log ends before.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from logs.rundata import RunData, Track

AT_S = (5.0, 20.0)
_DONE = ("done", "failed")


def done_moment(run: RunData) -> tuple[int, float] | None:
    """(log ns, vehicle s) of the first done/failed state after the plan ran, or None."""
    s = run.states
    if s is None or not len(s.state):
        return None
    states = s.state.astype(str)
    ran = np.flatnonzero(states == "running")
    if not ran.size:
        return None
    after = np.flatnonzero(np.isin(states, _DONE) & (np.arange(len(states)) > ran[0]))
    if not after.size:
        return None
    i = int(after[0])
    return int(s.log_ns[i]), float(s.vehicle_time_s[i])


def holding(run: RunData, tracks: dict[str, Track]) -> dict[str, Any] | None:
    """Per vehicle: ``hold_s`` the log covers after done, ``at_mm`` {seconds: mm} and ``max_mm``."""
    moment = done_moment(run)
    if moment is None or not run.plans:
        return None
    done_ns, done_v = moment
    s = run.states
    keep = np.isfinite(s.vehicle_time_s)
    log_ns, vt = s.log_ns[keep], s.vehicle_time_s[keep]
    plan = run.plans[max(run.plans)]
    out: dict[str, Any] = {}
    for v, track in tracks.items():
        after = track.log_ns >= done_ns
        if not after.any():
            out[v] = None
            continue
        goal = np.asarray(plan.waypoints[v][-1], float)
        axes = slice(0, 2) if v == "asv" else slice(0, 3)
        dist = np.linalg.norm(track.position_ned[after][:, axes] - goal[axes], axis=1)
        mission_s = np.interp(track.log_ns[after].astype(float), log_ns.astype(float), vt) - done_v
        covered = float(mission_s[-1])
        at = {f"{t:g}": (round(1000.0 * float(np.interp(t, mission_s, dist)), 1) if covered >= t else None) for t in AT_S}
        out[v] = {"hold_s": round(covered, 2), "at_mm": at, "max_mm": round(1000.0 * float(dist.max()), 1)}
    return out
