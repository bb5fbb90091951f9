"""Keeping the two vehicles in step: the plan clock's rate, set from their progress.

The paper synchronizes at planning time (eq. 3-4: both reach every waypoint together).
At run time a vehicle that falls behind its trajectory (current, a slow turn) would arrive
late; ``ClockGovernor`` slows the plan clock for **both** instead, so the lagging one
catches up and the other waits for it: rate = 1 - gain * (worst lag - dead band), never
below ``min_rate``. When the tether is near its length the clock stops (rate 0): the
leader waits until the follower closes up. An operator pause stops it too. The rate moves
at most ``slew_per_s`` per second (faster when slowing down), so setpoints never jump.

A plan is timed for still water, up to each vehicle's ``max_speed``. In a current ``c`` a
vehicle needs up to ``c`` more than that through the water, which it does not have: the clock
then runs at most ``max_rate`` (``rate_for_current``: the plan's peak speed of each vehicle, so
scaled, plus the current, within its limit), so that both keep speed in hand to hold the plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coralguide.planfile import PlanData


@dataclass(frozen=True)
class SyncOptions:
    lag_deadband_s: float = 0.3  # plan seconds of lag tolerated at full rate
    gain_per_s: float = 0.5  # rate reduction per plan second of lag beyond the dead band
    min_rate: float = 0.1
    slew_up_per_s: float = 0.5
    slew_down_per_s: float = 2.0
    max_rate: float = 1.0  # the plan clock's top rate (below 1 in a current: ``rate_for_current``)

    def __post_init__(self) -> None:
        if not 0.0 < self.max_rate <= 1.0:
            raise ValueError(f"max_rate {self.max_rate:g}: the plan clock's top rate must be in (0, 1]")


class ClockGovernor:
    """The plan clock's rate (plan seconds per vehicle second)."""

    def __init__(self, options: SyncOptions = SyncOptions()) -> None:
        self.options = options
        self.rate = 0.0
        self.reason = ""

    def target(self, lags_s: dict[str, float], *, tether_near: bool, paused: bool) -> float:
        """The rate the clock should run at, and why (``self.reason``)."""
        o = self.options
        if paused:
            self.reason = "paused"
            return 0.0
        if tether_near:
            self.reason = "tether near its length: the leader waits"
            return 0.0
        worst_vehicle, worst = max(lags_s.items(), key=lambda kv: kv[1], default=("", 0.0))
        excess = worst - o.lag_deadband_s
        if excess <= 0:
            self.reason = "" if o.max_rate >= 1.0 else f"at most {o.max_rate:.2f} of the plan's speed (current)"
            return o.max_rate
        self.reason = f"{worst_vehicle} {worst:.1f} s behind: both slowed"
        return min(o.max_rate, max(o.min_rate, 1.0 - o.gain_per_s * excess))

    def update(self, lags_s: dict[str, float], dt_s: float, *, tether_near: bool = False, paused: bool = False) -> float:
        """Move the rate toward its target over ``dt_s`` vehicle seconds; the new rate."""
        goal = self.target(lags_s, tether_near=tether_near, paused=paused)
        step = (self.options.slew_up_per_s if goal > self.rate else self.options.slew_down_per_s) * max(0.0, dt_s)
        if abs(goal - self.rate) <= step:
            self.rate = goal
        else:
            self.rate += step if goal > self.rate else -step
        return self.rate

    def reset(self, rate: float = 0.0) -> None:
        self.rate = rate


def rate_for_current(peak_speed_m_s: dict[str, float], max_speed_m_s: dict[str, float], current_m_s: float,
                     *, floor: float = 0.2) -> float:
    """The plan clock's top rate in a current of ``current_m_s`` (any direction): the largest
    ``r <= 1`` with ``r * peak + current <= max_speed`` for both vehicles (peak: the plan's
    fastest ground speed of the vehicle). Never below ``floor``: a current that leaves less is
    one to wait out, which the operator decides."""
    if current_m_s < 0:
        raise ValueError(f"current {current_m_s:g} m/s: give its magnitude (>= 0)")
    rate = 1.0
    for vehicle, peak in peak_speed_m_s.items():
        if peak > 1e-6:
            rate = min(rate, (max_speed_m_s[vehicle] - current_m_s) / peak)
    return max(floor, min(1.0, rate))


def plan_rate_for_current(plan: PlanData, current_m_s: float) -> float:
    """``rate_for_current`` for a plan file: its peak ground speed and limits per vehicle."""
    peaks = {v: float(np.max(np.linalg.norm(np.asarray(plan.velocity[v]), axis=1))) for v in plan.limits}
    return rate_for_current(peaks, {v: lim.max_speed_m_s for v, lim in plan.limits.items()}, current_m_s)
