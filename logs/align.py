"""When a run has no plan clock (a .tlog, or a log without the executor's state): when
did the plan start?

The plan's clock is taken to run at rate 1 on the log's clock from an instant found
from the motion: the first time a vehicle's horizontal speed exceeds a quarter of the
largest its plan asks for is matched with the first plan time at which its plan gets
that fast; the earlier of the two vehicles' answers wins. ``--plan-start`` overrides it.
"""

from __future__ import annotations

import numpy as np

from coralguide.planfile import VEHICLES, PlanData
from logs.rundata import Track

SPEED_FRACTION = 0.25


def _horizontal_speed(track: Track) -> np.ndarray:
    if track.velocity_ned is not None and np.all(np.isfinite(track.velocity_ned[:, :2])):
        return np.hypot(track.velocity_ned[:, 0], track.velocity_ned[:, 1])
    t = track.log_ns / 1e9
    if len(t) < 2:
        return np.zeros(len(t))
    v = np.gradient(track.position_ned[:, :2], t, axis=0)
    return np.hypot(v[:, 0], v[:, 1])


def plan_start_ns(tracks: dict[str, Track], plan: PlanData) -> int | None:
    """Log time (ns) of plan time 0, or None when no vehicle moved as its plan does."""
    starts = []
    for v in VEHICLES:
        track = tracks.get(v)
        if track is None or len(track) < 2:
            continue
        planned = np.hypot(plan.velocity[v][:, 0], plan.velocity[v][:, 1])
        threshold = SPEED_FRACTION * float(planned.max())
        if threshold <= 0:
            continue
        fast = np.flatnonzero(_horizontal_speed(track) > threshold)
        if fast.size == 0:
            continue
        tau = float(plan.t_s[int(np.flatnonzero(planned > threshold)[0])])
        starts.append(int(track.log_ns[fast[0]]) - int(round(tau * 1e9)))
    return min(starts) if starts else None
