"""Keeping the two vehicles in step: the plan clock's rate, set from their progress.

The paper synchronizes at planning time (eq. 3-4: both reach every waypoint together).
At run time a vehicle that falls behind its trajectory (current, a slow turn) would arrive
late; ``ClockGovernor`` slows the plan clock for **both** instead, so the lagging one
catches up and the other waits for it: rate = 1 - gain * (worst lag - dead band), never
below ``min_rate``. When the tether is near its length the clock stops (rate 0): the
leader waits until the follower closes up. An operator pause stops it too. The rate moves
at most ``slew_per_s`` per second (faster when slowing down), so setpoints never jump.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SyncOptions:
    lag_deadband_s: float = 0.3  # plan seconds of lag tolerated at full rate
    gain_per_s: float = 0.5  # rate reduction per plan second of lag beyond the dead band
    min_rate: float = 0.1
    slew_up_per_s: float = 0.5
    slew_down_per_s: float = 2.0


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
            self.reason = ""
            return 1.0
        self.reason = f"{worst_vehicle} {worst:.1f} s behind: both slowed"
        return max(o.min_rate, 1.0 - o.gain_per_s * excess)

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
